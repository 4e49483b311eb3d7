"""The noise measure end to end: physical orderings, 6 dB per force doubling, reference anchors, fast == exact."""

import json
from dataclasses import replace

import numpy as np
import pytest

from quietwalk_warp.acoustics import (
    FOOTWEAR,
    SURFACES,
    NoiseConfig,
    get_footwear,
    get_surface,
    measure_rollout,
    synthetic_rollout,
    write_rollout,
)
from quietwalk_warp.acoustics.impacts import Pulses
from quietwalk_warp.acoustics.synthesis import synthesize_world, world_levels
from quietwalk_warp.acoustics.tables import score_pulses
from quietwalk_warp.acoustics.weighting import level_db

FW, SF = list(FOOTWEAR), list(SURFACES)
SIX_DB = 20 * np.log10(2.0)


@pytest.fixture(scope="module")
def grid():
    """16 worlds: every footwear on every surface, 3 s at 0.4 m/s touchdowns."""
    fw = [f for s in SF for f in FW]
    sf = [s for s in SF for f in FW]
    return synthetic_rollout(16, 3.0, footwear=fw, surface=sf, seed=1), fw, sf


def _levels(report, fw, sf, footwear, surface):
    w = [i for i in range(len(fw)) if fw[i] == footwear and sf[i] == surface][0]
    return report.mnl_db[w], report.pnl_db[w]


def test_reference_anchor_forced_radiation_from_concrete():
    # Reference md: 2 N s on 150 mm concrete at 1 m, half-sine tau = 1/3/10 ms -> L_AFmax 69.5/56.5/37.6 dB.
    fs, plate = 96000.0, get_surface("concrete").plate
    taus = np.array([1e-3, 3e-3, 10e-3])
    pulses = Pulses(world=np.arange(3), time_s=np.full(3, 0.05), tau_s=taus, impulse_ns=np.full(3, 2.0),
                    mic_distance_m=np.ones((3, 2)), touchdown=np.arange(3), bottoming=np.zeros(3, bool),
                    num_worlds=3)  # fmt: skip
    n = int(0.6 * fs)
    _, peak, _ = score_pulses(pulses, [plate] * 3, fs=fs, t0_s=0.0, n_samples=n, resonant=False)
    assert np.allclose(level_db(peak[:, 0]), [69.5, 56.5, 37.6], atol=0.1)
    for w, ref in enumerate([69.5, 56.5, 37.6]):
        p = synthesize_world(pulses, w, plate, fs, t0_s=0.0, n_samples=n, resonant=False)
        assert abs(world_levels(p, fs).pnl_db[0] - ref) < 0.1


def test_same_impulse_over_shorter_contact_reads_louder_on_every_surface():
    arrays = synthetic_rollout(4, 3.0, surface=SF, seed=3)
    mass = NoiseConfig().effective_mass_kg
    previous = None
    for k in (0.05e6, 0.2e6, 0.8e6, 3.2e6, 12.8e6):  # tau ~ 1 / sqrt(k): 17 ms ... 1.1 ms, impulse fixed (GRF)
        cfg = NoiseConfig(contact_stiffness_n_per_m=k, contact_damping_n_s_per_m=2 * 0.1 * np.sqrt(k * mass))
        r = measure_rollout(arrays, cfg)
        if previous is not None:
            assert np.all(r.mnl_db > previous.mnl_db + 1.0) and np.all(r.pnl_db > previous.pnl_db + 1.0)
        previous = r


def test_softer_surface_reads_quieter(grid):
    arrays, fw, sf = grid
    r = measure_rollout(arrays)
    for f in FW:
        hard = _levels(r, fw, sf, f, "concrete")
        for soft in ("carpet", "yoga_mat"):
            m, p = _levels(r, fw, sf, f, soft)
            assert np.all(m < hard[0] - 3.0) and np.all(p < hard[1] - 3.0), (f, soft)


def test_softer_sole_reads_quieter(grid):
    arrays, fw, sf = grid
    r = measure_rollout(arrays)
    for s in ("concrete", "wood"):
        bare = _levels(r, fw, sf, "barefoot", s)
        for shoe in ("sneaker", "skate_shoe"):
            m, p = _levels(r, fw, sf, shoe, s)
            assert np.all(m < bare[0] - 3.0) and np.all(p < bare[1] - 3.0), (shoe, s)
    # The same footwear with its layers at half the modulus reads quieter on every surface.
    arrays4 = synthetic_rollout(4, 3.0, surface=SF, seed=4)
    for name in FW:
        fw0 = get_footwear(name)
        softer = tuple(replace(layer, youngs_modulus_pa=0.5 * layer.youngs_modulus_pa) for layer in fw0.layers)
        soft = replace(fw0, name=name + "_soft", layers=softer)
        a, b = measure_rollout(arrays4, footwear=fw0), measure_rollout(arrays4, footwear=soft)
        assert np.all(b.mnl_db < a.mnl_db) and np.all(b.pnl_db < a.pnl_db), name


@pytest.mark.parametrize("amplitude", ["impulse", "speed"])
def test_high_heel_reads_louder_than_sneaker_at_the_same_touchdown_speed(amplitude, grid):
    arrays, fw, sf = grid
    r = measure_rollout(arrays, NoiseConfig(amplitude=amplitude))
    for s in ("concrete", "wood", "yoga_mat"):
        heel, sneaker = _levels(r, fw, sf, "high_heel", s), _levels(r, fw, sf, "sneaker", s)
        assert np.all(heel[0] > sneaker[0] + 3.0) and np.all(heel[1] > sneaker[1] + 3.0), s
    # On carpet the 1 cm^2 tip sinks into the pile (quiet) until it lands fast enough to go through it.
    fast = synthetic_rollout(2, 3.0, footwear=["high_heel", "sneaker"], surface="carpet", touchdown_speed_mps=0.7)
    r = measure_rollout(fast, NoiseConfig(amplitude=amplitude))
    assert r.diagnostics["bottoming_pulses"] > 0
    assert np.all(r.mnl_db[0] > r.mnl_db[1] + 3.0) and np.all(r.pnl_db[0] > r.pnl_db[1] + 3.0)


def test_doubling_all_forces_adds_6_db(grid):
    arrays, _, _ = grid
    doubled = dict(arrays)
    for key in ("grf", "grf_mean", "grf_max"):
        doubled[key] = 2.0 * arrays[key]
    a, b = measure_rollout(arrays), measure_rollout(doubled)
    for x, y in ((a.mnl_db, b.mnl_db), (a.pnl_db, b.pnl_db), (a.lz_mean_db, b.lz_mean_db), (a.lz_max_db, b.lz_max_db)):
        assert np.allclose(y - x, SIX_DB, atol=1e-3)
    exact = NoiseConfig(method="exact")
    one = synthetic_rollout(1, 2.0, footwear="high_heel", surface="wood")
    ea = measure_rollout(one, exact)
    eb = measure_rollout(dict(one, grf_mean=2.0 * one["grf_mean"]), exact)
    assert np.allclose(eb.pnl_db - ea.pnl_db, SIX_DB, atol=1e-3)
    assert np.allclose(eb.mnl_db - ea.mnl_db, SIX_DB, atol=1e-3)
    # In speed mode the forces do not matter, the touchdown speed does (amplitude ~ v, tau independent of v).
    speed = NoiseConfig(amplitude="speed")
    assert np.allclose(measure_rollout(doubled, speed).mnl_db, measure_rollout(arrays, speed).mnl_db)
    slow = synthetic_rollout(1, 3.0, touchdown_speed_mps=0.3)
    quick = synthetic_rollout(1, 3.0, touchdown_speed_mps=0.6)
    assert np.allclose(measure_rollout(quick, speed).pnl_db - measure_rollout(slow, speed).pnl_db, SIX_DB, atol=0.02)


def test_fast_path_matches_audio_rate_synthesis():
    fw = ["barefoot", "sneaker", "high_heel", "skate_shoe", "high_heel", "barefoot"]
    sf = ["concrete", "wood", "wood", "carpet", "yoga_mat", "yoga_mat"]
    arrays = synthetic_rollout(6, 3.0, footwear=fw, surface=sf, touchdown_speed_mps=[0.3, 0.4, 0.5, 0.6, 0.7, 0.4])
    cfg = NoiseConfig(window_s=(0.5, 2.9))
    fast = measure_rollout(arrays, cfg, curve_worlds=(1,))
    exact = measure_rollout(arrays, replace(cfg, method="exact"))
    assert fast.diagnostics["bottoming_pulses"] > 0  # the overlapping soft+hard pairs are covered
    assert np.allclose(fast.mnl_db, exact.mnl_db, atol=0.05) and np.allclose(fast.pnl_db, exact.pnl_db, atol=0.05)
    assert np.allclose(fast.lz_mean_db, exact.lz_mean_db, atol=0.1)
    assert np.allclose(fast.lz_max_db, exact.lz_max_db, atol=0.1)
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
                         ("amplitude", "loud"), ("window_s", (2.0, 1.0)), ("effective_mass_kg", 0.0),
                         ("contact_stiffness_n_per_m", -1.0), ("onset_s", 0.0)):  # fmt: skip
        with pytest.raises(ValueError, match=field):
            NoiseConfig(**{field: value})
    with pytest.raises(ValueError, match="surface"):
        measure_rollout(arrays, surface=["wood"])
