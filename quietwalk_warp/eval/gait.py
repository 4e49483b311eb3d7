"""Gait metrics from per-step contact, sole and force sequences, and the ranges a walk must lie in.

All functions take arrays over time (axis 0, T control steps of ``dt`` seconds) for W worlds and the two feet
(0 left, 1 right) and return per-world values (W,); NaN where a world has no complete swing or stance to measure.
A *swing* is a run of non-contact steps with a contact on both sides; a *stance* a run of contact steps likewise
(runs cut by the window's edges are not measured, so a short window never reports a half step).

The ranges (``GAIT_RANGES``) are those of a G1 walk in the open anchors (unitree_rl_gym G1: 0.8 s gait period,
0.08 m swing height; mjlab G1: 0.1 m clearance; human walking at 1.2 m/s ~0.9 touchdowns per foot per second).
A shuffle (7.7 touchdowns per foot per second, 60 ms swings, 2 cm clearance) fails three of them.
"""

from __future__ import annotations

import numpy as np

GAIT_RANGES: dict[str, tuple[float, float]] = {
    "touchdowns_per_foot_per_s": (1.0, 1.8),
    "swing_duration_s": (0.25, 0.45),
    "swing_clearance_m": (0.05, 0.14),
    "duty_factor": (0.45, 0.75),
    "foot_slip_m_per_step": (0.0, 0.05),
    "torso_tilt_rms_rad": (0.0, 0.1),
    "peak_grf_bw": (1.0, 1.6),
    "tap_share": (0.0, 0.1),
    "leg_clearance_min_m": (0.0, 1.0),
}
"""(low, high) per metric for a moving command. ``peak_grf_bw``: the median over steps of the peak of the step-mean
vertical force (the 50 Hz signal a force insole reports) in body weights; the 500 Hz maximum is reported beside it
(``peak_grf_max_bw``) but not judged, its contact transient being what D2 lowers. ``tap_share``: the share of
stances shorter than ``TAP_MAX_S``, the brief touches of a swing foot a policy can use to unload the stance foot
under an impact penalty (round 1 of D2 did: 1.6-2.3 touchdowns per foot per second). ``leg_clearance_min_m``: the
closest a swing foot's spheres come to the other leg's shank (``envs.leg_clearance``'s capsule) over the walk, >= 0:
no foot inside the other shank, which the env does not collide but a G1 does; judged only where it was measured
(``OPTIONAL_GAIT_METRICS``)."""

OPTIONAL_GAIT_METRICS = ("leg_clearance_min_m",)
"""``GAIT_RANGES`` metrics judged only where a value is present and finite: results written before they existed (and
records without the body poses they need) lack them."""

TAP_MAX_S = 0.1
"""[s] a stance shorter than this is a tap, not a step (a G1 walk's stances last 0.4-0.5 s)."""

STANDING_MAX_TOUCHDOWNS = 0.1
"""[touchdowns per foot per second] at most, under a zero command (no stepping in place)."""


def _runs(mask: np.ndarray):
    """Interior runs of True in a 1-D bool array: list of (start, stop) with a False on both sides."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(a, b) for a, b in zip(starts, stops) if a > 0 and b < len(mask)]


def touchdowns_per_foot_per_s(contact: np.ndarray, dt: float) -> np.ndarray:
    """(W,) rising edges of contact (T, W, 2) per foot per second."""
    c = contact.astype(bool)
    edges = (c[1:] & ~c[:-1]).sum(axis=(0, 2))
    return edges / (2.0 * max(len(c) - 1, 1) * dt)


def _per_run(contact, values, dt, *, swing: bool, reduce) -> np.ndarray:
    """(W,) the mean over complete runs (swings or stances) of ``reduce(values[run], dt)``, both feet pooled."""
    t, w, _ = contact.shape
    out = np.full(w, np.nan)
    for i in range(w):
        got = []
        for f in range(2):
            mask = ~contact[:, i, f] if swing else contact[:, i, f]
            for a, b in _runs(mask):
                got.append(reduce(None if values is None else values[a:b, i, f], (b - a) * dt))
        if got:
            out[i] = float(np.mean(got))
    return out


def swing_duration_s(contact: np.ndarray, dt: float) -> np.ndarray:
    """(W,) [s] mean duration of complete swings."""
    return _per_run(contact.astype(bool), None, dt, swing=True, reduce=lambda v, dur: dur)


def swing_clearance_m(contact: np.ndarray, sole_z: np.ndarray, dt: float) -> np.ndarray:
    """(W,) [m] mean over complete swings of the peak sole height (sole_z (T, W, 2) above the floor)."""
    return _per_run(contact.astype(bool), sole_z, dt, swing=True, reduce=lambda v, dur: float(v.max()))


def foot_slip_m_per_step(contact: np.ndarray, sole_speed_xy: np.ndarray, dt: float) -> np.ndarray:
    """(W,) [m] mean over complete stances of the horizontal distance the sole slides (speed (T, W, 2) [m/s])."""
    return _per_run(contact.astype(bool), sole_speed_xy, dt, swing=False, reduce=lambda v, dur: float(v.sum() * dt))


def peak_grf_per_step(contact: np.ndarray, force: np.ndarray, dt: float, body_weight: np.ndarray) -> np.ndarray:
    """(W,) median over complete stances of the stance's peak force (T, W, 2) [N], in body weights (W,) [N]."""
    c = contact.astype(bool)
    t, w, _ = c.shape
    out = np.full(w, np.nan)
    for i in range(w):
        peaks = [force[a:b, i, f].max() for f in range(2) for a, b in _runs(c[:, i, f])]
        if peaks:
            out[i] = float(np.median(peaks)) / float(body_weight[i])
    return out


def tap_share(contact: np.ndarray, dt: float) -> np.ndarray:
    """(W,) the share of complete stances (both feet pooled) shorter than ``TAP_MAX_S``; NaN without a stance."""
    return _per_run(contact.astype(bool), None, dt, swing=False, reduce=lambda v, dur: float(dur < TAP_MAX_S - 1e-9))


def leg_clearance_min_m(contact: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """(W,) [m] the minimum over the steps of complete swings (both feet pooled) of the swing foot's signed distance
    to the other leg's shank (clearance (T, W, 2), < 0: inside it); NaN without a complete swing."""
    c = contact.astype(bool)
    out = np.full(c.shape[1], np.nan)
    for i in range(c.shape[1]):
        lows = [float(clearance[a:b, i, f].min()) for f in range(2) for a, b in _runs(~c[:, i, f])]
        if lows:
            out[i] = min(lows)
    return out


def duty_factor(contact: np.ndarray) -> np.ndarray:
    """(W,) share of time a foot is on the ground (both feet pooled)."""
    return contact.astype(bool).mean(axis=(0, 2))


def double_support_share(contact: np.ndarray) -> np.ndarray:
    """(W,) share of time both feet are on the ground."""
    return contact.astype(bool).all(axis=2).mean(axis=0)


def torso_tilt_rms_rad(projected_gravity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((W,), (W,)) [rad] RMS pitch and roll of the pelvis from the unit gravity in its frame (T, W, 3)."""
    g = projected_gravity
    pitch = np.arctan2(g[..., 0], -g[..., 2])
    roll = np.arctan2(-g[..., 1], -g[..., 2])
    return np.sqrt(np.mean(pitch**2, axis=0)), np.sqrt(np.mean(roll**2, axis=0))


def gait_metrics(contact, sole_z, sole_speed_xy, grf_mean, grf_max, projected_gravity, dt: float,
                 body_weight, leg_clearance=None) -> dict[str, np.ndarray]:  # fmt: skip
    """Every metric above, per world: {name: (W,)} (see ``GAIT_RANGES`` for the judged names);
    ``leg_clearance_min_m`` only with ``leg_clearance`` (T, W, 2) [m] (``G1Env.leg_clearance`` per step)."""
    bw = np.broadcast_to(np.asarray(body_weight, dtype=float), (contact.shape[1],))
    pitch, roll = torso_tilt_rms_rad(projected_gravity)
    extra = {} if leg_clearance is None else {"leg_clearance_min_m": leg_clearance_min_m(contact, leg_clearance)}
    return {
        "touchdowns_per_foot_per_s": touchdowns_per_foot_per_s(contact, dt),
        "swing_duration_s": swing_duration_s(contact, dt),
        "swing_clearance_m": swing_clearance_m(contact, sole_z, dt),
        "duty_factor": duty_factor(contact),
        "double_support_share": double_support_share(contact),
        "foot_slip_m_per_step": foot_slip_m_per_step(contact, sole_speed_xy, dt),
        "torso_pitch_rms_rad": pitch,
        "torso_roll_rms_rad": roll,
        "torso_tilt_rms_rad": np.sqrt(pitch**2 + roll**2),
        "peak_grf_bw": peak_grf_per_step(contact, grf_mean, dt, bw),
        "peak_grf_max_bw": peak_grf_per_step(contact, grf_max, dt, bw),
        "tap_share": tap_share(contact, dt),
        **extra,
    }


def summarize(metrics: dict[str, np.ndarray]) -> dict[str, float]:
    """The mean over worlds of each metric (NaN worlds left out; NaN if none has a value)."""
    return {k: float(np.nanmean(v)) if np.isfinite(v).any() else float("nan") for k, v in metrics.items()}


def judge_gait(summary: dict[str, float], *, standing: bool) -> dict:
    """Pass/fail of a command's gait: under a moving command every ``GAIT_RANGES`` metric inside its range (a missing
    or NaN one fails, except ``OPTIONAL_GAIT_METRICS``, then not judged); under a zero command no stepping
    (``STANDING_MAX_TOUCHDOWNS``). Returns {"checks": {name: bool}, "pass": bool}."""
    if standing:
        checks = {"no_stepping": bool(summary["touchdowns_per_foot_per_s"] <= STANDING_MAX_TOUCHDOWNS)}
    else:
        value = lambda k: float("nan") if summary.get(k) is None else float(summary[k])  # noqa: E731
        checks = {k: bool(lo <= value(k) <= hi) for k, (lo, hi) in GAIT_RANGES.items()
                  if k not in OPTIONAL_GAIT_METRICS or np.isfinite(value(k))}  # fmt: skip
    return {"checks": checks, "pass": all(checks.values())}
