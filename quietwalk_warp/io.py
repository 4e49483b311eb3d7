"""Files in and out: atomic writes (a crash or a bad input never leaves a half-written file in place of a good one)
and safe reads (loading a checkpoint never runs code from it).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any, Callable

STALE_TMP_AGE_S = 3600.0
"""A temporary file of an atomic write whose writer's pid cannot be read is swept once it is this old [s]."""


def previous_path(path: str | os.PathLike) -> Path:
    """Where ``atomic_write(..., keep_previous=True)`` keeps the generation before ``path``: ``name.prev.ext``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.prev{path.suffix}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def sweep_stale_tmp(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` left behind (``.name.<pid>.*.tmp``).

    A file whose writer is still running is kept (two processes may write the same file); one without a readable
    pid is removed once older than ``STALE_TMP_AGE_S``. Returns the removed paths."""
    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.(?:(\d+)\.)?.*\.tmp$")
    for tmp in path.parent.iterdir():
        m = pattern.match(tmp.name)
        if not m:
            continue
        pid = int(m.group(1)) if m.group(1) else None
        try:
            stale = (not _pid_alive(pid)) if pid is not None else time.time() - tmp.stat().st_mtime > STALE_TMP_AGE_S
            if stale:
                tmp.unlink()
                removed.append(tmp)
        except FileNotFoundError:  # another sweeper got it first
            pass
    return removed


def _fsync_file(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # some platforms cannot open a folder
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, write: Callable[[str], None], *, keep_previous: bool = False) -> Path:
    """Call ``write(tmp_path)`` to produce the file, then rename it over ``path`` in one step.

    The temporary file lives in the destination folder so the final ``os.replace`` is atomic; it is fsynced before
    the rename, so a power loss leaves the old or the new file, never an empty one. Temporary files of killed
    earlier writers are swept. ``keep_previous``: the file being replaced stays as ``previous_path(path)`` (the
    fallback if the newest turns out bad). Output is mode 0644, as any other file a user writes.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_tmp(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        _fsync_file(tmp)
        if keep_previous and path.is_file():
            _keep_previous(path)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _keep_previous(path: Path) -> None:
    """``path`` -> ``previous_path(path)`` without a moment where neither holds a complete file."""
    prev = previous_path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{prev.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        os.unlink(tmp)
        try:
            os.link(path, tmp)  # a second name for the same complete file
        except OSError:  # a filesystem without hard links
            shutil.copy2(path, tmp)
        os.replace(tmp, prev)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    def _w(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    return atomic_write(path, _w)


def finite_json(obj: Any) -> Any:
    """``obj`` with every NaN / inf float as None: JSON has no such numbers (``json.dumps`` would write invalid
    ``NaN``)."""
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """``obj`` as JSON (non-finite floats as null, numpy values as numbers), written atomically."""
    obj = finite_json(json.loads(json.dumps(obj, default=_json_default)))
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def atomic_torch_save(path: str | os.PathLike, obj: Any, *, keep_previous: bool = False) -> Path:
    import torch

    return atomic_write(path, lambda tmp: torch.save(obj, tmp), keep_previous=keep_previous)


def atomic_savez(path: str | os.PathLike, **arrays) -> Path:
    import numpy as np

    def _w(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    return atomic_write(path, _w)


class CheckpointLoadError(ValueError):
    """A checkpoint file that cannot be read (truncated, not a torch file, or holding types outside the allow-list).
    A ``ValueError`` so the CLI reports it in one line (exit 2)."""


class UnsafeFileError(CheckpointLoadError):
    """A file asked to build something outside the allow-list of a checkpoint: it was not loaded."""


def numpy_safe_globals() -> list:
    """The numpy classes our checkpoints hold, and only those. Arrays pickle as ``_reconstruct`` + ``ndarray`` + a
    dtype: float64 (the GRF PINN's nominal mass matrix and effort limits) and uint32 (numpy's MT19937 key in a PPO
    checkpoint's RNG state). Found by listing the pickles' globals of the shipped models and of fresh ``train`` /
    ``train-grf`` checkpoints (``tests/test_io.py`` loads each kind)."""
    import numpy as np
    from numpy import dtypes

    return [np._core.multiarray._reconstruct, np.ndarray, np.dtype, dtypes.Float64DType, dtypes.UInt32DType]


def is_torchscript(path: str | os.PathLike) -> bool:
    """True if ``path`` is a TorchScript archive (a zip with ``constants.pkl`` or a ``code/`` folder); a plain
    ``torch.save`` file is a zip too, but holds neither. Reads the zip's directory only, never unpickles."""
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (OSError, zipfile.BadZipFile):
        return False
    return any(n.endswith("/constants.pkl") or "/code/" in n for n in names)


def safe_torch_load(path: str | os.PathLike, *, map_location="cpu") -> Any:
    """``torch.load`` that never runs code from the file: ``weights_only=True`` with ``numpy_safe_globals()``.

    Raises:
        FileNotFoundError: no file at ``path``.
        UnsafeFileError: the file asks for a global outside the allow-list (such as ``os.system``); nothing ran.
        ValueError: a TorchScript archive (load it with ``torch.jit.load``), or a truncated or foreign file; the
            message is one line naming the file.
    """
    import pickle

    import torch

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"file not found: {path}")
    if is_torchscript(path):
        raise CheckpointLoadError(f"{path}: a TorchScript archive, not a checkpoint")
    try:
        with torch.serialization.safe_globals(numpy_safe_globals()):
            return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        culprit = _refused_global(str(e))
        if culprit:
            raise UnsafeFileError(f"{path}: refused to load: it asks for {culprit}, which a checkpoint never holds "
                                  "(a file that runs code when loaded?)") from None  # fmt: skip
        raise CheckpointLoadError(f"{path}: unreadable: cannot read the checkpoint, not a torch file "
                                  f"({_first_line(e)})") from None  # fmt: skip
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, KeyError, AttributeError, TypeError) as e:
        raise CheckpointLoadError(f"{path}: unreadable: cannot read the checkpoint, truncated or not a torch file "
                                  f"({type(e).__name__}: {_first_line(e)})") from None  # fmt: skip


def refuse_unsafe(path: str | os.PathLike) -> None:
    """Raise unless ``path`` is a TorchScript archive or a checkpoint ``safe_torch_load`` reads: a guard for commands
    whose loader tries several formats, so no loader ever unpickles an unchecked file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"file not found: {path}")
    if not is_torchscript(path):
        safe_torch_load(path)


def _refused_global(message: str) -> str | None:
    """The global a weights-only unpickler refused, from torch's (multi-line) message."""
    for pattern in (r"Unsupported global: GLOBAL ([\w.]+)", r"but got <class '([\w.]+)'>", r"GLOBAL ([\w.]+)",
                    r"Trying to call reduce for callable ([\w.<>]+)"):  # fmt: skip
        m = re.search(pattern, message)
        if m:
            return m.group(1)
    return None


def _first_line(e: BaseException) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    text = lines[0] if lines else type(e).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def git_revision(default: str = "unknown") -> str:
    """The git revision of the checkout this package runs from, ``+dirty`` appended where tracked files differ from
    it, or ``default``. ``QUIETWALK_GIT_REVISION`` overrides it: a copy of the working tree whose ``.git`` is not its
    source (a GPU machine's copy can keep an older HEAD under newer files) is told the revision it runs."""
    import os
    import subprocess

    if os.environ.get("QUIETWALK_GIT_REVISION"):
        return os.environ["QUIETWALK_GIT_REVISION"]
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        rev = out.stdout.strip()
        if not rev:
            return default
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                capture_output=True, text=True, timeout=5)  # fmt: skip
        return rev + ("+dirty" if status.returncode == 0 and status.stdout.strip() else "")
    except Exception:
        return default


def _json_default(o: Any):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


