"""Touchdowns from a rollout and the contact pulses they make at audio rate.

Touchdown detection (control rate, arrays shaped (T steps, N worlds, 2 feet)):
  * a touchdown is a rising edge of ``contact`` (step k in contact, step k-1 not; a foot in contact at step 0 is
    standing, not landing). Record k covers the physics substeps in ((k-1) dt, k dt];
  * touchdown speed v = max(-v_z, 0) of the sole centre at step k-1 (the last step before contact) [m/s];
  * touchdown instant t = (k-1) dt + clip((z[k-1] - z[k]) / v, 0, dt) (sole height above its stance height over the
    landing speed; the middle of the step when v = 0);
  * impulse J = integral of the vertical GRF over the first ``onset_s`` seconds after that instant [N s], from the
    step means: step k holds all of the stance's first part, later steps count fully or pro rata.

Contact model (per touchdown): the effective mass m (leg mass arrested within the contact + the shoe's mass) lands on
the footwear and floor springs in series (``materials``) with total stiffness k and loss factor eta; the floor
plate's drive-point impedance Z = 8 sqrt(B m'') acts as a dashpot in series. Mass, spring and series dashpot make an
oscillator F'' + (k/Z) F' + (k/m) F = 0 (F(0) = 0, F'(0) = k v): omega_n = sqrt(k/m) and damping ratio
zeta = eta/2 + sqrt(k m)/(2 Z). Its force pulse, exactly:

    impulse  J = (1 + e) m v,          e = exp(-pi zeta / sqrt(1 - zeta^2))  (0 for zeta >= 1, no rebound)
    peak     F^ = v sqrt(k m) exp(-zeta phi),   phi = arccos(zeta)/sqrt(1-zeta^2)  (arccosh(zeta)/sqrt(zeta^2-1))

(zeta = 0 gives the half-sine of duration pi sqrt(m/k) and F^ = v sqrt(k m); zeta >> 1 the dashpot limit F^ = Z v).
It is synthesised as a half-sine with that impulse and peak: duration tau = pi J / (2 F^), which does not depend on
v. ``amplitude="impulse"`` (default) keeps tau from the model and scales the pulse to the GRF impulse from the
rollout (so levels follow the simulator's forces: doubling them adds 6.02 dB); ``amplitude="speed"`` uses J above.

Bottoming out: a soft layer (foam, pile) carries at most F_cap = k_layer * max_compression. When the undamped peak
v sqrt(k m) exceeds it, the layer takes the foot from v to v_res = sqrt(v^2 - F_cap^2 / (k m)) and the rest of the
momentum is stopped by the stack without that layer (a second, harder pulse at the moment the layer is full). Only
the first layer to bottom out is modelled. The impulse is split between the two pulses as m (v - v_res) and
(1 + e_hard) m v_res.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .materials import Footwear, Surface, series_stiffness

__all__ = ["ContactStack", "Pulses", "Touchdowns", "contact_stack", "detect_touchdowns", "impact_pulses",
           "oscillator_pulse"]  # fmt: skip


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
    foot_xy: np.ndarray
    """(M, 2 feet, 2) horizontal sole-centre positions [m] of both feet at the touchdown step."""
    num_worlds: int

    def __len__(self) -> int:
        return int(self.world.shape[0])

    def counts(self) -> np.ndarray:
        """(N worlds, 2 feet) number of touchdowns."""
        out = np.zeros((self.num_worlds, 2), dtype=np.int64)
        np.add.at(out, (self.world, self.foot), 1)
        return out


@dataclass
class Pulses:
    """Contact force pulses (half-sines) ready for synthesis. Shapes (P,); a touchdown makes one or two pulses."""

    world: np.ndarray
    """World index, int64."""
    time_s: np.ndarray
    """Pulse onset [s] from the rollout start."""
    tau_s: np.ndarray
    """Half-sine duration [s]."""
    impulse_ns: np.ndarray
    """Pulse impulse [N s] (peak = pi J / (2 tau))."""
    mic_distance_m: np.ndarray
    """(P, 2) distance [m] from the contact point to the microphone on the left (0) and right (1) leg."""
    touchdown: np.ndarray
    """Index of the touchdown (in ``Touchdowns``) that made the pulse."""
    bottoming: np.ndarray
    """True for the hard pulse of a soft layer that bottomed out."""
    num_worlds: int

    def __len__(self) -> int:
        return int(self.world.shape[0])

    @property
    def peak_n(self) -> np.ndarray:
        """Peak force [N]."""
        return np.pi * self.impulse_ns / (2.0 * self.tau_s)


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
) -> Touchdowns:
    """Find touchdowns. ``contact`` (T, N, 2) bool, ``force`` (T, N, 2) [N], ``foot_pos``/``foot_vel`` (T, N, 2, 3)."""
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
    return Touchdowns(world=w.astype(np.int64), foot=f.astype(np.int64), step=k.astype(np.int64),
                      time_s=(k - 1) * dt + into_step, speed_mps=speed, impulse_ns=impulse, foot_xy=foot_xy,
                      num_worlds=N)  # fmt: skip


def oscillator_pulse(k, zeta, mass, speed):
    """Pulse of a mass ``mass`` [kg] landing at ``speed`` [m/s] on stiffness ``k`` [N/m] with damping ratio ``zeta``.

    Arrays broadcast. Returns (tau_s, peak_n, impulse_ns, restitution): the equivalent half-sine duration
    tau = pi J / (2 F^) (independent of speed), the exact peak force, the exact impulse J = (1 + e) m v and e.
    """
    k, zeta, mass, speed = (np.asarray(a, dtype=np.float64) for a in (k, zeta, mass, speed))
    if np.any(k <= 0) or np.any(mass <= 0) or np.any(zeta < 0) or np.any(speed < 0):
        raise ValueError("oscillator_pulse needs k > 0, mass > 0, zeta >= 0, speed >= 0")
    z = np.asarray(zeta)
    under = z < 1.0 - 1e-9
    over = z > 1.0 + 1e-9
    zu = np.where(under, z, 0.5)
    zo = np.where(over, z, 2.0)
    phi_over = np.where(over, np.arccosh(zo) / np.sqrt(zo**2 - 1.0), 1.0)
    phi = np.where(under, np.arccos(zu) / np.sqrt(1.0 - zu**2), phi_over)
    e = np.where(under, np.exp(-np.pi * zu / np.sqrt(1.0 - zu**2)), 0.0)
    sqrt_km = np.sqrt(k * mass)
    peak = speed * sqrt_km * np.exp(-z * phi)
    impulse = (1.0 + e) * mass * speed
    tau = 0.5 * np.pi * (1.0 + e) * np.sqrt(mass / k) * np.exp(z * phi)
    return tau, peak, impulse, e


@dataclass(frozen=True)
class ContactStack:
    """The springs between foot and floor for one (footwear, surface) pair, and the plate dashpot."""

    stiffness: float
    """Series stiffness k [N/m]."""
    loss_factor: float
    """Loss factor eta of the series stack [-]."""
    plate_impedance: float
    """Floor drive-point impedance Z [N s/m]."""
    soft_capacity_n: float
    """Force [N] at which the first soft layer bottoms out (inf if none)."""
    hard_stiffness: float
    """Series stiffness [N/m] without that layer (== stiffness if none)."""
    hard_loss_factor: float


def contact_stack(footwear: Footwear, surface: Surface) -> ContactStack:
    """Combine the footwear layers, the floor's soft layer and the floor's indentation stiffness in series."""
    area, perim = footwear.contact_area_m2, footwear.contact_perimeter_m
    springs = [(layer.stiffness(area, perim), layer.loss_factor, layer.max_compression_m) for layer in footwear.layers]
    floor_area = area
    top = surface.top_layer
    if top is not None:
        a_eff = np.sqrt(area / np.pi) + 0.5 * top.thickness_m
        floor_area = np.pi * a_eff**2
        springs.append((top.stiffness(floor_area, 2.0 * np.pi * a_eff), top.loss_factor, top.max_compression_m))
    springs.append((surface.plate.indentation_stiffness(floor_area), surface.plate.loss_factor, None))
    k, eta = series_stiffness([(s[0], s[1]) for s in springs])
    caps = [(s[0] * s[2], i) for i, s in enumerate(springs) if s[2] is not None]
    if caps:
        cap, i_cap = min(caps)
        k_hard, eta_hard = series_stiffness([(s[0], s[1]) for j, s in enumerate(springs) if j != i_cap])
    else:
        cap, k_hard, eta_hard = np.inf, k, eta
    return ContactStack(stiffness=float(k), loss_factor=float(eta), plate_impedance=surface.plate.point_impedance,
                        soft_capacity_n=float(cap), hard_stiffness=float(k_hard),
                        hard_loss_factor=float(eta_hard))  # fmt: skip


def _zeta(k, eta, mass, z_plate, damping_override):
    if damping_override is not None:
        return np.asarray(damping_override / (2.0 * np.sqrt(k * mass)))
    return np.asarray(0.5 * eta + np.sqrt(k * mass) / (2.0 * z_plate))


def impact_pulses(
    touchdowns: Touchdowns,
    footwear: list[Footwear],
    surface: list[Surface],
    *,
    effective_mass_kg: float,
    amplitude: str = "impulse",
    mic_distance_m: np.ndarray,
    contact_stiffness_n_per_m: float | None = None,
    contact_damping_n_s_per_m: float | None = None,
) -> Pulses:
    """Turn touchdowns into pulses. ``footwear``/``surface``: one per world. ``mic_distance_m``: (M, 2) [m].

    ``contact_stiffness_n_per_m`` / ``contact_damping_n_s_per_m`` replace the model's effective values for the whole
    contact (no bottoming then, and the damping replaces layer + plate damping).
    """
    if amplitude not in ("impulse", "speed"):
        raise ValueError(f"amplitude must be 'impulse' or 'speed', got {amplitude!r}")
    n = touchdowns.num_worlds
    if len(footwear) != n or len(surface) != n:
        raise ValueError(f"need one footwear and one surface per world ({n}), got {len(footwear)} and {len(surface)}")
    m_td = len(touchdowns)
    tau = np.zeros(m_td)
    j_main = np.zeros(m_td)
    tau_hard = np.ones(m_td)
    j_hard = np.zeros(m_td)
    t_hard = np.zeros(m_td)
    pairs: dict[tuple[Footwear, Surface], list[int]] = {}
    for wi in range(n):
        pairs.setdefault((footwear[wi], surface[wi]), []).append(wi)
    for (fw, sf), worlds in pairs.items():
        sel = np.isin(touchdowns.world, worlds)
        if not np.any(sel):
            continue
        v = touchdowns.speed_mps[sel]
        mass = effective_mass_kg + fw.added_mass_kg
        stack = contact_stack(fw, sf)
        k = stack.stiffness if contact_stiffness_n_per_m is None else float(contact_stiffness_n_per_m)
        zeta = _zeta(k, stack.loss_factor, mass, stack.plate_impedance, contact_damping_n_s_per_m)
        tau_s, _, j_s, _ = oscillator_pulse(k, zeta, mass, v)
        bottom = (v * np.sqrt(k * mass) > stack.soft_capacity_n) & (contact_stiffness_n_per_m is None)
        v_res = np.where(bottom, np.sqrt(np.maximum(v**2 - stack.soft_capacity_n**2 / (k * mass), 0.0)), 0.0)
        zeta_h = _zeta(stack.hard_stiffness, stack.hard_loss_factor, mass, stack.plate_impedance,
                       contact_damping_n_s_per_m)  # fmt: skip
        tau_h, _, j_h, _ = oscillator_pulse(stack.hard_stiffness, zeta_h, mass, v_res)
        j_s = np.where(bottom, mass * (v - v_res), j_s)
        omega = np.sqrt(k / mass)
        ratio = np.clip(stack.soft_capacity_n / np.maximum(v * np.sqrt(k * mass), 1e-300), 0.0, 1.0)
        t_hard[sel] = np.where(bottom, np.arcsin(ratio) / omega, 0.0)
        if amplitude == "impulse":
            total = j_s + j_h
            frac = np.where(total > 0.0, j_s / np.where(total > 0.0, total, 1.0), 1.0)
            j_imp = touchdowns.impulse_ns[sel]
            j_s, j_h = j_imp * frac, j_imp * (1.0 - frac)
        tau[sel], j_main[sel] = np.broadcast_to(tau_s, v.shape), j_s
        tau_hard[sel], j_hard[sel] = np.broadcast_to(tau_h, v.shape), j_h

    idx = np.arange(m_td)
    has_hard = j_hard > 0.0
    keep_main = j_main > 0.0
    world = np.concatenate([touchdowns.world[keep_main], touchdowns.world[has_hard]])
    time_s = np.concatenate([touchdowns.time_s[keep_main], (touchdowns.time_s + t_hard)[has_hard]])
    order = np.lexsort((time_s, world))
    cat = lambda a, b: np.concatenate([a[keep_main], b[has_hard]])[order]  # noqa: E731
    return Pulses(world=world[order], time_s=time_s[order], tau_s=cat(tau, tau_hard), impulse_ns=cat(j_main, j_hard),
                  mic_distance_m=cat(mic_distance_m, mic_distance_m), touchdown=cat(idx, idx),
                  bottoming=cat(np.zeros(m_td, bool), np.ones(m_td, bool)), num_worlds=n)  # fmt: skip
