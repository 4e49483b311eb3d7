"""The noise measure end to end: physical orderings, 6 dB per force doubling, reference anchors, fast == exact."""

import json
from dataclasses import replace

import numpy as np
import pytest

from quietwalk_warp.acoustics import (
    FOOTWEAR,
    NoiseConfig,
    get_footwear,
    get_surface,
    measure_rollout,
    synthetic_rollout,
    write_rollout,
)
from quietwalk_warp.acoustics.contact import HalfSine
from quietwalk_warp.acoustics.impacts import Pulses
from quietwalk_warp.acoustics.synthesis import synthesize_world, world_levels
from quietwalk_warp.acoustics.tables import score_pulses
from quietwalk_warp.acoustics.weighting import level_db

FW, SF = list(FOOTWEAR), ["concrete", "wood", "carpet", "yoga_mat"]
SIX_DB = 20 * np.log10(2.0)


def test_reference_anchor_forced_radiation_from_concrete():
    # Reference md: 2 N s on 150 mm concrete at 1 m, half-sine tau = 1/3/10 ms -> L_AFmax 69.5/56.5/37.6 dB.
    fs, plate = 96000.0, get_surface("concrete")
    shapes = [HalfSine(t) for t in (1e-3, 3e-3, 10e-3)]
    pulses = Pulses(world=np.arange(3), time_s=np.full(3, 0.05), shape=np.arange(3), amplitude=np.full(3, 2.0),
                    mic_distance_m=np.ones((3, 2)), touchdown=np.arange(3), collision=np.zeros(3, bool),
                    shapes=shapes, num_worlds=3)  # fmt: skip
    n = int(0.6 * fs)
    _, peak = score_pulses(pulses, [plate] * 3, fs=fs, t0_s=0.0, n_samples=n, resonant=False)
    assert np.allclose(level_db(peak[:, 0]), [69.5, 56.5, 37.6], atol=0.1)
    for w, ref in enumerate([69.5, 56.5, 37.6]):
        p = synthesize_world(pulses, w, plate, fs, t0_s=0.0, n_samples=n, resonant=False)
        assert abs(world_levels(p, fs).pnl_db[0] - ref) < 0.1


def test_stiffer_contact_reads_louder_on_every_surface():
    arrays = synthetic_rollout(4, 3.0, surface=SF, seed=3)
    previous = None
    for k in (0.05e6, 0.2e6, 0.8e6, 3.2e6):  # the same touchdown speed on a stiffer and stiffer contact
        r = measure_rollout(arrays, NoiseConfig(contact_stiffness_n_per_m=k))
        if previous is not None:
            assert np.all(r.mnl_db > previous.mnl_db + 1.0) and np.all(r.pnl_db > previous.pnl_db + 1.0)
        previous = r


def test_softer_sole_or_floor_lowers_pnl_and_mnl_for_the_same_touchdown():
    arrays = synthetic_rollout(4, 3.0, surface=SF, seed=4)
    for name in FW:  # every footwear with its layers at half the modulus, on every floor
        fw0 = get_footwear(name)
        softer = tuple(replace(layer, youngs_modulus_pa=0.5 * layer.youngs_modulus_pa) for layer in fw0.layers)
        a, b = measure_rollout(arrays, footwear=fw0), measure_rollout(arrays, footwear=replace(fw0, layers=softer))
        assert np.all(b.mnl_db < a.mnl_db) and np.all(b.pnl_db < a.pnl_db), name
    one = synthetic_rollout(1, 3.0, seed=4)
    bare = measure_rollout(one, surface="concrete")
    for soft in ("carpet", "yoga_mat"):  # a resilient covering on the same slab
        r = measure_rollout(one, surface=soft)
        assert np.all(r.mnl_db < bare.mnl_db - 3.0) and np.all(r.pnl_db < bare.pnl_db - 3.0), soft
        cover = get_surface(soft).covering
        softer = replace(get_surface(soft), covering=replace(cover, youngs_modulus_pa=0.5 * cover.youngs_modulus_pa))
        r2 = measure_rollout(one, surface=softer)
        assert np.all(r2.mnl_db < r.mnl_db) and np.all(r2.pnl_db < r.pnl_db), soft


def test_heel_tip_raises_pnl_on_concrete():
    arrays = synthetic_rollout(1, 3.0, seed=2)
    heel = get_footwear("high_heel")
    flat_heel = replace(heel, tip=None, layers=(replace(heel.layers[0], youngs_modulus_pa=3.6e6, thickness_m=0.005),),
                        contact_area_m2=10e-4, contact_perimeter_m=0.13)  # the same shoe on a flat rubber heel
    for other in (flat_heel, get_footwear("barefoot"), get_footwear("sneaker")):
        a = measure_rollout(arrays, footwear=heel, surface="concrete")
        b = measure_rollout(arrays, footwear=other, surface="concrete")
        assert np.all(a.pnl_db > b.pnl_db + 1.0), other.name


def test_drop_speed_doubling_adds_6_db_and_levels_follow_peak_grf():
    slow = synthetic_rollout(1, 3.0, touchdown_speed_mps=0.3)
    quick = synthetic_rollout(1, 3.0, touchdown_speed_mps=0.6)
    cfg = NoiseConfig(loading=False)
    for s in SF:
        d = measure_rollout(quick, cfg, surface=s).pnl_db - measure_rollout(slow, cfg, surface=s).pnl_db
        assert np.allclose(d, SIX_DB, atol=0.02), s
    # on rollouts: worlds that land faster have higher peak GRF and read louder, in order
    v = np.array([0.5, 0.7, 0.9, 1.1, 1.3])
    arrays = synthetic_rollout(5, 3.0, touchdown_speed_mps=v, seed=7, windows=True)
    peak = arrays["grf_max"].max(axis=(0, 2))
    r = measure_rollout(arrays)
    assert np.all(np.diff(peak) > 0)
    assert np.all(np.diff(r.pnl_db.mean(1)) > 1.0) and np.all(np.diff(r.mnl_db.mean(1)) > 1.0)
    # the report's per-world striking speed is the speed each world landed at (read off its 500 Hz windows)
    np.testing.assert_allclose(r.touchdown_speed_mps, v, rtol=0.15)
    # forces alone (same speeds) only scale the slow loading: levels do not drop
    doubled = dict(arrays, grf_mean=2 * arrays["grf_mean"], td_grf=2 * arrays["td_grf"])
    assert np.all(measure_rollout(doubled).mnl_db >= r.mnl_db - 1e-6)


def test_fast_path_matches_audio_rate_synthesis():
    fw = ["barefoot", "sneaker", "high_heel", "skate_shoe", "high_heel", "barefoot"]
    sf = ["concrete", "wood", "wood", "carpet", "yoga_mat", "yoga_mat"]
    arrays = synthetic_rollout(6, 3.0, footwear=fw, surface=sf, touchdown_speed_mps=[0.3, 0.4, 0.5, 0.6, 0.7, 0.4])
    cfg = NoiseConfig(window_s=(0.5, 2.9))
    fast = measure_rollout(arrays, cfg, curve_worlds=(1,))
    exact = measure_rollout(arrays, replace(cfg, method="exact"))
    # collision and loading pulses overlap (their cross terms are dropped): within 0.3 dB
    assert np.allclose(fast.mnl_db, exact.mnl_db, atol=0.3) and np.allclose(fast.pnl_db, exact.pnl_db, atol=0.3)
    assert np.allclose(fast.lz_mean_db, exact.lz_mean_db, atol=0.6)  # LZ: the loading pulse matters more
    assert np.allclose(fast.lz_max_db, exact.lz_max_db, atol=0.6)
    c = fast.curves[1]
    assert np.allclose(c.mnl_db, exact.mnl_db[1]) and np.isclose(np.max(c.laf_db), c.pnl_db.max())
    assert np.all(fast.touchdown_counts > 0)


def test_file_round_trip_and_report(tmp_path):
    arrays = synthetic_rollout(2, 2.0, footwear=["sneaker", "high_heel"], surface=["carpet", "wood"])
    path = write_rollout(tmp_path / "walk.rollout.npz", arrays)
    a, b = measure_rollout(path), measure_rollout(arrays)
    assert np.array_equal(a.mnl_db, b.mnl_db) and a.footwear == ["sneaker", "high_heel"]
    summary = json.loads(json.dumps(a.summary()))
    assert summary["microphones"] == ["left_leg", "right_leg"] and len(summary["mnl_dba"]) == 2
    assert "MNL [dBA]" in a.format_table() and "high_heel on wood" in a.format_table(1)
    assert np.allclose(a.mean_mnl_db, a.mnl_db.mean(axis=0))


def test_standing_still_is_silent():
    arrays = synthetic_rollout(1, 1.0)
    arrays["contact"] = np.ones_like(arrays["contact"])
    r = measure_rollout(arrays)
    assert np.all(np.isneginf(r.mnl_db)) and "warning" in r.diagnostics
    assert json.loads(json.dumps(r.summary()))["mnl_dba"] == [[None, None]]


def test_bad_inputs_raise_clear_errors(tmp_path):
    arrays = synthetic_rollout(2, 1.0)
    bad = dict(arrays, grf_mean=arrays["grf_mean"].copy())
    bad["grf_mean"][10, 1, 0] = np.nan
    with pytest.raises(ValueError, match="grf_mean contains NaN"):
        measure_rollout(bad)
    empty = {k: (v[:0] if k != "meta" else v) for k, v in arrays.items()}
    with pytest.raises(ValueError, match="empty rollout"):
        measure_rollout(empty)
    with pytest.raises(ValueError, match="lacks \\['foot_vel'\\]"):
        measure_rollout({k: v for k, v in arrays.items() if k != "foot_vel"})
    with pytest.raises(FileNotFoundError):
        measure_rollout(tmp_path / "missing.rollout.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="not a rollout"):
        measure_rollout(tmp_path / "junk.npz")
    meta = json.loads(str(arrays["meta"]))
    for change, message in (({"version": 2}, "unsupported rollout version"), ({"dt": -1}, "dt"),
                            ({"num_worlds": 3}, "num_worlds"), ({"footwear": ["sneaker", "clogs"]}, "clogs.*barefoot"),
                            ({"surface": ["wood"]}, "1 names but the rollout has 2 worlds")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            measure_rollout(dict(arrays, meta=np.array(json.dumps({**meta, **change}))))
    with pytest.raises(ValueError, match="ends at"):
        measure_rollout(arrays, NoiseConfig(window_s=(0.0, 5.0)))
    for field, value in (("sample_rate_hz", 22050), ("sample_rate_hz", float("nan")), ("method", "slow"),
                         ("contact_damping_n_s_per_m", 10.0), ("window_s", (2.0, 1.0)), ("effective_mass_kg", 0.0),
                         ("contact_stiffness_n_per_m", -1.0), ("onset_s", 0.0)):  # fmt: skip
        with pytest.raises(ValueError, match=field):
            NoiseConfig(**{field: value})
    with pytest.raises(ValueError, match="surface"):
        measure_rollout(arrays, surface=["wood"])
