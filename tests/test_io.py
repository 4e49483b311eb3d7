"""Files in and out: checkpoints load without running code from them; atomic writes survive crashes."""

import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import torch

from quietwalk_warp.io import (
    UnsafeFileError,
    atomic_torch_save,
    atomic_write,
    atomic_write_json,
    is_torchscript,
    previous_path,
    refuse_unsafe,
    safe_torch_load,
    sweep_stale_tmp,
)
from quietwalk_warp.models import MODELS, SHIPPED_GRF_MODELS


class _CreatesFile:
    """Unpickling this calls ``open(path, "w")``: a stand-in for any code a crafted checkpoint would run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def write_evil_checkpoint(path, marker, fmt="quietwalk-ppo-checkpoint") -> None:
    """A torch.save file whose unpickling would create ``marker`` (shaped like one of our checkpoints)."""
    torch.save({"format": fmt, "version": 1, "payload": _CreatesFile(marker)}, path)


def test_a_pickle_that_would_create_a_file_is_refused(tmp_path):
    evil, marker = tmp_path / "evil.pt", tmp_path / "created"
    write_evil_checkpoint(evil, marker)
    with pytest.raises(UnsafeFileError, match="refused"):
        safe_torch_load(evil)
    with pytest.raises(UnsafeFileError):
        refuse_unsafe(evil)
    assert not marker.exists()
    # the same file through the unsafe path does run it: the test's file is a real threat
    torch.load(evil, weights_only=False)
    assert marker.exists()


def test_plain_pickle_and_other_files_are_one_line_errors(tmp_path):
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps({"a": 1}))
    text = tmp_path / "notes.pt"
    text.write_text("hello\n")
    good = tmp_path / "good.pt"
    torch.save({"w": torch.ones(3)}, good)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    for path in (text, cut):
        with pytest.raises(ValueError) as e:
            safe_torch_load(path)
        assert not isinstance(e.value, UnsafeFileError) and "\n" not in str(e.value) and str(path) in str(e.value)
    with pytest.raises(FileNotFoundError):
        safe_torch_load(tmp_path / "missing.pt")
    assert torch.equal(safe_torch_load(good)["w"], torch.ones(3))


def test_every_shipped_grf_model_loads_safely():
    for name in SHIPPED_GRF_MODELS.values():
        ckpt = safe_torch_load(MODELS / name)
        assert ckpt["format"] == "quietwalk-grf-pinn" and ckpt["nominal_mass"].dtype == np.float64


def test_numpy_rng_state_and_arrays_round_trip(tmp_path):
    """What a PPO checkpoint's RNG state holds (numpy's MT19937 uint32 key) loads back exactly."""
    state = {"numpy": np.random.get_state(), "m": np.eye(3), "torch": torch.get_rng_state()}
    atomic_torch_save(tmp_path / "c.pt", state)
    back = safe_torch_load(tmp_path / "c.pt")
    np.testing.assert_array_equal(back["numpy"][1], state["numpy"][1])
    np.testing.assert_array_equal(back["m"], np.eye(3))


def test_torchscript_is_told_apart_without_unpickling(tmp_path):
    assert is_torchscript(MODELS / "d1_policy.pt")
    assert not is_torchscript(MODELS / SHIPPED_GRF_MODELS["c1"])
    (tmp_path / "x.pt").write_text("not a zip")
    assert not is_torchscript(tmp_path / "x.pt")
    with pytest.raises(ValueError, match="TorchScript"):
        safe_torch_load(MODELS / "d1_policy.pt")
    refuse_unsafe(MODELS / "d1_policy.pt")  # a TorchScript export passes the guard


def test_atomic_write_keeps_the_previous_generation_and_mode_0644(tmp_path):
    path = tmp_path / "checkpoint.pt"
    atomic_torch_save(path, {"gen": 1}, keep_previous=True)
    assert not previous_path(path).exists()
    atomic_torch_save(path, {"gen": 2}, keep_previous=True)
    assert safe_torch_load(path)["gen"] == 2 and safe_torch_load(previous_path(path))["gen"] == 1
    assert previous_path(path).name == "checkpoint.prev.pt"
    assert (path.stat().st_mode & 0o777) == 0o644


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    atomic_write_json(path, {"ok": 1})

    def boom(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise RuntimeError("crash")

    with pytest.raises(RuntimeError):
        atomic_write(path, boom)
    assert json.loads(path.read_text()) == {"ok": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_stale_temporaries_of_dead_writers_are_swept(tmp_path):
    path = tmp_path / "checkpoint.pt"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    stale = tmp_path / f".checkpoint.pt.{dead_pid}.abc123.tmp"
    live = tmp_path / f".checkpoint.pt.{os.getpid()}.def456.tmp"
    legacy = tmp_path / ".checkpoint.pt.k2j3h4.tmp"  # older writers put no pid in the name
    other = tmp_path / ".other.pt.1.x.tmp"
    for p in (stale, live, legacy, other):
        p.write_bytes(b"partial")
    old = os.stat(legacy).st_mtime - 7200
    os.utime(legacy, (old, old))
    removed = sweep_stale_tmp(path)
    assert sorted(removed) == sorted([stale, legacy])
    assert live.exists() and other.exists()
    atomic_torch_save(path, {"x": 1})  # a save sweeps too
    assert live.exists() and not stale.exists()


def test_json_outputs_are_valid_json_with_nan_as_null(tmp_path):
    path = atomic_write_json(tmp_path / "m.json", {"reward": float("nan"), "v": [1.0, float("inf")], "n": np.float32(2)})
    assert json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"invalid JSON constant {c}")) == {
        "reward": None, "v": [1.0, None], "n": 2.0}


def test_git_revision_is_the_checkout_s_or_the_one_it_is_told(monkeypatch):
    from quietwalk_warp.io import git_revision

    monkeypatch.delenv("QUIETWALK_GIT_REVISION", raising=False)
    rev = git_revision()
    assert rev == "unknown" or len(rev.split("+")[0]) == 40  # a clone's HEAD (a wheel install: no checkout)
    # a copy whose .git lags its files (a GPU machine's) is told the revision it runs
    monkeypatch.setenv("QUIETWALK_GIT_REVISION", "0123abc")
    assert git_revision() == "0123abc"
