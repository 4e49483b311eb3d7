"""``quietwalk play`` and ``play --suite`` as compositions of the rollout stage: one cell (or the suite's cells) of
one policy, the metrics averaged over the worlds."""

from __future__ import annotations

from pathlib import Path

from ..io import atomic_savez, atomic_write_json
from .cells import Cell, run_cells


def play(path, *, num_envs: int = 64, device: str = "cpu", seconds: float = 20.0, command=(1.2, 0.0, 0.0),
         record: str | None = None, json_path: str | None = None, seed: int = 0, settle_s: float = 2.0,
         observers: tuple = (), keep_arrays: bool = False) -> dict:  # fmt: skip
    """Roll out the policy at ``path`` (export or checkpoint) under a held ``command`` (vx, vy [m/s], yaw rate
    [rad/s]) in ``num_envs`` worlds from a standing start, on the policy's own footwear and floor. Tracking, GRF and
    landings are scored after ``settle_s`` [s] over worlds not fallen (the first steps from rest are not the gait's);
    falls cover the whole rollout. ``record`` saves
    the first 8 worlds' rollout (``*.rollout.npz``); ``keep_arrays`` returns it under ``"_arrays"``."""
    from ..policies import load_policy

    pol = load_policy(path, device)
    want = bool(record or keep_arrays)
    run = run_cells(pol, [Cell("play", tuple(float(c) for c in command))], trials=num_envs, seconds=seconds,
                    settle_s=settle_s, device=device, seed=seed, record=want,
                    record_worlds=list(range(min(num_envs, 8))) if want else None, observers=observers)  # fmt: skip
    s = run.stats()["play"]
    mean = lambda k: s[k]["mean"]  # noqa: E731
    metrics = {
        "policy": str(path), "num_envs": num_envs, "seconds": seconds, "settle_s": settle_s, "command": list(command),
        "lin_vel_tracking_error_m_s": mean("lin_vel_error_m_s"),
        "yaw_rate_tracking_error_rad_s": mean("yaw_rate_error_rad_s"),
        "mean_velocity_error_m_s": mean("mean_velocity_error_m_s"),
        "mean_yaw_rate_error_rad_s": mean("mean_yaw_rate_error_rad_s"),
        "achieved_velocity": mean("achieved_velocity"),  # [vx m/s, vy m/s, yaw rate rad/s], pelvis frame, after settle
        "fall_rate": s["fall_rate"]["mean"], "peak_grf_N": float(run.worlds["peak_grf_n"].max()),
        "mean_grf_N": mean("mean_grf_n"), "landing_force_mean_N": mean("landing_force_n"),
        "touchdown_speed_mean_m_s": mean("touchdown_speed_m_s"), "touchdowns": int(run.worlds["touchdowns"].sum()),
        "gait": {k: s[k]["mean"] for k in ("touchdowns_per_foot_per_s", "swing_duration_s", "swing_clearance_m",
                                           "duty_factor", "double_support_share", "foot_slip_m_per_step", "peak_grf_bw",
                                           "torso_pitch_rms_rad", "torso_roll_rms_rad", "tap_share")},
    }  # fmt: skip
    if record:
        atomic_savez(record, **run.arrays)
        metrics["rollout"] = str(record)
    if json_path:
        atomic_write_json(json_path, metrics)
    if keep_arrays:
        metrics["_arrays"] = run.arrays
    return metrics


def play_suite(path, *, names=None, json_path: str | None = None, num_envs: int = 4, device: str = "cpu",
               seconds: float = 10.0, settle_s: float = 2.0, seed: int = 0,
               robustness: bool = True) -> dict:  # fmt: skip
    """The issue-20 suite (``eval.suite``) for the policy at ``path``: every command (or the named) and the
    robustness block as worlds of one env, ``num_envs`` trials each; written atomically to ``json_path``."""
    from ..policies import load_policy
    from .suite import run_suite

    out = run_suite(load_policy(path, device), names=names, trials=num_envs, seconds=seconds, settle_s=settle_s,
                    device=device, seed=seed, robustness=robustness)  # fmt: skip
    out["policy"] = str(Path(path))
    if json_path:
        atomic_write_json(json_path, out)
    return out
