"""eval-grf on a whole new file (--split all) with per-mode / per-pairing / per-file breakdowns; Table I with seeds;
one-line errors for damaged dataset files and checkpoints; the shipped predictors still load (safe loader)."""

import json
import math

import numpy as np
import pytest
import torch

from quietwalk_warp.cli import main
from quietwalk_warp.grf.evaluate import evaluate_checkpoint, grf_metrics, landing_mask
from quietwalk_warp.grf.model import GRFModelConfig
from quietwalk_warp.grf.report import format_seed_table, summarise_seeds
from quietwalk_warp.grf.synthetic import write_synthetic_dataset
from quietwalk_warp.grf.train import GRFTrainConfig, load_checkpoint, train_grf

TINY_MODEL = {"dynamics_hidden": (8,), "potential_hidden": (8,), "sequence_hidden": 16}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A training file (barefoot/wood, sneaker/carpet) and a 'new' file whose sessions are all split 'auto' (no
    held-out marks), with one pairing the training never saw."""
    root = tmp_path_factory.mktemp("eval")
    train = write_synthetic_dataset(root / "train.h5", num_sessions=4, num_test_sessions=1, steps=70, seed=3,
                                    pairings=(("barefoot", "wood"), ("sneaker", "carpet")))  # fmt: skip
    new = write_synthetic_dataset(root / "new.h5", num_sessions=3, num_test_sessions=0, steps=60, seed=4,
                                  pairings=(("sneaker", "carpet"), ("high_heel", "wood")))  # fmt: skip
    cfg = GRFTrainConfig(epochs=1, batch_size=32, steps_per_epoch=2, label="grf", model=GRFModelConfig(**TINY_MODEL))
    train_grf(train, root / "run", cfg, log=None)
    return root, train, new


def test_split_all_evaluates_a_new_file_whole_with_breakdowns(files, capsys):
    root, train, new = files
    assert main(["eval-grf", str(root / "run"), new]) == 2  # no held-out sessions: the error names --split all
    assert "--split all" in capsys.readouterr().err
    out_json = root / "all.json"
    assert main(["eval-grf", str(root / "run"), new, train, "--split", "all", "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    for row in ("mode=forward", "pair=sneaker/carpet ", "pair=high_heel/wood*", "file=new.h5", "file=train.h5"):
        assert row in text, row
    assert "pair=barefoot/wood*" not in text  # seen in training: not marked
    report = json.loads(out_json.read_text())["run"]
    assert report["split"] == "all" and report["pairings_not_in_training"] == ["high_heel/wood"]
    windows = 3 * (60 - 5) + 5 * (70 - 5)  # every session of both files, H = 6
    assert report["overall"]["left"]["n"] == windows
    for kind in ("per_mode", "per_pairing", "per_file"):
        groups = report[kind]
        assert sum(g["left"]["n"] for g in groups.values()) == windows, kind
        for foot in ("left", "right"):  # the groups partition the windows: their squared errors add up
            sse = sum(g[foot]["n"] * g[foot]["rmse"] ** 2 for g in groups.values())
            assert sse / windows == pytest.approx(report["overall"][foot]["rmse"] ** 2, rel=1e-6)
    assert set(report["per_file"]) == {"new.h5", "train.h5"}
    assert report["per_pairing"]["high_heel/wood"]["left"]["n"] == 60 - 5  # the new file's first recording
    # the breakdown flag picks rows; none at all leaves the overall row only
    assert main(["eval-grf", str(root / "run"), new, "--split", "all", "--breakdown", "pairing"]) == 0
    text = capsys.readouterr().out
    assert "pair=high_heel/wood*" in text and "mode=" not in text
    assert main(["eval-grf", str(root / "run"), new, "--split", "all", "--breakdown"]) == 0
    assert "pair=" not in capsys.readouterr().out
    # scored against insole labels of data holding the true force: the label's own floor is reported
    assert main(["eval-grf", str(root / "run"), new, "--split", "all", "--target", "grf_insole", "--json", str(out_json)]) == 0
    assert "insole label floor" in capsys.readouterr().out
    floor = json.loads(out_json.read_text())["run"]["label_floor_rmse"]
    assert set(floor) == {"left", "right"} and all(v > 0 for v in floor.values())


def test_landing_mask_marks_touchdown_and_next_step_within_sessions():
    force = np.array([[0, 50], [30, 50], [40, 0], [0, 0], [25, 30], [30, 40]], dtype=float)
    session = np.array(["a", "a", "a", "a", "b", "b"], dtype=object)
    mask = landing_mask(force, session, threshold=20.0)
    # left lands at step 1 (and 2); step 4 starts a new session: no previous step, no landing; right: no touchdown
    np.testing.assert_array_equal(mask[:, 0], [False, True, True, False, False, False])
    np.testing.assert_array_equal(mask[:, 1], [False] * 6)
    m = grf_metrics(force + 1.0, force, mask)
    assert m["left"]["n"] == 2 and m["left"]["rmse"] == pytest.approx(1.0) and m["right"]["n"] == 0
    assert math.isnan(m["right"]["rmse"])


def test_seed_summary_is_mean_and_std_over_seeds():
    class Res:
        def __init__(self, rmse):
            foot = {"rmse": rmse, "mae": rmse / 2, "r2": 1 - rmse / 100, "n": 10}
            self.overall = {"left": foot, "right": dict(foot, rmse=2 * rmse)}

    results = {"C1/seed0": Res(10.0), "C1/seed1": Res(14.0), "C3/seed0": Res(30.0), "C3/seed1": Res(30.0),
               "single": Res(1.0)}  # fmt: skip
    summary = summarise_seeds(results)
    assert set(summary) == {"C1", "C3"} and summary["C1"]["seeds"] == ["C1/seed0", "C1/seed1"]
    assert summary["C1"]["left"]["rmse"] == {"mean": 12.0, "std": 2.0}
    assert summary["C1"]["right"]["rmse"]["mean"] == 24.0 and summary["C3"]["left"]["rmse"]["std"] == 0.0
    table = format_seed_table(summary)
    assert "12.00+-2.00" in table and "worst mean RMSE: C3 (-dyn)" in table


def test_seeded_ablation_trains_each_config_and_seed_and_eval_reports_mean_std(files, tmp_path, capsys):
    root, train, _ = files
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"model": TINY_MODEL, "label": "grf"}))
    out = tmp_path / "table1"
    argv = ["train-grf", train, "--out", str(out), "--epochs", "1", "--steps-per-epoch", "1", "--batch-size", "32",
            "--config", str(cfg), "--ablation", "--variants", "C1,C3", "--seeds", "2", "--seed", "5", "--jobs", "2"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "+-" in text and "C3 (-dyn)" in text
    for name in ("C1", "C3"):
        assert sorted(p.name for p in (out / name).iterdir()) == ["seed5", "seed6"]
        for seed in (5, 6):
            _, ckpt = load_checkpoint(out / name / f"seed{seed}")
            assert ckpt["config"]["seed"] == seed
            assert (ckpt["config"]["loss"]["weights"]["dyn"] == 0) == (name == "C3")
            assert (out / name / f"seed{seed}" / "train.log").is_file()
    _, a = load_checkpoint(out / "C1" / "seed5")
    _, b = load_checkpoint(out / "C1" / "seed6")
    assert a["dataset"]["train_sessions"] == b["dataset"]["train_sessions"]  # same data and split for every seed
    assert not torch.equal(a["model_state"]["sequence.head.weight"], b["model_state"]["sequence.head.weight"])
    report = tmp_path / "t1.json"
    assert main(["eval-grf", str(out), train, "--breakdown", "--json", str(report)]) == 0
    summary = json.loads(report.read_text())["seed_summary"]
    assert set(summary) == {"C1", "C3"} and len(summary["C1"]["seeds"]) == 2
    runs = json.loads(report.read_text())
    values = [runs[f"C1/seed{s}"]["overall"]["left"]["rmse"] for s in (5, 6)]
    assert summary["C1"]["left"]["rmse"]["mean"] == pytest.approx(np.mean(values))
    assert summary["C1"]["left"]["rmse"]["std"] == pytest.approx(np.std(values))
    assert main(["train-grf", train, "--out", str(tmp_path / "x"), "--seeds", "2"]) == 2
    assert "use them with --ablation" in capsys.readouterr().err


def _one_line_error(capsys, path) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "Traceback" not in err, err
    return err


def test_damaged_dataset_files_give_one_line_errors_naming_the_file(files, tmp_path, capsys):
    root, train, _ = files
    raw = open(train, "rb").read()
    truncated, text = tmp_path / "truncated.h5", tmp_path / "notes.h5"
    truncated.write_bytes(raw[: len(raw) // 2])
    text.write_text("q,qd\n1,2\n")
    for bad in (truncated, text):
        for argv in (["eval-grf", str(root / "run"), str(bad)], ["train-grf", str(bad), "--out", str(tmp_path / "r")]):
            assert main(argv) == 2
            assert "not a readable HDF5 dataset" in _one_line_error(capsys, bad)


def test_damaged_checkpoints_give_one_line_errors(files, tmp_path, capsys):
    root, train, _ = files
    raw = (root / "run" / "best.pt").read_bytes()
    truncated, noise = tmp_path / "truncated.pt", tmp_path / "noise.pt"
    truncated.write_bytes(raw[: len(raw) // 3])
    noise.write_bytes(np.random.default_rng(0).bytes(4096))
    for bad in (truncated, noise):
        assert main(["eval-grf", str(bad), train]) == 2
        assert "cannot read the checkpoint" in _one_line_error(capsys, bad)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    assert main(["eval-grf", str(other), train]) == 2
    assert "not a quietwalk-grf-pinn checkpoint" in _one_line_error(capsys, other)
    # a truncated last.pt stops a resume with the hint; --no-resume starts afresh
    run = tmp_path / "resume"
    (run).mkdir()
    (run / "last.pt").write_bytes(raw[: len(raw) // 2])
    small = ["--epochs", "1", "--steps-per-epoch", "1", "--batch-size", "32", "--label", "grf"]
    assert main(["train-grf", train, "--out", str(run), *small]) == 2
    assert "--no-resume" in _one_line_error(capsys, run / "last.pt")


@pytest.mark.parametrize("name", ["c1", "c1_tau", "c1_imu"])
def test_shipped_predictors_load_through_the_safe_loader(name):
    from quietwalk_warp.models import grf_model_path

    model, ckpt = load_checkpoint(grf_model_path(name))
    # c1 and c1_imu were refreshed on the walking D1 into the anchored recipes with the peak head; c1_tau predates both
    refreshed = name != "c1_tau"
    assert model.config.mass_anchor == refreshed and (model.dynamics.anchor_pose is not None) == refreshed
    assert model.config.peak_head == refreshed and isinstance(ckpt["nominal_mass"], np.ndarray)


def test_evaluate_refuses_unknown_split_and_breakdown(files):
    root, train, _ = files
    with pytest.raises(ValueError, match="split must be one of"):
        evaluate_checkpoint(root / "run", train, split="holdout")
    with pytest.raises(ValueError, match="unknown breakdown"):
        evaluate_checkpoint(root / "run", train, breakdowns=("floor",))
