"""Touchdowns from a rollout and the force pulses they put on the floor.

Touchdown detection (control rate, arrays shaped (T steps, N worlds, 2 feet)):
  * a touchdown is a rising edge of ``contact`` (step k in contact, step k-1 not; a foot in contact at step 0 is
    standing, not landing). Record k covers the physics substeps in ((k-1) dt, k dt];
  * touchdown speed v = max(-v_z, 0) of the sole centre at step k-1 (the last step before contact) [m/s];
  * touchdown instant t = (k-1) dt + clip((z[k-1] - z[k]) / v, 0, dt) (the middle of the step when v = 0);
  * stance-onset impulse J = integral of the vertical GRF over the first ``onset_s`` seconds after that instant
    [N s], from the step means.
With 500 Hz touchdown windows (``windows``) the speed is the sole's over the last substep before the force rises, the
instant is that substep, the onset impulse is summed from the substep forces and the loading rise time is read off
them, as is the mass the collision arrested (``windows.TouchdownWindows.arrested_mass_kg``).

Each touchdown makes two pulses (``pulses``): the collision, v times the unit-speed force of the footwear x surface
contact (``contact.ContactShape``; where the covering bottoms out at that speed, the shape solved at v on a 2 % speed
grid) of a fixed leg mass or, with ``touchdown_mass``, of the mass that touchdown's 500 Hz window shows arrested (on a
10 % mass grid, clipped to ``IMPACT_MASS_RANGE_KG``: a leg landing compliantly brings less of the body), and the
body-weight loading, a half-sine carrying what is left of the onset
impulse, max(J - J_collision, 0), over twice the force's rise time (default 2 ``onset_s``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .contact import SPEED_RATIO, HalfSine, contact_shape, speed_grid
from .materials import Footwear, Surface

__all__ = ["IMPACT_MASS_RANGE_KG", "LOADING_TAU_RANGE_S", "Pulses", "Touchdowns", "detect_touchdowns", "impact_pulses",
           "mass_grid", "tau_grid"]

LOADING_TAU_RANGE_S = (4e-3, 0.1)
"""Range [s] of the loading pulse's duration."""
TAU_RATIO = 1.01
"""Loading durations are put on a log grid of this ratio (one table entry per grid point)."""
IMPACT_MASS_RANGE_KG = (0.3, 20.0)
"""Range [kg] of a touchdown's arrested mass (a bare G1 foot is 0.68 kg; half the robot ~17 kg)."""
MASS_RATIO = 1.1
"""Arrested masses are put on a log grid of this ratio (0.4 dB steps of a linear contact's collision energy)."""


def mass_grid(mass_kg: np.ndarray) -> np.ndarray:
    """Masses [kg] rounded to the log grid (ratio 1.1) inside ``IMPACT_MASS_RANGE_KG``."""
    return _log_grid(mass_kg, *IMPACT_MASS_RANGE_KG, MASS_RATIO)


def _log_grid(x: np.ndarray, lo: float, hi: float, ratio: float) -> np.ndarray:
    """``x`` clipped to [lo, hi] and rounded to the grid lo * ratio^k (one table entry per grid point)."""
    x = np.clip(np.asarray(x, dtype=np.float64), lo, hi)
    return lo * ratio ** np.round(np.log(x / lo) / np.log(ratio))


def tau_grid(tau_s: np.ndarray) -> np.ndarray:
    """Durations [s] rounded to the log grid (ratio 1.01) inside ``LOADING_TAU_RANGE_S``."""
    return _log_grid(tau_s, *LOADING_TAU_RANGE_S, TAU_RATIO)


@dataclass
class Touchdowns:
    """Touchdown events of a rollout, flat over (world, foot, time), sorted by world then time. Shapes (M,)."""

    world: np.ndarray
    """World index, int64."""
    foot: np.ndarray
    """0 left, 1 right, int64."""
    step: np.ndarray
    """Control step of the first contact, int64."""
    time_s: np.ndarray
    """Touchdown instant [s] from the rollout start (sub-step estimate), float64."""
    speed_mps: np.ndarray
    """Vertical touchdown speed [m/s] (>= 0), float64."""
    impulse_ns: np.ndarray
    """Vertical GRF impulse over the stance onset [N s], float64."""
    rise_s: np.ndarray
    """Time [s] from touchdown to the onset force's peak (nan: not known, control rate only)."""
    foot_xy: np.ndarray
    """(M, 2 feet, 2) horizontal sole-centre positions [m] of both feet at the touchdown step."""
    num_worlds: int
    mass_kg: np.ndarray | None = None
    """(M,) [kg] mass the collision arrested, shoe included (NaN: not known, control rate or a foot set down)."""

    def __len__(self) -> int:
        return int(self.world.shape[0])

    def counts(self) -> np.ndarray:
        """(N worlds, 2 feet) number of touchdowns."""
        out = np.zeros((self.num_worlds, 2), dtype=np.int64)
        np.add.at(out, (self.world, self.foot), 1)
        return out


@dataclass
class Pulses:
    """Force pulses ready for synthesis, sorted by world then time. Shapes (P,)."""

    world: np.ndarray
    """World index, int64."""
    time_s: np.ndarray
    """Pulse onset [s] from the rollout start."""
    shape: np.ndarray
    """Index into ``shapes``, int64."""
    amplitude: np.ndarray
    """Scale of the unit shape: touchdown speed [m/s] for a collision, impulse [N s] for a loading pulse."""
    mic_distance_m: np.ndarray
    """(P, 2) distance [m] from the contact point to the microphone on the left (0) and right (1) leg."""
    touchdown: np.ndarray
    """Index of the touchdown (in ``Touchdowns``) that made the pulse."""
    collision: np.ndarray
    """True for a collision pulse, False for a loading pulse."""
    shapes: list
    """Unit pulse shapes (``ContactShape`` / ``HalfSine``), each with ``samples(fs)``."""
    num_worlds: int

    def __len__(self) -> int:
        return int(self.world.shape[0])

    def peak_n(self, fs: float) -> np.ndarray:
        """Peak force [N] of every pulse at audio rate ``fs`` [Hz]."""
        peaks = np.array([float(s.samples(fs).max()) for s in self.shapes])
        return peaks[self.shape] * self.amplitude

    def duration_s(self, fs: float) -> np.ndarray:
        """Effective duration pi J / (2 F^) [s] of every pulse (the half-sine of the same impulse and peak)."""
        d = np.array([0.5 * np.pi * float(x.sum()) / fs / float(x.max()) for x in (s.samples(fs) for s in self.shapes)])
        return d[self.shape]


def _first_bad(a: np.ndarray) -> tuple:
    return tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])


def detect_touchdowns(
    contact: np.ndarray,
    force: np.ndarray,
    foot_pos: np.ndarray,
    foot_vel: np.ndarray,
    dt: float,
    *,
    onset_s: float = 0.02,
    force_name: str = "force",
    windows=None,
) -> Touchdowns:
    """Find touchdowns. ``contact`` (T, N, 2) bool, ``force`` (T, N, 2) [N], ``foot_pos``/``foot_vel`` (T, N, 2, 3);
    ``windows``: optional ``windows.TouchdownWindows`` (500 Hz force and sole height around touchdowns)."""
    contact = np.asarray(contact)
    if contact.ndim != 3 or contact.shape[2] != 2:
        raise ValueError(f"contact must have shape (T, N, 2), got {contact.shape}")
    T, N, _ = contact.shape
    if T == 0 or N == 0:
        raise ValueError(f"empty rollout: contact has shape {contact.shape} (need T >= 1 steps and N >= 1 worlds)")
    if contact.dtype != np.bool_:
        if not np.all(np.isin(contact, (0, 1))):
            raise ValueError("contact must be boolean (or 0/1)")
        contact = contact.astype(bool)
    for name, a, shape in ((force_name, force, (T, N, 2)), ("foot_pos", foot_pos, (T, N, 2, 3)),
                           ("foot_vel", foot_vel, (T, N, 2, 3))):  # fmt: skip
        if np.shape(a) != shape:
            raise ValueError(f"{name} must have shape {shape} to match contact, got {np.shape(a)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf, first at index {_first_bad(np.asarray(a))} (t, world, foot)")
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive control period [s], got {dt}")
    if not (np.isfinite(onset_s) and onset_s > 0.0):
        raise ValueError(f"onset_s must be > 0 [s], got {onset_s}")
    force = np.asarray(force, dtype=np.float64)
    if np.any(contact) and np.max(force[contact], initial=0.0) <= 0.0:
        raise ValueError(f"{force_name} is never positive while in contact: vertical GRF must point up (+z)")
    force = np.maximum(force, 0.0)

    rising = np.zeros_like(contact)
    rising[1:] = contact[1:] & ~contact[:-1]
    k, w, f = np.nonzero(rising)
    order = np.lexsort((f, k, w))
    k, w, f = k[order], w[order], f[order]

    speed = np.maximum(-np.asarray(foot_vel, dtype=np.float64)[k - 1, w, f, 2], 0.0)
    z = np.asarray(foot_pos, dtype=np.float64)[..., 2]
    drop = np.maximum(z[k - 1, w, f] - z[k, w, f], 0.0)
    moving = speed > 1e-6
    into_step = np.where(moving, np.clip(drop / np.where(moving, speed, 1.0), 0.0, dt), 0.5 * dt)
    # Step j after the first covers stance time [first + (j-1) dt, first + j dt), first = dt - into_step.
    first = dt - into_step
    impulse = np.zeros(k.shape[0])
    covered = np.zeros(k.shape[0])
    still = np.ones(k.shape[0], dtype=bool)
    for j in range(int(np.ceil(onset_s / dt)) + 2):
        kj = np.minimum(k + j, T - 1)
        still &= (k + j < T) & contact[kj, w, f]
        span = first if j == 0 else np.full(k.shape[0], dt)
        take = np.clip(onset_s - covered, 0.0, span)
        frac = np.where(span > 0.0, take / np.where(span > 0.0, span, 1.0), 0.0)
        impulse += np.where(still, force[kj, w, f] * dt * frac, 0.0)
        covered += span
    foot_xy = np.asarray(foot_pos, dtype=np.float64)[k, w, :, :2]
    time_s = (k - 1) * dt + into_step
    rise = np.full(k.shape[0], np.nan)
    mass = np.full(k.shape[0], np.nan)
    if windows is not None:
        row = windows.match(k, w, f)
        has = row >= 0
        if np.any(has):
            v_w, t_w, j_w, r_w = windows.touchdown_states(row[has], dt, onset_s)
            speed[has], time_s[has], impulse[has], rise[has] = v_w, t_w, j_w, r_w
            mass[has] = windows.arrested_mass_kg(row[has])
    return Touchdowns(world=w.astype(np.int64), foot=f.astype(np.int64), step=k.astype(np.int64),
                      time_s=time_s, speed_mps=speed, impulse_ns=impulse, rise_s=rise, foot_xy=foot_xy,
                      num_worlds=N, mass_kg=mass)  # fmt: skip


def loading_rise_s(touchdowns: Touchdowns, onset_s: float) -> np.ndarray:
    """(M,) [s] the body-weight loading's rise time: the 500 Hz windows' time to the force maximum where it is longer
    than ``onset_s``, else ``onset_s`` (the control-rate default). Weight acceptance takes tens of milliseconds (the
    first GRF peak of a walk comes ~50-100 ms after heel strike; the heel-strike transient before it lasts ~10-20 ms);
    a maximum reached within a few substeps is the simulator's collision, which the collision pulse already carries
    from the touchdown speed. Read as the loading's rise, it squeezed ~6 N s of loading into a 2-6 ms pulse of
    several kN and, on a covering that bottoms out, crushed it: high heels on carpet scored ~20 dB louder than on
    concrete."""
    rise = np.where(np.isfinite(touchdowns.rise_s), touchdowns.rise_s, onset_s)
    return np.maximum(rise, onset_s)


def _speed_grid(values: np.ndarray) -> np.ndarray:
    """``contact.speed_grid`` of each value, the same float (the shapes' keys need it): the grid index in NumPy, the
    value from ``speed_grid`` once per index; a value within 1e-9 of a rounding tie is rounded by ``speed_grid``."""
    v = np.maximum(np.asarray(values, dtype=np.float64), 0.01)
    pos = np.log(v / 0.01) / np.log(SPEED_RATIO)
    k = np.round(pos)
    out = np.empty(v.shape[0])
    for kk in np.unique(k):
        out[k == kk] = speed_grid(0.01 * SPEED_RATIO ** float(kk))
    tie = np.flatnonzero(np.abs(np.abs(pos - np.floor(pos)) - 0.5) < 1e-9)
    out[tie] = [speed_grid(float(x)) for x in v[tie]]
    return out


def _first_rows(*columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, inverse) of the rows of ``columns`` (each (K,)): the index of each distinct row's first occurrence, in
    order of appearance, and each row's number among them."""
    keys = np.column_stack([np.asarray(c, dtype=np.float64) for c in columns])
    if keys.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[inv.ravel()]


def impact_pulses(
    touchdowns: Touchdowns,
    footwear: list[Footwear],
    surface: list[Surface],
    *,
    leg_mass_kg: float,
    mic_distance_m: np.ndarray,
    fs: float,
    onset_s: float = 0.02,
    loading: bool = True,
    loading_through_contact: bool = True,
    shape_override=None,
    touchdown_mass: bool = False,
) -> Pulses:
    """Two pulses per touchdown (module docstring). ``footwear``/``surface``: one per world; ``leg_mass_kg`` [kg] the
    leg mass a collision arrests (the footwear's added to it); ``touchdown_mass``: where a touchdown's arrested mass is
    known (``Touchdowns.mass_kg``, shoe included), its collision is of that mass instead; ``mic_distance_m`` (M, 2)
    [m]; ``fs`` [Hz] the audio rate the collision impulse is measured at; ``shape_override``: a callable
    (footwear, surface) -> ContactShape replacing ``contact.contact_shape`` (it takes precedence over
    ``touchdown_mass``)."""
    n = touchdowns.num_worlds
    if len(footwear) != n or len(surface) != n:
        raise ValueError(f"need one footwear and one surface per world ({n}), got {len(footwear)} and {len(surface)}")
    m_td = len(touchdowns)
    shapes: list = []
    index: dict = {}

    def shape_id(shape) -> int:
        if shape not in index:
            index[shape] = len(shapes)
            shapes.append(shape)
        return index[shape]

    # one shape per distinct key, made in the order a loop over the touchdowns would meet them (_first_rows): a
    # rollout holds ~100 k touchdowns but a few hundred shapes, and hashing a shape costs more than building a key
    pair_shape: dict = {}
    pair_of_world = np.empty(n, dtype=np.int64)
    pair_keys: list = []
    for wi in range(n):
        key = (footwear[wi], surface[wi])
        if key not in pair_shape:
            make = shape_override or (lambda fw, sf: contact_shape(fw, sf, leg_mass_kg))
            pair_shape[key] = (len(pair_keys), shape_id(make(*key)))
            pair_keys.append(key)
        pair_of_world[wi] = pair_shape[key][0]
    pair_of = pair_of_world[touchdowns.world]
    col_shape = np.array([pair_shape[k][1] for k in pair_keys], dtype=np.int64)[pair_of]
    use_measured = touchdown_mass and shape_override is None and touchdowns.mass_kg is not None
    measured = touchdowns.mass_kg if use_measured else np.full(m_td, np.nan)
    massed = np.flatnonzero(np.isfinite(measured))
    if massed.size:
        grid = mass_grid(measured[massed])

        def massive(i: int, m: float) -> int:  # the shoe is part of the arrested mass: contact_shape adds it back
            fw_i, sf_i = pair_keys[pair_of[i]]
            return shape_id(contact_shape(fw_i, sf_i, max(m - fw_i.added_mass_kg, 0.1)))

        first, inv = _first_rows(pair_of[massed], grid)
        col_shape[massed] = np.array([massive(massed[f], float(grid[f])) for f in first], dtype=np.int64)[inv]
    # a covering that bottoms out makes the contact nonlinear: those touchdowns get a shape solved at their speed
    v_bottom = np.array([getattr(s, "bottoming_speed_mps", np.inf) for s in shapes])
    fast = np.flatnonzero(touchdowns.speed_mps > v_bottom[col_shape] if m_td else np.zeros(0, bool))
    if fast.size:
        v_grid = _speed_grid(touchdowns.speed_mps[fast])
        first, inv = _first_rows(col_shape[fast], v_grid)
        made = [shape_id(shapes[col_shape[fast[f]]].at_speed(float(touchdowns.speed_mps[fast[f]]))) for f in first]
        col_shape[fast] = np.array(made, dtype=np.int64)[inv]
    j_per_v = np.array([shapes[i].impulse_per_speed(fs) for i in range(len(shapes))])
    j_col = j_per_v[col_shape] * touchdowns.speed_mps if m_td else np.zeros(0)
    rise = loading_rise_s(touchdowns, onset_s)
    if loading and loading_through_contact and m_td:  # a covering that can bottom out carries the body-weight loading through the contact
        tau0 = tau_grid(2.0 * rise)
        f_load = 0.5 * np.pi * np.maximum(touchdowns.impulse_ns - j_col, 0.0) / tau0  # the loading pulse's peak
        travel = np.isfinite([getattr(s, "bottom_compression_m", np.inf) for s in shapes])
        sel = np.flatnonzero(travel[col_shape] & (touchdowns.speed_mps > 0.0) & (f_load > 0.0))
        if sel.size:
            v_grid, l_grid = _speed_grid(touchdowns.speed_mps[sel]), _speed_grid(f_load[sel])  # with_load's grid
            first, inv = _first_rows(col_shape[sel], v_grid, l_grid, tau0[sel])

            def loaded(f: int) -> int:
                i = sel[f]
                sh = replace(shapes[col_shape[i]], speed_mps=float(v_grid[f]))
                return shape_id(sh.with_load(float(f_load[i]), 0.5 * float(tau0[i])))

            col_shape[sel] = np.array([loaded(f) for f in first], dtype=np.int64)[inv]
    keep_col = touchdowns.speed_mps > 0.0
    parts = [(np.flatnonzero(keep_col), col_shape[keep_col], touchdowns.speed_mps[keep_col], True)]
    if loading:
        j_load = np.maximum(touchdowns.impulse_ns - j_col, 0.0)
        tau = tau_grid(2.0 * rise)
        first, inv = _first_rows(tau)
        load_shape = np.array([shape_id(HalfSine(float(tau[f]))) for f in first], dtype=np.int64)[inv]
        keep = j_load > 0.0
        parts.append((np.flatnonzero(keep), load_shape[keep], j_load[keep], False))
    td = np.concatenate([p[0] for p in parts])
    world = touchdowns.world[td]
    time_s = touchdowns.time_s[td]
    order = np.lexsort((time_s, world))
    cat = lambda i: np.concatenate([p[i] for p in parts])[order]  # noqa: E731
    collision = np.concatenate([np.full(p[0].shape[0], p[3]) for p in parts])[order]
    return Pulses(world=world[order], time_s=time_s[order], shape=cat(1), amplitude=cat(2),
                  mic_distance_m=mic_distance_m[td][order], touchdown=td[order], collision=collision, shapes=shapes,
                  num_worlds=n)  # fmt: skip


