"""PPO training pieces on CPU: runs without NaN, exact resume, checkpoint errors, export round trip, torchrun."""

import json
import math
import os
import subprocess
import sys

import pytest
import torch

from quietwalk_warp.rl.config import TrainConfig, preset_g1_quiet, preset_tiny
from quietwalk_warp.rl.train import Trainer, read_checkpoint

pytestmark = pytest.mark.slow  # builds G1 envs


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    t = Trainer(preset_tiny(num_envs=4), run, quiet=True)
    row = t.train(2)
    t.save(run / "after2.pt")
    return t, run, row


def _params(trainer):
    return [p.detach().clone() for p in trainer.runner.alg.get_policy().parameters()]


def test_iterations_run_without_nan(trained):
    t, run, row = trained
    assert row["iteration"] == 2 and row["steps"] == 2 * 8 * 4
    assert all(torch.isfinite(p).all() for p in _params(t))
    ck = read_checkpoint(run / "checkpoint.pt")
    assert ck["iteration"] == 2 and ck["git"] and ck["train_config"]["task"] == "tiny"
    assert (run / "config.json").is_file()
    # the optimiser's state and the reward terms travel in each history row (a drifting warm start is read off them)
    std = t.runner.alg.get_policy().output_std.mean().item()
    assert row["action_std"] == pytest.approx(std, abs=1e-4) and 0.0 < row["action_std"] < 10.0
    assert row["learning_rate"] == t.runner.alg.learning_rate > 0.0
    assert "track_lin_vel_xy" in row["rewards"] and all(math.isfinite(v) for v in row["rewards"].values())


def test_resume_is_exact(trained, tmp_path):
    t, run, _ = trained
    t.train(1)  # iteration 3 from the in-memory state
    expected = _params(t)
    t2 = Trainer(preset_tiny(num_envs=4), tmp_path, quiet=True)
    t2.load(run / "after2.pt")
    assert t2.iteration == 2
    t2.train(1)
    for a, b in zip(expected, _params(t2)):
        assert torch.equal(a, b)


def test_compact_checkpoint_resumes(trained, tmp_path):
    """The git-sized checkpoint: same networks and iteration, Adam moments back in float32 (within bfloat16)."""
    from quietwalk_warp.rl.train import compact_checkpoint, read_checkpoint

    _, run, _ = trained
    full = read_checkpoint(run / "after2.pt")
    torch.save(compact_checkpoint(full), tmp_path / "compact.pt")
    t2 = Trainer(preset_tiny(num_envs=4), tmp_path / "r", quiet=True)
    t2.load(tmp_path / "compact.pt")
    assert t2.iteration == 2
    for k, v in full["alg"]["actor_state_dict"].items():
        assert torch.equal(t2.runner.alg.save()["actor_state_dict"][k], v)
    moments = t2.runner.alg.optimizer.state_dict()["state"]
    ref = full["alg"]["optimizer_state_dict"]["state"]
    for i, s in moments.items():
        assert s["exp_avg"].dtype == torch.float32
        torch.testing.assert_close(s["exp_avg"], ref[i]["exp_avg"], rtol=1e-2, atol=1e-6)
    t2.train(1)


def test_actor_checkpoint_rolls_out_as_the_full_one(tmp_path):
    """The ~1 MB policy-only checkpoint of the shipped D1's: half the size of its TorchScript export, the same
    actions within half precision, and the policy loader reads it as a checkpoint."""
    from pathlib import Path

    from quietwalk_warp.policies import load_policy
    from quietwalk_warp.rl.train import actor_checkpoint

    src = Path(__file__).resolve().parents[1] / "checkpoints" / "g1-flat" / "checkpoint.pt"
    small = actor_checkpoint(read_checkpoint(src))
    assert set(small["alg"]) == {"actor_state_dict"} and small["iteration"] == read_checkpoint(src)["iteration"]
    torch.save(small, tmp_path / "actor.pt")
    assert (tmp_path / "actor.pt").stat().st_size < 1.2e6
    full, half = load_policy(src), load_policy(tmp_path / "actor.pt")
    obs = torch.randn(16, full.layout["obs"]["size"], generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(half(obs), full(obs), rtol=0.0, atol=0.02)


def test_bad_checkpoints_give_clear_errors(trained, tmp_path):
    t, run, _ = trained
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="unreadable"):
        t.load(bad)
    torch.save({"hello": 1}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a QuietWalk"):
        t.load(tmp_path / "foreign.pt")
    with pytest.raises(FileNotFoundError):
        t.load(tmp_path / "missing.pt")
    cfg = preset_tiny(num_envs=4)
    cfg.ppo.actor_hidden_dims = (16,)
    other = Trainer(cfg, tmp_path / "other", quiet=True)
    with pytest.raises(ValueError, match="does not match"):
        other.load(run / "after2.pt")


def test_export_round_trip(trained, tmp_path):
    from quietwalk_warp.rl.export import export_checkpoint, load_exported_policy

    t, run, _ = trained
    paths = export_checkpoint(run / "after2.pt", tmp_path / "exp")
    policy, meta = load_exported_policy(paths["torchscript"])
    assert meta["obs"]["size"] == 6 * 98 and meta["action"]["size"] == 29  # 96 + the gait clock
    assert [f["name"] for f in meta["obs"]["frame"]][-1] == "gait_clock" and meta["gait"]["period"] == 0.8
    obs = torch.randn(5, meta["obs"]["size"])
    actor, _, _ = __import__("quietwalk_warp.rl.export", fromlist=["x"]).build_actor_from_checkpoint(run / "after2.pt")
    from tensordict import TensorDict

    with torch.no_grad():
        torch.testing.assert_close(policy(obs), actor(TensorDict({"policy": obs}, batch_size=[5])))
    assert paths["onnx"].stat().st_size > 1000
    with pytest.raises(ValueError, match="size"):
        policy(torch.randn(2, 10))


def test_play_suite_runs_a_checkpoint(trained, tmp_path):
    """play --suite on a training checkpoint (the suite's judgement itself: tests/test_eval.py)."""
    from quietwalk_warp.eval.play import play_suite

    t, run, _ = trained
    with pytest.raises(ValueError, match="unknown commands"):
        play_suite(run / "after2.pt", names=["moonwalk"])
    out = play_suite(run / "after2.pt", names=["stand", "turn_left_1.0"], json_path=tmp_path / "suite.json",
                     num_envs=1, seconds=0.4, settle_s=0.2, robustness=False)  # fmt: skip
    saved = json.loads((tmp_path / "suite.json").read_text())
    names = ["stand/barefoot/concrete", "turn_left_1.0/barefoot/concrete"]
    assert list(saved["results"]) == names == list(out["results"])
    r = saved["results"][names[1]]
    assert r["command"] == [0.0, 0.0, 1.0] and len(r["achieved_velocity"]) == 3 and "pass" in r["judged"]
    assert set(saved["summary"]["passed"]) | set(saved["summary"]["failed"]) == set(names)


def test_config_validation_and_presets():
    cfg = preset_tiny()
    cfg.ppo.num_mini_batches = 3
    with pytest.raises(ValueError, match="num_mini_batches"):
        cfg.validate()
    q = preset_g1_quiet(num_envs=8, device="cpu")
    assert any(s.impact_alpha for s in q.curriculum)
    back = TrainConfig.from_dict(q.to_dict())
    assert back.to_dict() == q.to_dict()


def test_curriculum_stage_changes_env(tmp_path):
    cfg = preset_tiny(num_envs=2)
    cfg.curriculum[1].start_iteration = 1
    cfg.curriculum[1].min_tracking = None
    t = Trainer(cfg, tmp_path, quiet=True)
    assert t.curriculum.stage_name == "walk"
    t.train(1)
    assert t.curriculum.stage_name == "fast" and t.env.cfg.commands.lin_vel_x == (-0.8, 1.6)
    t.save()
    t2 = Trainer(preset_tiny(num_envs=2), tmp_path / "b", quiet=True)
    t2.curriculum.stages[1].start_iteration = 1
    t2.load(tmp_path / "checkpoint.pt")
    assert t2.curriculum.stage_name == "fast" and t2.env.cfg.commands.lin_vel_x == (-0.8, 1.6)


def _torchrun(args, tmp_path, timeout=420):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    # --standalone: torchrun picks a free port (a fixed one made back-to-back runs flaky: the port still in use)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "quietwalk_warp.cli", "train", "--distributed", "--preset", "tiny", "--device", "cpu",
           "--num-envs", "2", "--run-dir", str(tmp_path / "dist"), *args]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


def test_distributed_dry_run_resolves_each_rank(tmp_path):
    out = _torchrun(["--dry-run"], tmp_path, timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    ranks = [json.loads(line) for line in out.stdout.splitlines() if line.startswith('{"rank"')]
    assert sorted(r["rank"]["rank"] for r in ranks) == [0, 1]
    assert len({r["seed"] for r in ranks}) == 2  # seed + rank


@pytest.mark.slow
def test_distributed_training_on_cpu_gloo(tmp_path):
    out = _torchrun(["--max-iterations", "1"], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "dist" / "checkpoint.pt").is_file()


def test_train_grf_predictor_takes_shipped_names(tmp_path, capsys):
    """--grf-predictor accepts the shipped short names as demo and bench do; a missing file is named."""
    from quietwalk_warp.cli import main

    base = ["train", "--preset", "tiny", "--num-envs", "2", "--device", "cpu", "--run-dir", str(tmp_path), "--dry-run"]
    assert main(base + ["--grf-predictor", "c1"]) == 0
    assert main(base + ["--grf-predictor", str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err


def test_checkpoints_record_the_grf_critic_and_a_resume_with_another_says_so(tmp_path, capsys):
    """A run fed by a frozen predictor names it in its checkpoints (paths, SHA-256, head), so a shipped policy says
    which critic it was trained against; resuming with another critic is announced and recorded."""
    import hashlib

    from quietwalk_warp.cli import main
    from quietwalk_warp.models import grf_model_path
    from quietwalk_warp.rl.train import read_checkpoint

    base = ["train", "--preset", "tiny", "--num-envs", "2", "--device", "cpu", "--run-dir", str(tmp_path / "r"),
            "--no-progress"]  # fmt: skip
    assert main([*base, "--max-iterations", "1", "--grf-predictor", "c1"]) == 0
    record = read_checkpoint(tmp_path / "r" / "checkpoint.pt")["reward_critic"]
    path = grf_model_path("c1")
    assert record["models"] == [str(path)] and record["output"] == "peak" and record["imu_floor"] is False  # its head
    assert record["sha256"] == [hashlib.sha256(path.read_bytes()).hexdigest()]
    capsys.readouterr()
    assert main([*base, "--max-iterations", "2", "--resume", "--grf-predictor", "c1_imu", "--grf-imu-floor"]) == 0
    assert "another GRF critic" in capsys.readouterr().err
    record = read_checkpoint(tmp_path / "r" / "checkpoint.pt")["reward_critic"]
    assert record["models"] == [str(grf_model_path("c1_imu"))] and record["imu_floor"] is True


def test_grf_compile_default_follows_the_device():
    """train's --grf-compile: as given, else on for CUDA envs (faster there, measured) and off on the CPU."""
    import argparse

    from quietwalk_warp.rl.commands import _grf_compile

    assert _grf_compile(argparse.Namespace(grf_compile=None), "cuda:0") is True
    assert _grf_compile(argparse.Namespace(grf_compile=None), "cpu") is False
    assert _grf_compile(argparse.Namespace(grf_compile=False), "cuda:0") is False
    assert _grf_compile(argparse.Namespace(grf_compile=True), "cpu") is True


def test_the_curriculum_gate_averages_tracking_over_rollouts_and_iterations(tmp_path):
    """One lucky iteration does not open a stage: the gate is the mean over the last TRACKING_WINDOW iterations."""
    from quietwalk_warp.rl.train import TRACKING_WINDOW

    cfg = preset_tiny(num_envs=4)
    t = Trainer(cfg, tmp_path, quiet=True)
    w = cfg.env.rewards.weights["track_lin_vel_xy"]
    steps = 24
    for _ in range(TRACKING_WINDOW - 1):
        assert t.gate_tracking(torch.tensor(0.2 * w * steps), steps) == pytest.approx(0.2)
    assert t.gate_tracking(torch.tensor(1.0 * w * steps), steps) == pytest.approx(0.28)  # (9 x 0.2 + 1.0) / 10
    assert len(t.tracking_window) == TRACKING_WINDOW
    t.train(1)
    path = t.save(tmp_path / "c.pt")
    t2 = Trainer(preset_tiny(num_envs=4), tmp_path / "b", quiet=True)
    t2.load(path)
    assert t2.tracking_window == t.tracking_window  # a resumed run gates on the same window
