"""``quietwalk play``: roll out a trained policy and measure locomotion and GRF metrics.

Reports velocity-tracking error, fall rate (episodes that end in a fall), per-foot peak and mean GRF, landing force
(GRF max at touchdown) and touchdown speed; optionally records the rollout for the noise measure / GRF dataset.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from ..io import atomic_write_json


def load_policy_any(path: str | Path, device: str = "cpu"):
    """(policy callable, env config) from a training checkpoint (.pt with our format) or a TorchScript export.

    A checkpoint's actor runs on ``device`` (the rollout's device); a TorchScript export runs on the CPU."""
    from ..envs.config import g1_flat
    from .export import build_actor_from_checkpoint, load_exported_policy
    from .train import CHECKPOINT_FORMAT

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy/checkpoint not found: {path}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=False)
        is_ckpt = isinstance(obj, dict) and obj.get("format") == CHECKPOINT_FORMAT
    except Exception:
        is_ckpt = False
    if is_ckpt:
        actor, cfg, _ = build_actor_from_checkpoint(path, device)

        from tensordict import TensorDict

        def policy(obs):
            with torch.no_grad():
                return actor(TensorDict({"policy": obs.to(device)}, batch_size=[obs.shape[0]])).to(obs.device)

        return policy, cfg.env
    policy, meta = load_exported_policy(path)
    env_cfg = g1_flat(num_envs=1, device="cpu", action_mode=meta.get("action_mode", "offset"))
    return policy, env_cfg


def play(path, *, num_envs: int = 64, device: str = "cpu", seconds: float = 20.0, command=(1.2, 0.0, 0.0),
         record: str | None = None, json_path: str | None = None, html: str | None = None, seed: int = 0,
         viewer_args=None) -> dict:  # fmt: skip
    from ..envs.g1 import G1Env
    from ..eval.rollout import RolloutRecorder

    policy, env_cfg = load_policy_any(path, device)
    cfg = dataclasses.replace(env_cfg, num_envs=num_envs, device=device, seed=seed, reset_yaw=False)
    cfg.commands = dataclasses.replace(cfg.commands, fixed=tuple(float(c) for c in command))
    cfg.noise = dataclasses.replace(cfg.noise, enabled=False)
    env = G1Env(cfg)
    rec = RolloutRecorder(env, worlds=list(range(min(num_envs, 8)))) if (record or html) else None
    from ..viz.commands import live_viewer_from_args

    live = live_viewer_from_args(viewer_args, env) if viewer_args is not None else None
    steps = int(round(seconds / env.dt))
    obs = env.get_observations()
    err_v, err_w, falls, episodes = [], [], 0, 0
    landing, td_speed, peak = [], [], torch.zeros(num_envs, 2, device=env.device)
    grf_sum = torch.zeros(num_envs, 2, device=env.device)
    alive = torch.ones(num_envs, dtype=torch.bool, device=env.device)
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, dones, extras = env.step(policy(obs["policy"]))
            fell = (dones > 0) & (extras["time_outs"] == 0)
            falls += int((fell & alive).sum())
            alive &= ~fell  # count each world's first fall; a world's later episodes are not scored
            err_v.append(torch.linalg.norm(env.commands[:, :2] - env.base_lin_vel[:, :2], dim=1)[alive])
            err_w.append((env.commands[:, 2] - env.base_ang_vel[:, 2]).abs()[alive])
            first = env.first_contact > 0
            landing.append(env.grf_max[first & alive[:, None]])
            td_speed.append(env._touchdown_speed[first & alive[:, None]])
            peak = torch.maximum(peak, env.grf_max)
            grf_sum += env.grf_mean
            if rec is not None:
                rec.record()
            if live is not None:
                live.update()
    if live is not None:
        live.close()
    cat = lambda xs: torch.cat(xs).float().cpu().numpy() if xs else np.zeros(0)  # noqa: E731
    lv, la, ts = cat(landing), cat(err_v), cat(td_speed)
    metrics = {
        "policy": str(path), "num_envs": num_envs, "seconds": seconds, "command": list(command),
        "lin_vel_tracking_error_m_s": float(la.mean()) if la.size else float("nan"),
        "yaw_rate_tracking_error_rad_s": float(cat(err_w).mean()),
        "fall_rate": falls / num_envs,
        "peak_grf_N": peak.amax(0).tolist(), "mean_grf_N": (grf_sum / steps).mean(0).tolist(),
        "landing_force_mean_N": float(lv.mean()) if lv.size else 0.0,
        "landing_force_p95_N": float(np.percentile(lv, 95)) if lv.size else 0.0,
        "touchdown_speed_mean_m_s": float(ts.mean()) if ts.size else 0.0,
        "touchdowns": int(lv.size),
    }  # fmt: skip
    if rec is not None and record:
        rec.save(record)
        metrics["rollout"] = str(record)
    if rec is not None and html:
        from ..viz.meshcat_viewer import write_rollout_html

        write_rollout_html(rec.arrays(), html)
        metrics["html"] = str(html)
    if json_path:
        atomic_write_json(json_path, metrics)
    return metrics
