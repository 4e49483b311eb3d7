"""The quietwalk CLI end to end at tiny sizes: demo, bench (cpu), collect -> dataset, help texts, clear errors."""

import json

import numpy as np
import pytest
import torch

from quietwalk_warp.cli import build_parser, main


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    names = set(sub.choices)
    assert {"demo", "bench", "train", "play", "export", "collect", "train-grf", "eval-grf", "noise", "view",
            "assets"} <= names  # fmt: skip
    for name in sorted(names):
        with pytest.raises(SystemExit) as e:
            main([name, "--help"] if name != "assets" else ["assets", "build", "--help"])
        assert e.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--num-envs", "2", "--seconds", "0.4", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["steps"] == 20 and metrics["worlds"] == 2
    assert 0.8 < metrics["sum_grf_over_mg_second_half"] < 1.2  # scripted weight shifts: near m g on average
    assert (out / "grf.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "demo.rollout.npz") as z:
        assert z["grf"].shape == (20, 2, 2)
    assert (out / "demo.html").stat().st_size > 100_000
    assert "per-foot" not in capsys.readouterr().err


def test_demo_with_the_torque_aware_grf_model(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--num-envs", "2", "--seconds", "0.2", "--grf-model", "c1_tau", "--no-html",
                 "--out", str(out)]) == 0  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["grf_predictor"]["model"] == "grf_pinn_c1_tau.pt"


def test_bench_cpu_end_to_end(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--device", "cpu", "--num-envs", "2", "--seconds", "0.3", "--json", str(path),
                 "--solver-iterations", "8"]) == 0  # fmt: skip
    result = json.loads(path.read_text())
    assert result["env_overrides"] == {"solver_iterations": 8}
    row = result["results"][0]
    assert result["device"] == "cpu" and result["versions"]["newton"] == "1.8.0"
    assert row["num_envs"] == 2 and row["raw_newton_steps_per_s"] > 0 and row["env_steps_per_s"] > 0
    assert 0 < row["env_over_raw"] < 2
    assert row["raw_pelvis_height_min_m"] > 0.7  # the raw baseline's worlds still stand after the timing
    # the holding gap split: the env's physics alone (same work as raw plus the contact readout) and its torch side
    assert 0.5 < row["env_physics_holding_over_raw"] < 2 and row["env_torch_side_ms"] > 0


def test_raw_baseline_worlds_stand():
    """The raw-Newton baseline starts every world at the standing pose and holds the default pose: after 1.5 s all
    worlds stand (copied from the env after its reset, with its random joint offsets, two of four fell by 1.2 s)."""
    from quietwalk_warp.bench import raw_standing_state, raw_substep
    from quietwalk_warp.envs.config import g1_flat
    from quietwalk_warp.envs.g1 import G1Env

    env = G1Env(g1_flat(num_envs=2, device="cpu", use_graph=False))
    raw = raw_standing_state(env.sim, 2, "cpu")
    for _ in range(750):
        raw_substep(env.sim, raw, env.cfg.sim_dt)
    pelvis_z = raw["s0"].joint_q.numpy().reshape(2, -1)[:, 2]
    assert (pelvis_z > 0.7).all(), pelvis_z


def test_collect_writes_a_valid_dataset(tmp_path):
    from quietwalk_warp.grf.data import load_dataset

    path = tmp_path / "d.h5"
    assert main(["collect", str(path), "--num-envs", "2", "--seconds", "1", "--modes", "sway",
                 "--test-worlds", "1"]) == 0  # fmt: skip
    ds = load_dataset(path)
    splits = {s.meta["split"] for s in ds.sessions}
    assert splits == {"auto", "test"}
    s = ds.sessions[0]
    assert s.arrays["q"].shape[1] == 29 and s.arrays["grf"].shape[1] == 2 and s.arrays["grf_insole"].shape[1] == 2
    assert "scripted" in ds.meta["controller"]
    # qdd is the backward difference of the 50 Hz qd, as a robot logs it
    np.testing.assert_allclose(s.arrays["qdd"][1:], np.diff(s.arrays["qd"], axis=0) * 50.0, rtol=1e-4, atol=1e-3)


def test_exploring_adds_seeded_gaussian_noise_to_the_actions():
    from quietwalk_warp.eval.collect import exploring

    mean = torch.full((4000, 29), 0.5)
    noisy = exploring(lambda obs: mean, 0.3, seed=7, device="cpu")
    a, b = noisy(None), noisy(None)
    assert a.shape == mean.shape and not torch.equal(a, b)  # fresh noise every step
    assert float((a - mean).mean()) == pytest.approx(0.0, abs=0.01)
    assert float((a - mean).std()) == pytest.approx(0.3, rel=0.02)
    torch.testing.assert_close(exploring(lambda obs: mean, 0.3, seed=7, device="cpu")(None), a)  # the seed repeats it


def test_collect_with_exploration_noise_records_it(tmp_path, capsys):
    from quietwalk_warp.grf.data import load_dataset

    base = ["--num-envs", "1", "--seconds", "0.6", "--modes", "sway", "--test-worlds", "1"]
    assert main(["collect", str(tmp_path / "b.h5"), *base, "--action-std", "0.3"]) == 0
    noisy = load_dataset(tmp_path / "b.h5")
    assert noisy.meta["action_std"] == 0.3 and all(s.meta["action_std"] == 0.3 for s in noisy.sessions)
    assert main(["collect", str(tmp_path / "c.h5"), *base, "--action-std", "-1"]) == 2
    assert "action_std" in capsys.readouterr().err and not (tmp_path / "c.h5").exists()


def test_g1_mjcf_flag(capsys, monkeypatch, g1_mjcf):
    monkeypatch.setenv("QUIETWALK_G1_MJCF", "")  # restored (unset) after the test; "" means the default model
    assert main(["--g1-mjcf", "/nonexistent/g1.xml", "demo"]) == 2
    assert "g1-mjcf" in capsys.readouterr().err
    assert main(["--g1-mjcf", str(g1_mjcf), "--version"]) == 0
    import os

    assert os.environ["QUIETWALK_G1_MJCF"] == str(g1_mjcf.resolve())


def test_clear_errors(capsys):
    assert main(["demo", "--device", "cuda:7", "--seconds", "0.1"]) == 2
    assert "device" in capsys.readouterr().err
    assert main(["collect", "/tmp/x.h5", "--modes", "moonwalk"]) == 2
    assert "moonwalk" in capsys.readouterr().err
    assert main(["play", "/nonexistent/policy.pt"]) == 2
    with pytest.raises(SystemExit):
        main(["bench", "--num-envs", "0"])


def test_bench_grf_predictor_cpu(tmp_path):
    path = tmp_path / "grf.json"
    assert main(["bench", "grf", "--device", "cpu", "--num-envs", "2", "--seconds", "0.2", "--json", str(path)]) == 0
    row = json.loads(path.read_text())["grf_predictor"][0]
    assert row["num_envs"] == 2 and row["predict_ms"] > 0 and row["cuda_graph"] is False
    # several models, one row each; an unknown name stops the run before any timing, naming it
    assert main(["bench", "grf", "--device", "cpu", "--num-envs", "2", "--seconds", "0.1", "--json", str(path),
                 "--grf-model", "c1,c1_imu"]) == 0  # fmt: skip
    rows = json.loads(path.read_text())["grf_predictor"]
    assert [r["model"] for r in rows] == ["grf_pinn_c1.pt", "grf_pinn_c1_imu.pt"]
    with pytest.raises(SystemExit, match="bogus"):
        main(["bench", "all", "--device", "cpu", "--num-envs", "2", "--grf-model", "c1,bogus"])


def test_bench_profile_cpu(tmp_path):
    """bench profile counts the env step's torch ops, names the busiest env source lines and lists the top ops."""
    path = tmp_path / "profile.json"
    assert main(["bench", "profile", "--device", "cpu", "--num-envs", "2", "--profile-steps", "3",
                 "--json", str(path)]) == 0  # fmt: skip
    row = json.loads(path.read_text())["profile"][0]
    assert row["num_envs"] == 2 and row["steps"] == 3 and row["step_ms_under_profiler"] > 0
    assert 50 < row["torch_ops_per_step"] < 2000
    assert any(s["site"].startswith("envs/") for s in row["busiest_sources"])
    assert row["top_self_cpu"] and all(r["calls_per_step"] > 0 for r in row["top_self_cpu"])
    assert "top_self_device" not in row  # CPU run
