"""Synthetic GRF datasets for tests and smoke runs (no simulator): gait-like G1 joint trajectories with GRF labels.

Each session is a periodic gait of one motion mode (forward, lateral, backward, turn) at a random cadence, with
smooth random joint noise. Kinematics are generated at 500 Hz (like the simulator), q and qd are sampled at 50 Hz
and qdd is the backward difference of the 50 Hz qd, as a robot computes it. Labels follow centroidal dynamics:
the total vertical force is m (g + z''), with the centre of mass bobbing twice per gait cycle, z = a cos(2 phi),
shared between the feet by the gait phase (single support when |sin phi| > 0.25, linear hand-over in between).
The GRF is thus a known function of the joint-trajectory phase, which the q/qd history encodes; it is *not* a
whole-body simulation (no slip). Insole readings: :func:`quietwalk_warp.grf.insole.simulate_insole`.

Landing peaks (``grf_max``): each touchdown adds a transient A exp(-t / tau) to the foot's 500 Hz force, A = 250 N x
stride fraction x cadence [cycles/s] (faster, longer steps land harder), tau = 6 ms, so it lives inside one or two
50 Hz steps; ``grf_max`` is the max of force + transient over each step's 10 samples. ``grf`` (the label) stays the
transient-free force at the step's first sample, so datasets without the peak field keep their values. With
``impact_kinematics`` each touchdown also bumps the knee and ankle (the only change to the other fields).
"""

from __future__ import annotations

import os

import numpy as np

from quietwalk_warp.robot import DEFAULT_POSE, NUM_JOINTS

from .data import RATE_HZ, DatasetWriter
from .insole import InsoleModel, simulate_insole

MOTION_MODES = ("forward", "lateral", "backward", "turn")
GRAVITY = 9.81
_OVERSAMPLE = 10
# Joint indices of each leg: hip pitch, hip roll, hip yaw, knee, ankle pitch, ankle roll.
_LEGS = ((0, 1, 2, 3, 4, 5), (6, 7, 8, 9, 10, 11))
_SHOULDER_PITCH = (15, 22)


def _smooth_noise(rng: np.random.Generator, num: int, width: int, scale: float, corr_steps: int) -> np.ndarray:
    """Low-pass filtered Gaussian noise (num, width) with std ~ ``scale`` and correlation ~ ``corr_steps``."""
    raw = rng.standard_normal((num + 4 * corr_steps, width))
    kernel = np.exp(-0.5 * (np.arange(-2 * corr_steps, 2 * corr_steps + 1) / corr_steps) ** 2)
    kernel /= np.sqrt((kernel**2).sum())
    out = np.stack([np.convolve(raw[:, j], kernel, mode="valid")[:num] for j in range(width)], axis=1)
    return scale * out


LANDING_TAU_S = 0.006
"""Decay time [s] of the synthetic touchdown transient."""


def _since_touchdown(gait_sin: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(num, 2) [s] time since each foot's latest touchdown (inf before the first) from each foot's sin(phase) (num, 2):
    loading starts where it rises through -0.25 (see the hand-over in :func:`synthetic_session`); t (num,) [s]."""
    out = np.full(gait_sin.shape, np.inf)
    for foot in range(2):
        s = gait_sin[:, foot]
        touchdowns = np.flatnonzero((s[:-1] < -0.25) & (s[1:] >= -0.25)) + 1
        last = np.full(t.shape, -1)
        last[touchdowns] = touchdowns
        last = np.maximum.accumulate(last)  # index of the latest touchdown at or before each sample
        out[:, foot] = np.where(last >= 0, t - t[np.maximum(last, 0)], np.inf)
    return out


def synthetic_session(
    rng: np.random.Generator,
    *,
    steps: int,
    motion_mode: str,
    rate_hz: float = RATE_HZ,
    mass_kg: float = 35.0,
    insole: InsoleModel | None = None,
    impact_kinematics: bool = False,
) -> dict[str, np.ndarray]:
    """One session's arrays (``steps`` rows at ``rate_hz``) in the dataset schema, incl. grf, grf_max and grf_insole.
    ``impact_kinematics``: each touchdown also jolts that leg's knee and ankle (as a real landing decelerates them),
    so the landing peak shows in the proprioception, not only in the gait phase."""
    if motion_mode not in MOTION_MODES:
        raise ValueError(f"synthetic_session: motion_mode must be one of {MOTION_MODES}, got {motion_mode!r}")
    if steps < 2:
        raise ValueError(f"synthetic_session: steps must be >= 2, got {steps}")
    dt = 1.0 / (rate_hz * _OVERSAMPLE)
    num = steps * _OVERSAMPLE
    t = np.arange(num) * dt
    cadence = rng.uniform(0.8, 1.3)  # gait cycles per second
    speed = rng.uniform(0.4, 1.0)  # fraction of the largest stride
    omega = 2.0 * np.pi * cadence
    phi = rng.uniform(0, 2 * np.pi) + omega * t
    q = np.tile(DEFAULT_POSE.astype(np.float64), (num, 1))
    for leg, psi in zip(_LEGS, (phi, phi + np.pi)):
        swing = np.maximum(0.0, -np.sin(psi)) ** 2  # leg in swing while sin(psi) < 0
        stride = speed * np.cos(psi)
        if motion_mode == "forward":
            q[:, leg[0]] += -0.35 * stride
        elif motion_mode == "backward":
            q[:, leg[0]] += 0.30 * stride
        elif motion_mode == "lateral":
            q[:, leg[1]] += 0.15 * stride
        else:
            q[:, leg[2]] += 0.25 * stride
        q[:, leg[3]] += 0.6 * speed * swing
        q[:, leg[0]] += -0.3 * speed * swing
        q[:, leg[4]] += -0.25 * speed * swing + 0.05 * np.sin(psi)
    for arm, psi in zip(_SHOULDER_PITCH, (phi + np.pi, phi)):
        q[:, arm] += 0.2 * speed * np.cos(psi)
    q += _smooth_noise(rng, num, NUM_JOINTS, 0.02, 5 * _OVERSAMPLE)
    since = _since_touchdown(np.stack([np.sin(phi), np.sin(phi + np.pi)], axis=1), t)
    amplitude = 250.0 * speed * cadence  # [N] of the touchdown transient
    if impact_kinematics:  # the landing jolts knee and ankle: a bump of ~0.02 rad per 250 N peaking 10 ms after it
        s = np.minimum(since, 1.0) / 0.01  # [10 ms]; capped: no touchdown yet is a long time ago
        bump = 0.02 * amplitude / 250.0 * s * np.exp(1.0 - s)
        for foot, leg in enumerate(_LEGS):
            q[:, leg[3]] += bump[:, foot]
            q[:, leg[4]] -= 0.5 * bump[:, foot]
    qd_fine = np.gradient(q, dt, axis=0)
    # Pelvis tilt: small roll with the gait, pitch bob at twice the cadence.
    roll = 0.03 * np.sin(phi) + _smooth_noise(rng, num, 1, 0.005, 10 * _OVERSAMPLE)[:, 0]
    pitch = 0.02 * np.sin(2 * phi) + rng.uniform(-0.03, 0.03)
    gravity = np.stack([np.sin(pitch), -np.sin(roll) * np.cos(pitch), -np.cos(roll) * np.cos(pitch)], axis=1)
    yaw_rate = (rng.uniform(0.5, 1.0) if motion_mode == "turn" else 0.0) * np.ones(num)
    ang_vel = np.stack([np.gradient(roll, dt), np.gradient(pitch, dt) if np.ndim(pitch) else 0 * t, yaw_rate], axis=1)
    # Centroidal vertical dynamics: sum f = m (g + z''), z = a cos(2 phi).
    bob = rng.uniform(0.008, 0.02) * speed
    total = mass_kg * (GRAVITY - bob * (2 * omega) ** 2 * np.cos(2 * phi))
    left_share = np.clip((np.sin(phi) + 0.25) / 0.5, 0.0, 1.0)
    grf = np.stack([total * left_share, total * (1.0 - left_share)], axis=1)
    grf_max = grf + amplitude * np.exp(-since / LANDING_TAU_S)
    grf_max = grf_max.reshape(steps, _OVERSAMPLE, 2).max(axis=1)
    pick = slice(0, num, _OVERSAMPLE)
    qd = qd_fine[pick]
    qdd = np.zeros_like(qd)
    qdd[1:] = np.diff(qd, axis=0) * rate_hz
    command = {
        "forward": (1.2 * speed, 0.0, 0.0),
        "backward": (-0.8 * speed, 0.0, 0.0),
        "lateral": (0.0, 0.5 * speed, 0.0),
        "turn": (0.0, 0.0, float(yaw_rate[0])),
    }[motion_mode]
    grf_50 = grf[pick]
    grf_insole, cells = simulate_insole(grf_50, rng, insole or InsoleModel())
    # Joint torques a robot would log: each stance leg's hip pitch, knee and ankle pitch carry its vertical force
    # through fixed lever arms [m] (a crude stand-in for J^T f) plus a pose-dependent gravity part and noise.
    tau = np.zeros((steps, NUM_JOINTS))
    for foot, leg in enumerate(_LEGS):
        for joint, arm in ((leg[0], 0.12), (leg[3], -0.20), (leg[4], 0.08)):
            tau[:, joint] = arm * grf_50[:, foot] + 5.0 * np.sin(q[pick][:, joint])
    tau += rng.normal(0.0, 0.5, tau.shape)
    # the step means (no random draws: the other fields stay as they were): torques averaged with the previous
    # frame's, and an accelerometer that reads the vertical force over a 35 kg body plus the pelvis tilt
    tau_mean = 0.5 * (tau + np.concatenate([tau[:1], tau[:-1]]))
    imu_acc = -9.81 * gravity[pick]
    imu_acc[:, 2] += grf_50.sum(1) / 35.0 - 9.81
    def f32(a):
        return np.ascontiguousarray(a, dtype=np.float32)
    return {
        "q": f32(q[pick]),
        "qd": f32(qd),
        "qdd": f32(qdd),
        "base_ang_vel": f32(ang_vel[pick]),
        "projected_gravity": f32(gravity[pick]),
        "grf": f32(grf_50),
        "grf_max": f32(grf_max),
        "grf_insole": grf_insole,
        "insole_cells": cells,
        "contact": grf_50 > 1.0,
        "command": f32(np.tile(command, (steps, 1))),
        "tau": f32(tau),
        "tau_mean": f32(tau_mean),
        "imu_acc": f32(imu_acc),
        "time": np.arange(steps) / rate_hz,
    }


def write_synthetic_dataset(
    path: str | os.PathLike,
    *,
    num_sessions: int = 8,
    num_test_sessions: int = 4,
    steps: int = 300,
    seed: int = 0,
    insole: InsoleModel | None = None,
    pairings: tuple[tuple[str, str], ...] = (("barefoot", "flat"),),
    test_pairings: tuple[tuple[str, str], ...] | None = None,
    impact_kinematics: bool = False,
) -> str:
    """Write a synthetic dataset: ``num_sessions`` train/val ("auto") and ``num_test_sessions`` test sessions,
    cycling through the four motion modes and the (footwear, surface) ``pairings`` (test sessions: ``test_pairings``,
    default the same); the labels do not depend on the pairing. ``impact_kinematics``: see :func:`synthetic_session`.
    Returns the path."""
    rng = np.random.default_rng(seed)
    insole = insole or InsoleModel()
    meta = {
        "source": "synthetic",
        "generator": __name__,
        "seed": seed,
        "insole": insole.to_dict(),
        "robot": "unitree_g1_29dof",
        "impact_kinematics": bool(impact_kinematics),
    }
    with DatasetWriter(path, meta) as writer:
        for k in range(num_sessions + num_test_sessions):
            mode = MOTION_MODES[k % len(MOTION_MODES)]
            arrays = synthetic_session(rng, steps=steps, motion_mode=mode, insole=insole,
                                       impact_kinematics=impact_kinematics)
            split = "test" if k >= num_sessions else "auto"
            cycle = pairings if split == "auto" else (test_pairings or pairings)
            footwear, surface = cycle[(k if split == "auto" else k - num_sessions) % len(cycle)]
            writer.add_session(
                arrays,
                {"session": f"synth{k:03d}", "footwear": footwear, "surface": surface, "motion_mode": mode,
                 "controller": "synthetic", "split": split},
            )  # fmt: skip
    return str(path)
