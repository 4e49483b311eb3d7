"""500 Hz touchdown windows: the physics-rate vertical force and sole height around each touchdown.

A rollout may carry, besides its control-rate arrays (docs/formats.md), for each touchdown (M of them):

    td_index    (M, 3) int32   (control step k of the contact's rising edge, world, foot)
    td_grf      (M, W) float32 vertical GRF of that foot [N] at the substeps of steps k-1, k, k+1 (W = 3 S)
    td_sole_z   (M, W) float32 the foot's lowest-point height [m] at the same substeps (its lowest collision sphere's
                bottom: the striking point, whose speed the touchdown's is)

with S = dt / sim_dt substeps per control step (``meta.sim_dt``). Sample i is the end of substep i, at time
(k - 2) dt + (i + 1) sim_dt. Only these windows are stored, not the whole 500 Hz trace.

``touchdown_windows`` builds them from full substep traces (the env's ``record_substeps`` buffers, a recorder, or
``synthetic``); ``TouchdownWindows.touchdown_states`` reads a touchdown off them: the first substep whose force
exceeds ``threshold_n`` (1 N, the rollout's contact rule) is the touchdown instant (its midpoint), the sole speed over
the substep before it is the touchdown speed, the force summed over ``onset_s`` from there is the onset impulse and
the time to the window's force maximum is the loading rise time.

``TouchdownWindows.arrested_mass_kg`` reads the mass that met the floor off the same windows: from the first contact
substep to the substep whose descent has fallen below ``ARREST_FRACTION`` of the striking speed (the collision's end,
at most ``MAX_ARREST_S``), the force impulse J is the momentum taken from that mass plus its weight over that time,
J = m (v0 - v1 + g t), so m = J / (v0 - v1 + g t). For a free rigid body this is its mass (for any window end); for a
leg it is the foot plus the share of the leg and body the joints let the floor stop within the collision: a stiff
leg lands with more of the body, a compliant one with less (the same striking speed then sounds quieter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["WINDOW_KEYS", "TouchdownWindows", "touchdown_windows"]

WINDOW_KEYS = ("td_index", "td_grf", "td_sole_z")
CONTACT_THRESHOLD_N = 1.0
ARREST_FRACTION = 0.1
"""The collision ends when the striking point's descent is below this fraction of its striking speed."""
MAX_ARREST_S = 0.016
"""Longest collision [s] read off a window (carpet arrests a G1 foot in ~6 substeps of 2 ms, concrete in 2-3)."""
MIN_STRIKE_SPEED_MPS = 0.05
"""A touchdown slower than this [m/s] is a foot set down, not struck: no arrested mass is read off it."""
GRAVITY_MPS2 = 9.81


@dataclass
class TouchdownWindows:
    """Touchdown windows of a rollout (module docstring); arrays as stored, ``sim_dt`` [s]."""

    index: np.ndarray
    grf: np.ndarray
    sole_z: np.ndarray
    sim_dt: float

    def __post_init__(self) -> None:
        self.index = np.asarray(self.index, dtype=np.int64)
        self.grf = np.asarray(self.grf, dtype=np.float64)
        self.sole_z = np.asarray(self.sole_z, dtype=np.float64)
        m = self.index.shape[0]
        if self.index.ndim != 2 or self.index.shape[1] != 3:
            raise ValueError(f"td_index must have shape (M, 3), got {self.index.shape}")
        if self.grf.ndim != 2 or self.grf.shape[0] != m or self.sole_z.shape != self.grf.shape:
            raise ValueError(f"td_grf and td_sole_z must both have shape (M={m}, W), got {self.grf.shape} and "
                             f"{self.sole_z.shape}")  # fmt: skip
        if self.grf.shape[1] < 6:
            raise ValueError(f"td_grf windows must hold >= 6 substeps, got {self.grf.shape[1]}")
        for name, a in (("td_grf", self.grf), ("td_sole_z", self.sole_z)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} contains NaN or inf, first at row {int(np.argwhere(~np.isfinite(a))[0, 0])}")
        if not (np.isfinite(self.sim_dt) and self.sim_dt > 0.0):
            raise ValueError(f"meta.sim_dt must be a positive substep period [s] with td_* windows, got {self.sim_dt}")

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def match(self, step: np.ndarray, world: np.ndarray, foot: np.ndarray) -> np.ndarray:
        """Row of the window of each touchdown (step, world, foot), or -1 where there is none."""
        keys = {tuple(r): i for i, r in enumerate(self.index.tolist())}
        return np.array([keys.get((int(k), int(w), int(f)), -1) for k, w, f in zip(step, world, foot)], np.int64)

    def _onset(self, g: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first contact substep (>= 2; the middle step's start where none), whether there is one, the striking
        point's descent [m/s] over the substep before it) of windows ``g`` / ``z`` (M, W)."""
        above = g > CONTACT_THRESHOLD_N
        touched = above.any(1)
        i0 = np.maximum(np.where(touched, np.argmax(above, axis=1), g.shape[1] // 3), 2)
        r = np.arange(g.shape[0])
        return i0, touched, -(z[r, i0 - 1] - z[r, i0 - 2]) / self.sim_dt

    def touchdown_states(self, rows: np.ndarray, dt: float, onset_s: float):
        """(speed [m/s], instant [s], onset impulse [N s], rise time [s]) of windows ``rows`` (module docstring)."""
        g, z, h = self.grf[rows], self.sole_z[rows], self.sim_dt
        w = g.shape[1]
        i0, _, v0 = self._onset(g, z)
        speed = np.maximum(v0, 0.0)
        k = self.index[rows, 0]
        t_end = (k - 2) * dt + (i0 + 1) * h  # end of the first substep in contact
        instant = t_end - 0.5 * h
        n_on = max(1, int(round(onset_s / h)))
        cols = np.arange(w)[None, :]
        in_onset = (cols >= i0[:, None]) & (cols < i0[:, None] + n_on)
        impulse = np.sum(np.where(in_onset, np.maximum(g, 0.0), 0.0), axis=1) * h
        after = cols >= i0[:, None]
        i_max = np.argmax(np.where(after, g, -np.inf), axis=1)
        rise = (i_max - i0 + 0.5) * h
        return speed, instant, impulse, rise

    def arrested_mass_kg(self, rows: np.ndarray) -> np.ndarray:
        """(len(rows),) [kg] the mass each touchdown's collision arrested (module docstring); NaN where the striking
        speed is below ``MIN_STRIKE_SPEED_MPS`` or the window holds no contact."""
        g, z, h = self.grf[rows], self.sole_z[rows], self.sim_dt
        n, w = g.shape
        i0, touched, v0 = self._onset(g, z)
        r = np.arange(n)
        descent = np.zeros_like(z)
        descent[:, 1:] = -(z[:, 1:] - z[:, :-1]) / h  # downward speed over each substep
        cols = np.arange(w)[None, :]
        last = np.minimum(i0 + max(1, round(MAX_ARREST_S / h)) - 1, w - 1)
        in_range = (cols >= i0[:, None]) & (cols <= last[:, None])
        stopped = in_range & (descent <= ARREST_FRACTION * v0[:, None])
        i1 = np.where(stopped.any(1), np.argmax(stopped, axis=1), last)
        during = (cols >= i0[:, None]) & (cols <= i1[:, None])
        impulse = np.sum(np.where(during, np.maximum(g, 0.0), 0.0), axis=1) * h
        taken = v0 - descent[r, i1] + GRAVITY_MPS2 * (i1 - i0 + 1) * h
        ok = touched & (v0 >= MIN_STRIKE_SPEED_MPS) & (taken > 0.0)
        return np.where(ok, impulse / np.where(ok, taken, 1.0), np.nan)


def touchdown_windows(substep_grf: np.ndarray, substep_sole_z: np.ndarray, contact: np.ndarray) -> dict:
    """The ``td_*`` arrays (module docstring) from full substep traces ``substep_grf``/``substep_sole_z``
    (T, N, 2, S) [N, m] and the control-rate ``contact`` (T, N, 2) bool. Touchdowns at step 0 (standing) or within a
    step of either end of the rollout are left out."""
    g = np.asarray(substep_grf, dtype=np.float32)
    z = np.asarray(substep_sole_z, dtype=np.float32)
    c = np.asarray(contact, dtype=bool)
    if g.ndim != 4 or g.shape[:3] != c.shape or z.shape != g.shape:
        raise ValueError(f"substep arrays must be (T, N, 2, S) matching contact {c.shape}, got {g.shape}, {z.shape}")
    t_steps = c.shape[0]
    rising = np.zeros_like(c)
    rising[1:] = c[1:] & ~c[:-1]
    rising[-1] = False
    rising[:1] = False
    k, w, f = np.nonzero(rising)
    k, w, f = k[k >= 1], w[k >= 1], f[k >= 1]
    keep = k + 1 < t_steps
    k, w, f = k[keep], w[keep], f[keep]
    steps = k[:, None] + np.arange(-1, 2)[None, :]  # (M, 3)
    grf = g[steps, w[:, None], f[:, None]].reshape(k.shape[0], -1)
    sz = z[steps, w[:, None], f[:, None]].reshape(k.shape[0], -1)
    return {"td_index": np.stack([k, w, f], axis=1).astype(np.int32), "td_grf": grf, "td_sole_z": sz}
