"""Bad input through the CLI: one-line errors with exit code 2, nothing run from a crafted file, nothing damaged."""

import json
import subprocess
import sys

import pytest
from test_io import write_evil_checkpoint

from quietwalk_warp.cli import main
from quietwalk_warp.models import MODELS


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "synth.h5"
    assert main(["grf-synth", str(path), "--sessions", "3", "--test-sessions", "1", "--steps", "60"]) == 0
    return path


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "no error message"
    return err[-1]


# every command that loads a user-given checkpoint or policy; {evil} is the crafted file, {data} a dataset
LOADING_COMMANDS = {
    "play": ["play", "{evil}", "--num-envs", "1", "--seconds", "0.1"],
    "play --suite": ["play", "{evil}", "--suite", "stand", "--num-envs", "1", "--seconds", "0.1"],
    "export": ["export", "{evil}", "--out", "{tmp}/exported"],
    "train --resume": ["train", "--preset", "tiny", "--device", "cpu", "--num-envs", "4", "--run-dir", "{tmp}/run",
                       "--resume", "{evil}"],
    "train --grf-predictor": ["train", "--preset", "tiny", "--device", "cpu", "--num-envs", "4", "--dry-run",
                              "--grf-predictor", "{evil}"],
    "eval-grf": ["eval-grf", "{evil}", "{data}"],
    "train-grf --init": ["train-grf", "{data}", "--epochs", "1", "--out", "{tmp}/grf", "--init", "{evil}"],
    "bench grf": ["bench", "grf", "--device", "cpu", "--num-envs", "1", "--seconds", "0.1", "--grf-model", "{evil}"],
    "demo --policy": ["demo", "--num-envs", "1", "--seconds", "0.1", "--no-html", "--policy", "{evil}",
                      "--out", "{tmp}/demo"],
}


@pytest.mark.parametrize("name", sorted(LOADING_COMMANDS))
def test_a_crafted_checkpoint_runs_nothing(name, synth, tmp_path, capsys):
    """A pickle that would create a file, given to each loading command: refused, exit 2, the file not created."""
    evil, marker = tmp_path / "evil.pt", tmp_path / "created_by_the_pickle"
    write_evil_checkpoint(evil, marker, fmt="quietwalk-grf-pinn" if "grf" in name else "quietwalk-ppo-checkpoint")
    argv = [a.format(evil=evil, data=synth, tmp=tmp_path) for a in LOADING_COMMANDS[name]]
    assert main(argv) == 2
    assert "refused" in _error_line(capsys)
    assert not marker.exists()


def test_train_grf_refuses_a_crafted_last_checkpoint(synth, tmp_path, capsys):
    out = tmp_path / "grf"
    out.mkdir()
    marker = tmp_path / "created"
    write_evil_checkpoint(out / "last.pt", marker, fmt="quietwalk-grf-pinn")
    assert main(["train-grf", str(synth), "--epochs", "1", "--out", str(out)]) == 2
    line = _error_line(capsys)
    assert "refused" in line and "--no-resume" in line and not marker.exists()


def test_truncated_or_foreign_files_are_one_line_errors(synth, tmp_path, capsys):
    cut_h5 = tmp_path / "cut.h5"
    cut_h5.write_bytes(synth.read_bytes()[:4000])
    text_h5 = tmp_path / "notes.h5"
    text_h5.write_text("not hdf5\n")
    cut_ckpt = tmp_path / "cut.pt"
    cut_ckpt.write_bytes((MODELS / "grf_pinn_c1.pt").read_bytes()[:200_000])
    probes = [
        (["eval-grf", "c1", str(cut_h5)], "truncated"),
        (["eval-grf", "c1", str(text_h5)], "not an HDF5 file"),
        (["train-grf", str(cut_h5), "--epochs", "1", "--out", str(tmp_path / "o")], "truncated"),
        (["train-grf", str(text_h5), "--epochs", "1", "--out", str(tmp_path / "o")], "not an HDF5 file"),
        (["eval-grf", str(cut_ckpt), str(synth)], "truncated"),
        (["eval-grf", "c7", str(synth)], "c1, c1_tau, c1_imu"),  # an unknown name lists the shipped ones
    ]
    for argv, expected in probes:
        assert main(argv) == 2, argv
        line = _error_line(capsys)
        assert expected in line, (argv, line)
    out = tmp_path / "resume"
    out.mkdir()
    (out / "last.pt").write_bytes(cut_ckpt.read_bytes())
    assert main(["train-grf", str(synth), "--epochs", "1", "--out", str(out)]) == 2
    assert "--no-resume" in _error_line(capsys)


def test_eval_grf_takes_a_shipped_name_and_json_to_stdout(synth, capsys):
    assert main(["eval-grf", "c1", str(synth), "--no-per-mode", "--json", "-"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"grf_pinn_c1"}


@pytest.mark.parametrize("setting, expected", [
    (["--num-envs", "0"], "num_envs"),
    (["--set", "env.num_envs=abc"], "num_envs"),
    (["--set", 'env.footwear=["moon_boot"]'], "moon_boot"),
    (["--set", "env.rewards.weights.bogus_term=1.0"], "bogus_term"),
    (["--device", "cuda:9"], "cuda:9"),
    (["--set", "curriculum.9.min_tracking=null"], "curriculum.9"),
    (["--set", "curriculum.x.min_tracking=null"], "curriculum.x"),
])  # fmt: skip
def test_dry_run_validates_the_whole_config(setting, expected, tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["train", "--preset", "tiny", "--device", "cpu", "--dry-run", "--run-dir", str(run_dir), *setting]) == 2
    assert expected in _error_line(capsys)
    assert not run_dir.exists()  # a failed run leaves no empty run folder


def test_dry_run_of_a_good_config_passes(tmp_path, capsys):
    assert main(["train", "--preset", "tiny", "--device", "cpu", "--num-envs", "4", "--dry-run",
                 "--run-dir", str(tmp_path / "run")]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["num_envs"] == 4


def test_a_curriculum_stage_is_set_by_its_index(tmp_path, capsys):
    # the footwear stage of a resumed D1 opened at once, without its tracking gate
    assert main(["train", "--preset", "g1-flat", "--device", "cpu", "--num-envs", "4", "--dry-run",
                 "--run-dir", str(tmp_path / "run"), "--set", "curriculum.2.start_iteration=459",
                 "--set", "curriculum.2.min_tracking=null"]) == 0  # fmt: skip
    stages = json.loads(capsys.readouterr().out)["curriculum"]
    assert stages[2]["name"] == "footwear" and stages[2]["start_iteration"] == 459


def test_the_command_flag_does_not_leak_into_the_error_prefix(capsys):
    assert main(["play", "/nonexistent/policy.pt", "--command", "1.2", "0", "0"]) == 2
    assert _error_line(capsys).startswith("quietwalk play: error:")


def test_malformed_g1_mjcf_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("QUIETWALK_G1_MJCF", "")
    bad = tmp_path / "g1.xml"
    bad.write_text("<mujoco><worldbody>")
    assert main(["--g1-mjcf", str(bad), "demo"]) == 2
    assert "not well-formed XML" in _error_line(capsys)
    other = tmp_path / "scene.xml"
    other.write_text("<robot/>")
    assert main(["--g1-mjcf", str(other), "demo"]) == 2
    assert "<robot>" in _error_line(capsys)


def test_assets_usage_errors_exit_2(capsys):
    assert main(["assets", "build", "--footwear", "moon_boot", "--no-g1"]) == 2
    assert "moon_boot" in _error_line(capsys)
    assert main(["assets"]) == 2


def test_play_seconds_and_settle_are_checked_by_their_own_names(capsys):
    policy = str(MODELS / "d1_policy.pt")
    assert main(["play", policy, "--seconds", "-1"]) == 2
    assert "--seconds" in _error_line(capsys)
    assert main(["play", policy, "--seconds", "1", "--settle", "3"]) == 2
    assert "--settle" in _error_line(capsys)


def test_hdf5_outputs_are_mode_0644(synth):
    assert (synth.stat().st_mode & 0o777) == 0o644


def test_version_is_quick_and_imports_no_heavy_module():
    code = ("import sys; from quietwalk_warp.cli import main; rc = main(['--version']); "
            "print([m for m in ('torch', 'newton', 'scipy', 'mujoco') if m in sys.modules], rc)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "quietwalk_warp 0.1.0" in out and out.strip().endswith("[] 0")


def test_every_option_has_help_text():
    from quietwalk_warp.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = []
    for name in ("train", "play", "export", "demo", "train-grf", "eval-grf", "bench"):
        for action in sub.choices[name]._actions:
            if action.option_strings and action.help in (None, "") and action.dest != "help":
                missing.append(f"{name} {action.option_strings[0]}")
    assert not missing, missing
