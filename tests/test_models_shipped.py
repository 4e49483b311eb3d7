"""The artifacts shipped in quietwalk_warp/models load, run and carry their provenance (what the demo relies on)."""

import importlib.resources
import json

import pytest
import torch

from quietwalk_warp.grf.predictor import GRFPredictor
from quietwalk_warp.rl.export import load_exported_policy

MODELS = importlib.resources.files("quietwalk_warp.models")


def test_d1_policy_loads_and_acts():
    policy, meta = load_exported_policy(MODELS / "d1_policy.pt")
    # the gait clock's (sin, cos) closes each 96-entry proprioceptive frame
    assert meta["obs"]["size"] == 6 * 98 and meta["action"]["size"] == 29 and meta["action_mode"] == "offset"
    assert "gait_clock" in [e.get("name") for e in meta["obs"]["frame"]]
    actions = policy(torch.zeros(3, meta["obs"]["size"]))
    assert actions.shape == (3, 29) and torch.isfinite(actions).all()
    assert meta["git"] and meta["iteration"] > 0 and meta["evaluation_cpu"]["results_by_command"]
    # what it was shipped on: a walk at 1.0 m/s (the gait ranges judged), not the old 7.7 Hz shuffle
    walk = meta["evaluation_cpu"]["results_by_command"]["forward_1.0/barefoot/concrete"]
    assert walk["pass"] and not walk["gait_failed"]


def test_grf_pinn_loads_and_predicts_forces():
    predictor = GRFPredictor.from_checkpoint(MODELS / "grf_pinn_c1.pt", "cpu")
    forces = predictor(torch.zeros(3, 6, 93))
    assert forces.shape == (3, 2) and torch.isfinite(forces).all() and (forces >= 0).all()
    meta = json.loads((MODELS / "grf_pinn_c1.json").read_text())
    assert meta["git_revision_at_training"] and meta["metrics_test"] and meta["data"]


def test_torque_aware_grf_pinn_reads_torques_too():
    predictor = GRFPredictor.from_checkpoint(MODELS / "grf_pinn_c1_tau.pt", "cpu")
    assert predictor.num_features == 93 + 29  # proprioception + joint torques per frame
    forces = predictor(torch.zeros(3, 6, predictor.num_features))
    assert forces.shape == (3, 2) and torch.isfinite(forces).all() and (forces >= 0).all()
    meta = json.loads((MODELS / "grf_pinn_c1_tau.json").read_text())
    assert meta["train_config"]["model"]["torque_input"] and meta["metrics_test"]["overall"]
    assert meta["metrics_test_vs_true_grf"] and meta["git_revision_at_shipping"]


def test_shipped_grf_pinn_follows_the_shipped_policys_gait(tmp_path):
    """The demo's pairing: the shipped PINN must predict the shipped D1's walking GRF (a PINN trained only on an older
    policy's gait once fell to R^2 0.3 here while its held-out test numbers stayed good)."""
    from quietwalk_warp.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "--num-envs", "4", "--seconds", "4", "--no-html", "--out", str(out)]) == 0
    pred = json.loads((out / "metrics.json").read_text())["grf_predictor"]
    assert pred["left"]["r2"] > 0.85 and pred["right"]["r2"] > 0.85, pred


def test_imu_grf_pinn_reads_step_mean_torques_and_the_accelerometer():
    predictor = GRFPredictor.from_checkpoint(MODELS / "grf_pinn_c1_imu.pt", "cpu")
    config = predictor.model.config
    assert config.extra_inputs == ("tau_mean", "imu_acc") and config.contact_model == "wrench"
    assert predictor.num_features == 93 + 29 + 3
    forces = predictor(torch.zeros(3, 6, predictor.num_features))
    assert forces.shape == (3, 2) and torch.isfinite(forces).all() and (forces >= 0).all()
    meta = json.loads((MODELS / "grf_pinn_c1_imu.json").read_text())
    assert meta["metrics_test"]["overall"] and meta["metrics_test_vs_true_grf"] and meta["git_revision_at_shipping"]


QUIET_POLICIES = {"d2": "g1-quiet", "d2_oracle": "g1-quiet-oracle", "d1_continued": "g1-d1-continued",
                  "contact_velocity": "g1-contact-velocity"}  # fmt: skip
"""D2 and its three controls (scripts/ship_policy.py --name, docs/results/d2.md) -> the preset each comes from."""


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(QUIET_POLICIES))
def test_quiet_policies_load_and_walk_a_few_steps(name, tmp_path):
    """Once shipped (skipped until then): each file < 10 MB, provenance of the right preset, and a demo-sized run."""
    from quietwalk_warp.cli import main

    path = MODELS / f"{name}_policy.pt"
    if not path.is_file():
        pytest.skip(f"{name}_policy.pt is not shipped yet (docs/results/d2.md)")
    assert all((MODELS / f"{name}_policy{s}").stat().st_size < 10 * 2**20 for s in (".pt", ".onnx", ".json"))
    meta = json.loads((MODELS / f"{name}_policy.json").read_text())
    assert meta["train_config"]["task"] == QUIET_POLICIES[name] and meta["init_source"]  # warm-started from D1
    assert meta["curriculum"]["stage_at_end"] == "all-footwear" and meta["git_at_shipping"]
    assert meta["evaluation_paper"]["cells"] and meta["training_history"]
    out = tmp_path / "play.json"
    assert main(["play", str(path), "--num-envs", "2", "--seconds", "2", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["fall_rate"] == 0.0
