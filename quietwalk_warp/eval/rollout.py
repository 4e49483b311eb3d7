"""Record env rollouts into the versioned ``*.rollout.npz`` format (docs/formats.md) and read them back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io import atomic_savez, git_revision

ROLLOUT_FORMAT, ROLLOUT_VERSION = "quietwalk-rollout", 1
_PER_STEP = ("grf", "grf_max", "grf_mean", "contact", "foot_pos", "foot_vel", "body_q", "joint_q", "base_lin_vel",
             "command")  # fmt: skip


class RolloutRecorder:
    """Copy the env's per-step buffers to host memory (one device->host copy per recorded step)."""

    def __init__(self, env, worlds: list[int] | None = None, max_steps: int | None = None):
        self.env = env
        self.worlds = list(range(env.num_envs)) if worlds is None else list(worlds)
        bad = [w for w in self.worlds if not 0 <= w < env.num_envs]
        if bad:
            raise ValueError(f"worlds: indices {bad} out of range [0, {env.num_envs})")
        self.max_steps = max_steps
        self.frames: dict[str, list[np.ndarray]] = {k: [] for k in _PER_STEP}
        self.frames["grf_pred"] = []

    def record(self, grf_pred=None) -> None:
        if self.max_steps is not None and len(self.frames["grf"]) >= self.max_steps:
            return
        e, w = self.env, self.worlds
        get = lambda t: t[w].detach().cpu().numpy()  # noqa: E731
        self.frames["grf"].append(get(e.grf))
        self.frames["grf_max"].append(get(e.grf_max))
        self.frames["grf_mean"].append(get(e.grf_mean))
        self.frames["contact"].append(get(e.contact))
        self.frames["foot_pos"].append(get(e.sole_pos))
        self.frames["foot_vel"].append(get(e.sole_vel))
        self.frames["body_q"].append(get(e._body_q))
        self.frames["joint_q"].append(get(e.q))
        self.frames["base_lin_vel"].append(get(e.base_lin_vel))
        self.frames["command"].append(get(e.commands))
        if grf_pred is not None:
            self.frames["grf_pred"].append(grf_pred[w].detach().cpu().numpy())

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.frames["grf"]:
            raise ValueError("rollout: nothing recorded")
        out = {k: np.stack(v).astype(np.bool_ if k == "contact" else np.float32) for k, v in self.frames.items() if v}
        e = self.env
        meta = {
            "format": ROLLOUT_FORMAT, "version": ROLLOUT_VERSION, "dt": e.dt, "sim_dt": e.cfg.sim_dt,
            "num_worlds": len(self.worlds), "worlds": self.worlds,
            "footwear": [e.footwear[i] for i in self.worlds], "surface": [e.surface[i] for i in self.worlds],
            "body_names": e.sim.body_names, "foot_body_index": e.sim.foot_body, "mjcf": str(e.cfg.mjcf or ""),
            "git": git_revision(),
        }  # fmt: skip
        out["meta"] = np.array(json.dumps(meta))
        return out

    def save(self, path: str | Path) -> Path:
        return atomic_savez(path, **self.arrays())


def load_rollout(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a rollout; raise ValueError on a file that is not one (naming what is wrong)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"rollout not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as e:  # zipfile / format errors
        raise ValueError(f"rollout {path}: not a readable .npz ({e})") from e
    if "meta" not in data:
        raise ValueError(f"rollout {path}: missing 'meta'")
    meta = json.loads(str(data.pop("meta")))
    if meta.get("format") != ROLLOUT_FORMAT or int(meta.get("version", -1)) > ROLLOUT_VERSION:
        raise ValueError(f"rollout {path}: format {meta.get('format')!r} v{meta.get('version')} not supported")
    for k in ("grf", "contact"):
        if k not in data:
            raise ValueError(f"rollout {path}: missing array {k!r}")
    return data, meta
