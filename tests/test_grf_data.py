"""GRF dataset: schema errors name the field and row; writer/reader round trip; CSV import; insole model; windows."""

import csv

import h5py
import numpy as np
import pytest
import torch
from quietwalk_warp.robot import JOINT_NAMES

from quietwalk_warp.grf.csv_log import import_log
from quietwalk_warp.grf.data import (
    DatasetSchemaError,
    DatasetWriter,
    load_dataset,
    load_datasets,
    split_sessions,
    validate_session,
)
from quietwalk_warp.grf.insole import InsoleModel, insole_label_floor, simulate_insole
from quietwalk_warp.grf.synthetic import synthetic_session
from quietwalk_warp.grf.windows import WindowSet

META = {"footwear": "barefoot", "surface": "flat", "motion_mode": "forward", "controller": "test"}


@pytest.fixture
def session():
    return synthetic_session(np.random.default_rng(0), steps=60, motion_mode="forward")


def _error(arrays, meta=META, **kw) -> DatasetSchemaError:
    with pytest.raises(DatasetSchemaError) as info:
        validate_session(arrays, meta, session="s1", **kw)
    return info.value


def test_valid_session_passes(session):
    out = validate_session(session, META, session="s1")
    assert out["q"].dtype == np.float32 and out["contact"].dtype == np.bool_ and out["time"].dtype == np.float64


def test_missing_field_is_named(session):
    del session["qd"]
    err = _error(session)
    assert err.field == "qd" and "missing" in str(err) and "'qd'" in str(err)


def test_missing_label_is_reported(session):
    del session["grf"], session["grf_insole"]
    assert "label" in str(_error(session))


def test_wrong_width_is_named(session):
    session["q"] = session["q"][:, :28]
    err = _error(session)
    assert err.field == "q" and "(28,)" in str(err) and "29" in str(err)


def test_length_mismatch_is_named(session):
    session["grf"] = session["grf"][:-1]
    err = _error(session)
    assert err.field == "grf" and "59 rows" in str(err)


def test_nan_row_is_named(session):
    session["qdd"][17, 3] = np.nan
    session["qdd"][40, 0] = np.inf
    err = _error(session)
    assert (
        (err.field, err.row) == ("qdd", 17) and "row 17" in str(err) and "column 3" in str(err) and "2 bad" in str(err)
    )


def test_wrong_rate_time_column_is_named(session):
    session["time"] = np.arange(60) / 100.0  # logged at 100 Hz, declared 50 Hz
    err = _error(session)
    assert err.field == "time" and err.row == 1 and "50 Hz" in str(err)
    session["time"] = np.arange(60) / 50.0
    session["time"][30:] += 0.02  # one dropped sample
    err = _error(session)
    assert (err.field, err.row) == ("time", 30)


def test_other_schema_errors(session):
    bad = dict(session, projected_gravity=session["projected_gravity"] * 9.81)  # m/s^2 instead of unit
    assert _error(bad).field == "projected_gravity"
    bad = dict(session, grf=session["grf"].copy())
    bad["grf"][5, 1] = -30.0
    assert (_error(bad).field, _error(bad).row) == ("grf", 5)
    bad = dict(session, contact=np.full((60, 2), 2))
    assert _error(bad).field == "contact"
    assert "unknown field" in str(_error(dict(session, foo=np.zeros(60))))
    assert _error(session, meta={"footwear": "x"}).field == "motion_mode"
    assert _error(session, meta=dict(META, split="holdout")).field == "split"


def test_writer_reader_round_trip_and_file_rate(tmp_path, session):
    path = tmp_path / "d.h5"
    with DatasetWriter(path, {"source": "test"}) as w:
        w.add_session(session, dict(META, session="a"))
        w.add_session(session, dict(META, session="b", split="test", motion_mode="turn"))
        with pytest.raises(DatasetSchemaError, match="duplicate"):
            w.add_session(session, dict(META, session="a"))
    ds = load_dataset(path)
    assert [s.id for s in ds.sessions] == ["a", "b"] and ds.meta["joint_names"] == list(JOINT_NAMES)
    np.testing.assert_array_equal(ds.sessions[0].arrays["q"], session["q"])
    assert ds.sessions[1].meta["split"] == "test" and ds.sessions[1].meta["motion_mode"] == "turn"
    # a 100 Hz file is refused by the 50 Hz loader, naming rate_hz
    with DatasetWriter(tmp_path / "fast.h5", rate_hz=100.0) as w:
        w.add_session({k: v for k, v in session.items() if k != "time"}, META)
    with pytest.raises(DatasetSchemaError, match="rate_hz 100") as info:
        load_dataset(tmp_path / "fast.h5")
    assert info.value.field == "rate_hz"
    # a failing writer leaves the previous file untouched
    with pytest.raises(DatasetSchemaError), DatasetWriter(path, append=True) as w:
        w.add_session(dict(session, q=session["q"][:, :3]), META)
    assert len(load_dataset(path).sessions) == 2
    # a corrupted file is re-validated on load
    with h5py.File(path, "r+") as f:
        f["sessions/a/qd"][3, 2] = np.nan
    with pytest.raises(DatasetSchemaError) as info:
        load_dataset(path)
    assert (info.value.session, info.value.field, info.value.row) == ("a", "qd", 3)


def test_splits_by_session_and_windows_stay_inside_sessions(tmp_path, session):
    path = tmp_path / "d.h5"
    with DatasetWriter(path) as w:
        for k in range(5):
            w.add_session(session, dict(META, session=f"s{k}"))
        w.add_session(session, dict(META, session="t0", split="test"))
    ds = load_dataset(path)
    splits = split_sessions(ds, val_fraction=0.2, seed=0)
    assert len(splits["train"]) == 4 and len(splits["val"]) == 1 and [s.id for s in splits["test"]] == ["t0"]
    ids = [s.id for v in splits.values() for s in v]
    assert sorted(ids) == sorted(s.id for s in ds.sessions)  # every session exactly once
    windows = WindowSet(splits["train"], history=6, motion_modes=ds.motion_modes)
    assert len(windows) == 4 * (60 - 6 + 1)
    frames = windows.frame_index(torch.arange(len(windows)))
    sess = windows.session_index[frames]
    assert (sess == sess[:, :1]).all()  # no window crosses a session boundary
    batch = windows.gather(torch.tensor([0, 55]))
    assert batch["features"].shape == (2, 6, 93)
    np.testing.assert_allclose(batch["features"][1, 0, :29].numpy(), session["q"][0])  # second session, first frame


def _write_csv(path, session, drop=(), extra=None):
    header, cols = [], []
    for fld in ("q", "qd"):
        for i, name in enumerate(JOINT_NAMES):
            header.append(f"{fld}_{name}")
            cols.append(session[fld][:, i])
    for fld, sfx in (("base_ang_vel", "xyz"), ("projected_gravity", "xyz")):
        for i, s in enumerate(sfx):
            header.append(f"{fld}_{s}")
            cols.append(session[fld][:, i])
    for foot in range(2):
        for c in range(8):
            header.append(f"insole_{('left', 'right')[foot]}_{c}")
            cols.append(session["insole_cells"][:, foot, c])
    header += ["contact_left", "contact_right", "time"]
    cols += [session["contact"][:, 0].astype(int), session["contact"][:, 1].astype(int), session["time"]]
    if extra:
        header.append(extra)
        cols.append(np.zeros(60))
    keep = [k for k, h in enumerate(header) if h not in drop]
    rows = np.stack(cols, 1).astype(object)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([header[k] for k in keep])
        for r in rows:
            w.writerow([repr(float(r[k])) if not isinstance(r[k], str) else r[k] for k in keep])
    return path


def test_import_log_csv(tmp_path, session):
    csv_path = _write_csv(tmp_path / "walk01.csv", session)
    out = tmp_path / "log.h5"
    sid = import_log(csv_path, out, session_meta={"motion_mode": "forward", "footwear": "sneaker", "split": "test"})
    ds = load_dataset(out)
    s = ds.sessions[0]
    assert sid == "walk01" and s.meta["footwear"] == "sneaker" and s.meta["split"] == "test"
    np.testing.assert_allclose(s.arrays["q"], session["q"], rtol=1e-6)
    np.testing.assert_allclose(s.arrays["grf_insole"], session["insole_cells"].sum(-1), rtol=1e-5, atol=1e-3)
    # qdd derived as the backward difference of qd, and recorded as such
    np.testing.assert_allclose(s.arrays["qdd"][1:], np.diff(session["qd"], axis=0) * 50.0, rtol=1e-3, atol=1e-2)
    assert "backward difference" in s.meta["qdd_source"]
    # errors name the column / field and the row, and leave the output untouched
    with pytest.raises(DatasetSchemaError, match="q_left_knee_joint"):
        import_log(_write_csv(tmp_path / "a.csv", session, drop=("q_left_knee_joint",)), out, append=True,
                   session_meta={"motion_mode": "forward"})  # fmt: skip
    with pytest.raises(DatasetSchemaError, match="unknown column"):
        import_log(_write_csv(tmp_path / "b.csv", session, extra="temperature"), out, append=True,
                   session_meta={"motion_mode": "forward"})  # fmt: skip
    lines = (tmp_path / "walk01.csv").read_text().splitlines()
    cells = lines[9].split(",")
    cells[0] = ""  # empty cell -> NaN at data row 8
    lines[9] = ",".join(cells)
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetSchemaError) as info:
        import_log(tmp_path / "c.csv", out, append=True, session_meta={"motion_mode": "forward"})
    assert (info.value.field, info.value.row) == ("q", 8)
    assert len(load_dataset(out).sessions) == 1


def test_insole_model_properties():
    rng = np.random.default_rng(0)
    T = 400
    t = np.arange(T) / 50.0
    grf = np.stack([np.maximum(0, 400 * np.sin(2 * np.pi * t)), np.maximum(0, -400 * np.sin(2 * np.pi * t))], 1)
    insole, cells = simulate_insole(grf, rng)
    assert insole.shape == (T, 2) and cells.shape == (T, 2, 8)
    stance = grf > 50
    rel = np.abs(insole[stance] - grf[stance]) / grf[stance]
    assert np.median(rel) < 0.1  # tracks the true force up to gain/bias/noise
    assert cells.min() >= 0 and cells.max() <= InsoleModel().saturation_n
    np.testing.assert_allclose(cells / 0.5, np.round(cells / 0.5), atol=1e-4)  # quantised to 0.5 N
    # saturation: a 3000 N load cannot read more than 8 x 300 N
    big, _ = simulate_insole(np.full((10, 2), 3000.0), rng)
    assert big.max() <= 8 * 300.0 + 1e-3
    exact, _ = simulate_insole(grf, rng, InsoleModel(noise_std_n=0, bias_std_n=0, gain_std=0, quant_step_n=0))
    np.testing.assert_allclose(exact, grf, rtol=1e-5, atol=1e-3)
    with pytest.raises(ValueError, match="cell_x"):
        InsoleModel(cell_x=(0.1, 0.2))


def test_insole_label_floor_is_the_labels_spread_that_no_force_predictor_beats():
    """The floor is the label's variance over insole draws at the true force: 8 cells of white noise sigma give 8
    sigma^2 under a steady load; an exact sensor has none; and the best predictor knowing the true force (the mean
    reading) scores exactly that floor against fresh labels."""
    rng = np.random.default_rng(5)
    steady = np.full((200, 2), 500.0)
    only_noise = InsoleModel(noise_std_n=2.0, bias_std_n=0, gain_std=0, quant_step_n=0, saturation_n=1e4)
    floor = insole_label_floor(steady, rng, only_noise, draws=64)
    assert floor.shape == (200, 2) and np.sqrt(floor.mean()) == pytest.approx(np.sqrt(8) * 2.0, rel=0.05)
    exact = InsoleModel(noise_std_n=0, bias_std_n=0, gain_std=0, quant_step_n=0)
    assert np.allclose(insole_label_floor(steady, rng, exact), 0.0)
    t = np.arange(500) / 50.0
    grf = np.stack([np.maximum(0, 450 * np.sin(2 * np.pi * t)), np.maximum(0, -450 * np.sin(2 * np.pi * t))], 1)
    floor = insole_label_floor(grf, rng, draws=64)
    best = np.mean([simulate_insole(grf, rng)[0] for _ in range(64)], axis=0)  # E[label | true force]
    fresh = np.stack([simulate_insole(grf, rng)[0] for _ in range(16)])
    rmse = np.sqrt(((fresh - best) ** 2).mean(axis=(0, 1)))
    np.testing.assert_allclose(rmse, np.sqrt(floor.mean(0)), rtol=0.1)
    assert np.all(rmse > 3.0)  # biases, gains and heel saturation: several N no model of the force removes
    with pytest.raises(ValueError, match="draws"):
        insole_label_floor(grf, rng, draws=1)


def test_several_files_read_as_one(tmp_path, session):
    """Scripted + walking recordings train one model: sessions concatenated with file-prefixed ids, the motion-mode
    lists united and per-step mode indices remapped; differing rates and missing files are named."""
    steps = session["q"].shape[0]
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    with DatasetWriter(a, {"motion_modes": ["sway", "squat"]}) as w:
        w.add_session(dict(session, motion_mode=np.arange(steps) % 2), dict(META, session="s"))
    with DatasetWriter(b, {"motion_modes": ["forward", "squat"]}) as w:
        w.add_session(dict(session, motion_mode=np.zeros(steps, dtype=np.int64)), dict(META, session="s"))
        w.add_session(session, dict(META, session="t", split="test"))
    ds = load_datasets([a, b])
    assert [s.id for s in ds.sessions] == ["0:s", "1:s", "1:t"]
    assert ds.motion_modes == ("sway", "squat", "forward") and len(ds.meta["sources"]) == 2
    np.testing.assert_array_equal(ds.sessions[0].arrays["motion_mode"], np.arange(steps) % 2)
    assert set(ds.sessions[1].arrays["motion_mode"].tolist()) == {2}  # "forward" in the united list
    assert ds.sessions[2].meta["split"] == "test"
    assert [s.id for s in load_datasets([a]).sessions] == ["s"]
    with DatasetWriter(tmp_path / "fast.h5", rate_hz=100.0) as w:
        w.add_session({k: v for k, v in session.items() if k != "time"}, META)
    with pytest.raises(ValueError, match="different rates"):
        load_datasets([a, tmp_path / "fast.h5"], expected_rate_hz=None)
    with pytest.raises(FileNotFoundError, match="missing.h5"):
        load_datasets([a, tmp_path / "missing.h5"])
    with pytest.raises(ValueError, match="no dataset files"):
        load_datasets([])
