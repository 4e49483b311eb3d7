"""The gait clock (``G1EnvConfig.gait``): phase, contact schedule and swing-height reference, from episode time.

Each world's phase lives in ``env.gait_phase`` and advances by dt / period every step (``advance_phase``); at one
period (the default) it is exactly frac(t / period) of the episode time, so resets, snapshots and random
episode-length starts set it from the step count (``sync_phase``). With ``period_fast`` the period follows the planar
command speed (``stride_period``) and the phase integrates it, continuous when a command changes mid-episode. The
left foot runs at phi, the right at phi + 0.5. A foot is
scheduled in stance while its phase is below ``stance_fraction``; in swing its progress s = (phase - stance) /
(1 - stance) in [0, 1) sets the sole-height reference h(s) = swing_height * sin(pi s). Worlds whose command is
(near) zero are scheduled with both feet down (stand still).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:  # pragma: no cover
    from .g1 import G1Env

FOOT_PHASE_OFFSET = (0.0, 0.5)
"""Phase offsets of the left and right foot: a walk (the feet half a stride apart)."""


def stride_period(gait, commands: torch.Tensor) -> torch.Tensor:
    """(N,) [s] the stride period at each world's command (N, 3): ``gait.period`` up to ``gait.speeds[0]`` of planar
    speed, ``gait.period_fast`` from ``gait.speeds[1]``, linear between; ``gait.period`` everywhere when
    ``period_fast`` is 0."""
    if not gait.period_fast > 0:
        return torch.full_like(commands[:, 0], gait.period)
    lo, hi = gait.speeds
    s = ((torch.linalg.norm(commands[:, :2], dim=1) - lo) / (hi - lo)).clamp(0.0, 1.0)
    return gait.period + s * (gait.period_fast - gait.period)


def sync_phase(env: G1Env) -> None:
    """Set every world's phase from its episode time at its current command's period (after random episode-length
    starts, or a snapshot without a phase): exact for one period; for a speed-dependent one, the phase the world
    would have had under its current command since the episode began."""
    gait, t = env.cfg.gait, env.episode_length_buf.float() * env.dt
    period = stride_period(gait, env.commands) if gait.period_fast > 0 else gait.period
    torch.remainder(t / period, 1.0, out=env.gait_phase)


def advance_phase(env: G1Env) -> None:
    """One control step of the clock (in place, inside the captured step): frac(t / period) at one period (the
    step count is exact), else phi += dt / period(command)."""
    if env.cfg.gait.period_fast > 0:
        env.gait_phase.add_(env.dt / stride_period(env.cfg.gait, env.commands)).remainder_(1.0)
    else:
        sync_phase(env)


def gait_phase(env: G1Env) -> torch.Tensor:
    """(N,) phase phi in [0, 1) of each world's gait clock."""
    return env.gait_phase


def foot_phases(env: G1Env) -> torch.Tensor:
    """(N, 2) each foot's phase in [0, 1)."""
    return torch.remainder(gait_phase(env)[:, None] + env.gait_phase_offset, 1.0)


def standing(env: G1Env) -> torch.Tensor:
    """(N,) bool: the command is (near) zero, so both feet are scheduled down."""
    return torch.linalg.norm(env.commands, dim=1) < env.cfg.gait.stand_command


def stance_scheduled(env: G1Env) -> torch.Tensor:
    """(N, 2) bool: the foot is scheduled on the ground (its phase below the stance fraction, or standing)."""
    return (foot_phases(env) < env.cfg.gait.stance_fraction) | standing(env)[:, None]


def swing_height_reference(env: G1Env) -> torch.Tensor:
    """(N, 2) [m] the sole height the schedule asks for: 0 in stance, swing_height * sin(pi s) in swing."""
    g = env.cfg.gait
    s = ((foot_phases(env) - g.stance_fraction) / (1.0 - g.stance_fraction)).clamp(0.0, 1.0)
    h = g.swing_height * torch.sin(math.pi * s)
    return h.masked_fill(stance_scheduled(env), 0.0)


def clock_observation(env: G1Env) -> torch.Tensor:
    """(N, 2) [sin(2 pi phi), cos(2 pi phi)]: the clock in every policy frame."""
    angle = 2.0 * math.pi * gait_phase(env)
    return torch.stack([torch.sin(angle), torch.cos(angle)], dim=1)
