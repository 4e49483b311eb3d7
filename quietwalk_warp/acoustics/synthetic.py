"""Synthetic walking rollouts in the docs/formats.md layout (version 1), for tests and for trying the noise measure
before a simulator rollout exists.

A periodic biped gait per world: each foot is in stance for ``stance_fraction`` of the gait period (right foot half a
period behind the left); in swing the sole follows z = h sin(pi u) with h chosen so it lands at exactly
``touchdown_speed_mps``. The vertical GRF in stance is a double hump carrying the body weight plus an impact
transient A (t/tau_i) exp(1 - t/tau_i) (tau_i = 8 ms) whose impulse is ``impact_mass_kg`` x touchdown speed. GRF is
evaluated at ``substeps`` physics substeps per control step: ``grf`` is the last substep, ``grf_max``/``grf_mean``
the max/mean over the step, ``contact`` = max > 1 N. Record k covers the substeps in ((k-1) dt, k dt].
Each world gets a random gait phase (``seed``) so touchdowns fall at different points of the control step.
In the 500 Hz touchdown windows (``windows=True``) the striking point sinks as the transient stops ``impact_mass_kg``:
its descent v_td (1 + t/tau_i) exp(-t/tau_i) is what that impulse leaves, so the windows show that mass arrested.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..io import atomic_savez

__all__ = ["synthetic_rollout", "write_rollout"]

_BODY_NAMES = ["pelvis", "left_ankle_roll_link", "right_ankle_roll_link"]
_IMPACT_TIME_S = 0.008
_G = 9.81


def _per_world(value, n: int, name: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} must be finite and >= 0 (scalar or one per world)")
    return a


def _names(value, n: int, name: str) -> list[str]:
    names = [value] * n if isinstance(value, str) else [str(v) for v in value]
    if len(names) != n:
        raise ValueError(f"{name} needs one name per world ({n}), got {len(names)}")
    return names


def synthetic_rollout(
    num_worlds: int = 4,
    duration_s: float = 4.0,
    *,
    dt: float = 0.02,
    substeps: int = 10,
    footwear: str | list[str] = "barefoot",
    surface: str | list[str] = "concrete",
    gait_period_s: float = 0.8,
    stance_fraction: float = 0.6,
    touchdown_speed_mps=0.4,
    forward_speed_mps: float = 0.6,
    body_mass_kg: float = 33.34,
    impact_mass_kg: float = 10.0,
    force_scale=1.0,
    step_width_m: float = 0.2,
    seed: int = 0,
    include_bodies: bool = True,
    windows: bool = False,
) -> dict[str, np.ndarray]:
    """Arrays of a synthetic rollout (float32, ``contact`` bool, ``meta`` 0-d JSON string).

    ``touchdown_speed_mps`` and ``force_scale`` may be one value per world. ``include_bodies=False`` leaves out
    ``body_q`` (T x N x 3 x 7), ``joint_q``, ``base_lin_vel`` and ``command`` to save memory in benchmarks.
    ``windows=True`` adds the 500 Hz touchdown windows ``td_index``, ``td_grf``, ``td_sole_z`` (``windows``).
    """
    n = int(num_worlds)
    t_steps = int(round(duration_s / dt))
    if n < 1 or t_steps < 1:
        raise ValueError(f"need num_worlds >= 1 and duration_s >= dt, got {num_worlds}, {duration_s}")
    if not (0.0 < stance_fraction < 1.0) or gait_period_s <= 0 or dt <= 0 or substeps < 1:
        raise ValueError("need 0 < stance_fraction < 1, gait_period_s > 0, dt > 0, substeps >= 1")
    v_td = _per_world(touchdown_speed_mps, n, "touchdown_speed_mps")
    scale = _per_world(force_scale, n, "force_scale")
    rng = np.random.default_rng(seed)
    phase0 = rng.uniform(0.0, 1.0, n)
    t_stance = stance_fraction * gait_period_s
    t_swing = gait_period_s - t_stance
    stride = forward_speed_mps * gait_period_s
    weight = body_mass_kg * _G
    amp = impact_mass_kg * v_td / (_IMPACT_TIME_S * np.e)  # (N,)
    lift = v_td * t_swing / np.pi

    def phase(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cycle, u) for times t (..., 1, 1) -> arrays (..., N, 2)."""
        ph = t / gait_period_s + phase0[:, None] + 0.5 * np.arange(2)[None, :]
        cycle = np.floor(ph)
        return cycle, ph - cycle

    def grf_at(t: np.ndarray) -> np.ndarray:
        _, u = phase(t)
        in_stance = u < stance_fraction
        us = np.clip(u / stance_fraction, 0.0, 1.0)
        ts = u * gait_period_s
        hump = 0.5 * weight * (1.15 * np.sin(np.pi * us) - 0.2 * np.sin(3 * np.pi * us))
        impact = amp[:, None] * (ts / _IMPACT_TIME_S) * np.exp(1.0 - ts / _IMPACT_TIME_S)
        return np.where(in_stance, np.maximum(hump + impact, 0.0) * scale[:, None], 0.0)

    out: dict[str, np.ndarray] = {k: np.zeros((t_steps, n, 2), np.float32) for k in ("grf", "grf_max", "grf_mean")}
    chunk = max(1, 2_000_000 // (substeps * n * 2))  # bounded memory: ~16 MB of substep forces at a time
    for k0 in range(0, t_steps, chunk):
        k = np.arange(k0, min(t_steps, k0 + chunk))
        sub_t = (k[:, None] - 1) * dt + (np.arange(substeps)[None, :] + 1) * dt / substeps
        grf_sub = grf_at(sub_t[:, :, None, None])  # (chunk, S, N, 2)
        out["grf"][k] = grf_sub[:, -1]
        out["grf_max"][k] = grf_sub.max(axis=1)
        out["grf_mean"][k] = grf_sub.mean(axis=1)
    out["contact"] = out["grf_max"] > 1.0
    t_rec = (np.arange(t_steps) * dt)[:, None, None]
    cycle, u = phase(t_rec)
    in_stance = u < stance_fraction
    usw = np.clip((u - stance_fraction) / (1.0 - stance_fraction), 0.0, 1.0)
    x_land = (cycle - 0.5 * np.arange(2)) * stride  # each foot lands half a stride ahead of the other
    x = np.where(in_stance, x_land, x_land + stride * (usw - np.sin(2 * np.pi * usw) / (2 * np.pi)))
    vx = np.where(in_stance, 0.0, stride / t_swing * (1.0 - np.cos(2 * np.pi * usw)))
    z = np.where(in_stance, 0.0, lift[:, None] * np.sin(np.pi * usw))
    vz = np.where(in_stance, 0.0, lift[:, None] * np.pi / t_swing * np.cos(np.pi * usw))
    y = np.broadcast_to(np.array([0.5, -0.5]) * step_width_m, x.shape)
    out["foot_pos"] = np.stack([x, y, z], axis=-1).astype(np.float32)
    out["foot_vel"] = np.stack([vx, np.zeros_like(vx), vz], axis=-1).astype(np.float32)
    if include_bodies:
        from ..robot import DEFAULT_PELVIS_HEIGHT, DEFAULT_POSE

        body_q = np.zeros((t_steps, n, len(_BODY_NAMES), 7), dtype=np.float32)
        body_q[..., 6] = 1.0
        body_q[:, :, 0, 0] = forward_speed_mps * t_rec[:, :, 0]
        body_q[:, :, 0, 2] = DEFAULT_PELVIS_HEIGHT
        body_q[:, :, 1:, :3] = out["foot_pos"] + np.array([-0.035, 0.0, 0.035], dtype=np.float32)
        out["body_q"] = body_q
        out["joint_q"] = np.broadcast_to(DEFAULT_POSE, (t_steps, n, DEFAULT_POSE.shape[0])).astype(np.float32)
        out["base_lin_vel"] = np.broadcast_to(np.array([forward_speed_mps, 0, 0], np.float32), (t_steps, n, 3)).copy()
        out["command"] = out["base_lin_vel"].copy()
    meta = {
        "format": "quietwalk-rollout", "version": 1, "dt": dt, "sim_dt": dt / substeps, "num_worlds": n,
        "footwear": _names(footwear, n, "footwear"), "surface": _names(surface, n, "surface"),
        "body_names": _BODY_NAMES, "foot_body_index": [1, 2], "mjcf": "synthetic", "git": "synthetic",
        "generator": "quietwalk_warp.acoustics.synthetic", "touchdown_speed_mps": v_td.tolist(),
    }  # fmt: skip
    if windows:
        from .windows import touchdown_windows

        sub_t = (np.arange(t_steps)[:, None] - 1) * dt + (np.arange(substeps)[None, :] + 1) * dt / substeps
        grf_sub = np.moveaxis(grf_at(sub_t[:, :, None, None]), 1, -1)  # (T, N, 2, S)
        _, u_sub = phase(sub_t[:, :, None, None])
        usw_sub = np.clip((u_sub - stance_fraction) / (1.0 - stance_fraction), 0.0, 1.0)
        # in stance: the sinking the transient arrests (impulse impact_mass_kg x v_td over ~4 tau_i)
        x_st = u_sub * gait_period_s / _IMPACT_TIME_S
        sink = -v_td[:, None] * _IMPACT_TIME_S * (2.0 - (2.0 + x_st) * np.exp(-x_st))
        z_sub = np.where(u_sub < stance_fraction, sink, lift[:, None] * np.sin(np.pi * usw_sub))
        out.update(touchdown_windows(grf_sub, np.moveaxis(z_sub, 1, -1), out["contact"]))
    out["meta"] = np.array(json.dumps(meta))
    return out


def write_rollout(path: str | os.PathLike, arrays: dict[str, np.ndarray]):
    """Write rollout arrays as a compressed ``.npz`` (atomically). Returns the path."""
    if "meta" not in arrays:
        raise ValueError("rollout arrays need 'meta'")
    return atomic_savez(path, **arrays)
