"""The collision of a foot with the floor: a linear lumped model solved exactly for the force on the floor.

Model (per footwear x surface x impacting mass), all speeds downward positive:

    foot mass M --(heel post k_s, c_s)-- tip mass m_t --(contact k_c, c_c)-- floor surface --(Z || K_f)-- ground

* ``k_c`` is the series stiffness of the sole layers (over the footwear's contact patch), the floor's soft covering
  (over the patch grown by h/2) and the floor's indentation stiffness; ``c_c = eta_c k_c / omega`` is the stack's
  loss factor eta_c at the contact's natural frequency omega. ``loss_model="zener"`` (what ``contact_shape``
  builds) realises it as a standard linear solid: k_c in parallel with a spring k_2 = Delta k_c in series with a
  dashpot, Delta = 2 eta^2 + 2 eta sqrt(1 + eta^2) and relaxation time 1 / (omega sqrt(1 + Delta)), so that the loss
  factor peaks at eta_c at omega and falls off away from it, as a rubber's or foam's does over a few octaves. The force
  then starts from zero and its spectrum falls as 1/f^2 above the contact frequency. ``"viscous"`` (Kelvin-Voigt,
  c_c in parallel with k_c) jumps to c_c v at the first instant: a step whose 1/f spectrum reaches every audio
  frequency, ~30 dB too much at 10 kHz for a sneaker (eta 0.24, 69 Hz) - the loss of a
  real elastomer does not grow with frequency (Nashif, Jones & Henderson, Vibration Damping, 1985).
* ``Z = 8 sqrt(B m'')`` is the drive-point impedance of the plate the foot hits: a light floor gives way under the
  foot, which lengthens and softens the pulse (the dashpot limit F = Z v).
* A top plate resting on a resilient layer or bond (s' [N/m^3] over the base) is a plate on an elastic (Winkler)
  foundation: its point mobility 1 / (8 sqrt(B (m'' - s'/omega^2))) is a spring K_f = 8 sqrt(B s') below the
  mass-spring frequency and the free plate's Z above it (Cremer, Heckl & Petersson, Structure-Borne Sound, plate on
  an elastic bed). ``K_f`` in parallel with ``Z`` has exactly these asymptotes, crossing at omega0 = sqrt(s'/m''):
  a board glued to the slab is as stiff as a punch on the slab for a foot, a floating board gives way. The base
  (slab, joists) is taken as rigid behind K_f (its impedance is >= 9x the top's for the presets).
* A flat sole has no tip (m_t = 0): M lands directly on k_c. A heeled shoe has a small tip mass on a hard top lift
  that strikes first (the click) and the rest of the foot behind the heel post.

The state (velocities and spring compressions) evolves as x' = A x from x(0) = (v, v, 0, 0); it is solved exactly
(modal solution) on a grid 8x finer than the audio rate and averaged per audio sample, until the floor
force returns to zero (the foot leaves) or has decayed to 1e-5 of its peak. The model is linear: the force is
v f(t) for a touchdown speed v, so one unit-speed shape per (footwear, surface, mass) serves every touchdown
(doubling v adds exactly 6.02 dB).

A soft covering has a finite travel (``Layer.travel_m``, its thickness times the densification strain eps_D): when
its share k_c u_c / k_cover of the contact compression reaches it (u_c = ``bottom_compression_m``), the covering is
crushed to its compacted layer and the elastic force continues with the slope ``bottom_stiffness`` (the stack with
the compacted layer in place of the covering); the Zener branch stays as it was. The solution is then piecewise exact
(``_solve``: each regime modally, switching where u_c crosses u_b) and no longer proportional to v: a shape is
solved per touchdown speed on a 2 % grid (``at_speed``) above the speed at which the linear contact would reach u_b
(``bottoming_speed_mps``); below it the linear shape is exact.

The body-weight loading that follows the collision is a slow pulse (``HalfSine`` of tens of ms): it carries most of
the stance impulse and the low frequencies, almost nothing above 200 Hz. Where it drives the collision
(``ContactShape.with_load``) and the covering holds, the shape is linear in speed and load: ``samples`` then comes from
``loaded``, one basis per contact and rise for every speed and load (the same samples as ``_solve``, to rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from .materials import Footwear, Surface, series_stiffness

__all__ = ["ContactShape", "HalfSine", "contact_shape", "floor_stiffness", "half_sine_samples", "speed_grid"]

_OVERSAMPLE = 8
_MAX_DURATION_S = 0.25
SPEED_RATIO = 1.02
"""Touchdown speeds of bottoming contacts are solved on a log grid of this ratio."""


def half_sine_samples(tau_s: float, fs: float) -> np.ndarray:
    """Unit-impulse half-sine of duration ``tau_s`` [s] at ``fs`` [Hz]: sample n holds the pulse's mean over
    [n, n+1)/fs, so sum(x) / fs == 1 N s exactly for any tau (peak pi / (2 tau) [N per N s])."""
    if not (np.isfinite(tau_s) and tau_s > 0.0):
        raise ValueError(f"pulse duration must be > 0 [s], got {tau_s}")
    n = max(1, int(np.ceil(tau_s * fs)))
    edges = np.minimum(np.arange(n + 1) / fs, tau_s)
    return 0.5 * fs * -np.diff(np.cos(np.pi * edges / tau_s))


@dataclass(frozen=True)
class HalfSine:
    """A half-sine force pulse of unit impulse [N s per N s] and duration ``tau_s`` [s] (the body-weight loading)."""

    tau_s: float

    def samples(self, fs: float) -> np.ndarray:
        """(n,) force [N] per unit amplitude (1 N s) at ``fs`` [Hz]."""
        return half_sine_samples(self.tau_s, fs)


@dataclass(frozen=True)
class ContactShape:
    """The collision force on the floor per unit touchdown speed [N per m/s] (module docstring)."""

    mass_kg: float
    """Foot mass M [kg] behind the contact (behind the heel post for a heeled shoe)."""
    contact_stiffness: float
    """k_c [N/m]."""
    contact_damping: float
    """c_c [N s/m]."""
    floor_impedance: float
    """Z [N s/m] (inf: a rigid floor)."""
    floor_stiffness: float = 0.0
    """K_f [N/m] in parallel with Z (a top plate on its foundation); 0: none."""
    tip_mass_kg: float = 0.0
    post_stiffness: float = 0.0
    post_damping: float = 0.0
    loss_model: str = "viscous"
    """How c_c acts: "viscous" (a dashpot beside k_c) or "zener" (its loss factor c_c omega / k_c as a standard
    linear solid peaking at omega; module docstring)."""
    bottom_compression_m: float = math.inf
    """Contact compression u_b [m] at which the covering is crushed to its compacted layer (inf: never)."""
    bottom_stiffness: float = math.inf
    """Elastic stiffness [N/m] of the stack beyond u_b (the covering replaced by its compacted layer)."""
    speed_mps: float = 1.0
    """Touchdown speed [m/s] the shape is solved at; it matters only with a finite ``bottom_compression_m``."""
    load_n: float = 0.0
    """Body-weight loading [N] driving the foot mass during the collision: it ramps from 0 to ``load_n`` over
    ``load_rise_s`` and stays; the shape is then the floor force less this input (the slow loading pulse carries the
    input itself). 0: no loading through the contact (drop test, tapping machine)."""
    load_rise_s: float = 0.0
    """Rise time [s] of the loading ramp (> 0 with a load)."""

    def __post_init__(self) -> None:
        for name in ("mass_kg", "contact_stiffness", "floor_impedance"):
            v = getattr(self, name)
            if not (v > 0.0):
                raise ValueError(f"ContactShape.{name} must be > 0, got {v!r}")
        if not (self.floor_stiffness >= 0.0 and math.isfinite(self.floor_stiffness)):
            raise ValueError(f"ContactShape.floor_stiffness must be >= 0 and finite, got {self.floor_stiffness!r}")
        if self.floor_stiffness > 0.0 and math.isinf(self.floor_impedance):
            raise ValueError("ContactShape.floor_stiffness needs a finite floor_impedance")
        if self.loss_model not in ("viscous", "zener"):
            raise ValueError(f"ContactShape.loss_model must be 'viscous' or 'zener', got {self.loss_model!r}")
        if self.tip_mass_kg > 0.0 and not self.post_stiffness > 0.0:
            raise ValueError("ContactShape.post_stiffness must be > 0 with a tip mass")
        if not (self.bottom_compression_m > 0.0 and self.speed_mps > 0.0 and math.isfinite(self.speed_mps)):
            raise ValueError("ContactShape.bottom_compression_m and speed_mps must be > 0 (speed finite)")
        if math.isfinite(self.bottom_compression_m) and not (
            math.isfinite(self.bottom_stiffness) and self.bottom_stiffness >= self.contact_stiffness
        ):
            raise ValueError("ContactShape.bottom_stiffness must be finite and >= contact_stiffness with a travel")
        if not (self.load_n >= 0.0 and math.isfinite(self.load_n)):
            raise ValueError(f"ContactShape.load_n must be >= 0 and finite, got {self.load_n!r}")
        if self.load_n > 0.0 and not (self.load_rise_s > 0.0 and math.isfinite(self.load_rise_s)):
            raise ValueError(f"ContactShape.load_rise_s must be > 0 with a load, got {self.load_rise_s!r}")

    @property
    def bottoming_speed_mps(self) -> float:
        """Touchdown speed [m/s] above which the covering bottoms out (inf: never); below it the shape is linear."""
        if math.isinf(self.bottom_compression_m):
            return math.inf
        linear = replace(self, bottom_compression_m=math.inf, bottom_stiffness=math.inf, speed_mps=1.0, load_n=0.0,
                         load_rise_s=0.0)
        return self.bottom_compression_m / _max_compression(linear)

    def at_speed(self, speed_mps: float) -> ContactShape:
        """The shape for a touchdown at ``speed_mps`` [m/s]: this one while the covering does not bottom out, else
        one solved at the speed rounded to the 2 % grid (``speed_grid``)."""
        if speed_mps <= self.bottoming_speed_mps and self.load_n == 0.0:
            return self if self.speed_mps == 1.0 else replace(self, speed_mps=1.0)
        return replace(self, speed_mps=speed_grid(speed_mps))

    @property
    def natural_frequency_hz(self) -> float:
        """sqrt(k_c / m) / (2 pi) [Hz] of the mass on the contact spring (the tip's, if any)."""
        m = self.tip_mass_kg if self.tip_mass_kg > 0.0 else self.mass_kg
        return math.sqrt(self.contact_stiffness / m) / (2.0 * math.pi)

    def zener(self) -> tuple[float, float]:
        """(k_2 [N/m], c_2 [N s/m]) of the Zener branch that gives loss factor c_c omega / k_c at omega."""
        omega = 2.0 * math.pi * self.natural_frequency_hz
        eta = self.contact_damping * omega / self.contact_stiffness
        delta = 2.0 * eta * eta + 2.0 * eta * math.sqrt(1.0 + eta * eta)
        k2 = delta * self.contact_stiffness
        return k2, k2 / (omega * math.sqrt(1.0 + delta))

    def with_load(self, load_n: float, rise_s: float) -> ContactShape:
        """This shape with the body-weight loading ``load_n`` [N] (rounded to the 2 % grid) ramped in over
        ``rise_s`` [s] through the contact; unchanged for a contact that cannot bottom out (linear: the load's
        response is the load itself plus a small ramp transient, carried by the separate loading pulse)."""
        if math.isinf(self.bottom_compression_m) or not load_n > 0.0:
            return self
        return replace(self, load_n=speed_grid(load_n), load_rise_s=float(rise_s))

    def _system(self, stiffness: float | None = None, offset: float | None = None, load: float = 0.0,
                const: bool = False) -> tuple:
        """(A, C, x0): x' = A x, floor force F = C x, initial state for unit speed.

        ``stiffness``/``offset``: the elastic force is ``stiffness`` u_c + ``offset`` [N] (the bottomed regime)
        instead of k_c u_c; the offset acts through an extra constant state (= 1, last).

        States: the masses' velocities, the heel post's and the contact's compressions u_c, the Zener dashpot's
        displacement u_d (``"zener"``: F = (k + k_2) u_c - k_2 u_d, u_d' = k_2 (u_c - u_d) / c_2) and, with K_f, the
        floor surface's deflection u_f, which moves at (F - K_f u_f) / Z. Viscous: F = k u_c + c (w - u_f'), so
        F = beta (k u_c + c w + (c K_f / Z) u_f), beta = Z / (Z + c)."""
        z = self.floor_impedance
        k, c, kf = self.contact_stiffness, self.contact_damping, self.floor_stiffness
        k_el = k if stiffness is None else stiffness
        zener = self.loss_model == "zener" and c > 0.0
        inv_z = 0.0 if math.isinf(z) else 1.0 / z
        tip = self.tip_mass_kg > 0.0
        n = 4 if tip else 2  # (w, u_c) or (w_M, w_t, u_s, u_c)
        iw, ic = (1, 3) if tip else (0, 1)  # the contacting mass's velocity, the contact's compression
        i_d = n if zener else -1
        i_f = n + int(zener) if kf > 0.0 else -1
        const = const or offset is not None
        offset = 0.0 if offset is None else offset
        size = n + int(zener) + int(kf > 0.0) + int(const)
        cf = np.zeros(size)
        beta = 1.0 if (zener or math.isinf(z)) else z / (z + c)
        if zener:
            k2, c2 = self.zener()
            cf[ic], cf[i_d] = k_el + k2, -k2
        else:
            cf[iw], cf[ic] = beta * c, beta * k_el
            if kf > 0.0:
                cf[i_f] = beta * c * kf * inv_z
        if const:
            cf[-1] = beta * offset
        floor_vel = cf * inv_z  # u_f' = (F - K_f u_f) / Z as a row on the state
        if kf > 0.0:
            floor_vel[i_f] -= kf * inv_z
        a = np.zeros((size, size))
        x0 = np.zeros(size)
        if const:
            x0[-1] = 1.0
        if tip:
            m, mt, ks, cs = self.mass_kg, self.tip_mass_kg, self.post_stiffness, self.post_damping
            post = np.zeros(size)
            post[:3] = (cs, -cs, ks)  # heel-post force on the tip
            a[0] = -post / m
            a[1] = (post - cf) / mt
            a[2, :2] = (1.0, -1.0)
            x0[:2] = 1.0
        else:
            a[0] = -cf / self.mass_kg
            x0[0] = 1.0
        if const:
            a[0, -1] += load / self.mass_kg  # the body-weight loading on the foot mass (behind the heel post)
        a[ic] = -floor_vel
        a[ic, iw] += 1.0
        if zener:
            a[i_d, ic], a[i_d, i_d] = k2 / c2, -k2 / c2
        if kf > 0.0:
            a[i_f] = floor_vel
        return a, cf, x0

    def samples(self, fs: float) -> np.ndarray:
        """(n,) floor force [N] per unit touchdown speed [m/s] at ``fs`` [Hz], sample means (read-only)."""
        return _contact_samples(self, float(fs))

    def impulse_per_speed(self, fs: float = 96000.0) -> float:
        """Collision impulse [N s] per unit touchdown speed [m/s] ((1 + e) m for a rebound with restitution e)."""
        return float(self.samples(fs).sum() / fs)

    def peak_per_speed(self, fs: float = 96000.0) -> float:
        """Peak force [N] per unit touchdown speed [m/s]."""
        return float(self.samples(fs).max())


def speed_grid(speed_mps: float) -> float:
    """Touchdown speed [m/s] rounded to the log grid (ratio ``SPEED_RATIO``) that bottoming shapes are solved on."""
    lo = 0.01
    v = max(float(speed_mps), lo)
    return lo * SPEED_RATIO ** round(math.log(v / lo) / math.log(SPEED_RATIO))


@lru_cache(maxsize=4096)
def _contact_samples(shape: ContactShape, fs: float) -> np.ndarray:
    # a loaded contact whose covering holds is linear in speed and load: one basis per contact and rise serves all
    from .loaded import superposed

    samples = superposed(shape, fs)
    return _solve(shape, fs)[0] if samples is None else samples


@lru_cache(maxsize=256)
def _max_compression(shape: ContactShape) -> float:
    return _solve(shape, 96000.0)[1]


def _solve(shape: ContactShape, fs: float) -> tuple[np.ndarray, float]:
    """(sample means [N per m/s], max contact compression [m]) of ``shape`` at its ``speed_mps``.

    Piecewise exact: in each regime (covering free or bottomed; loading ramping or at its plateau) x' = A x + b t is
    solved modally on the fine grid's midpoints (the ramp through the affine particular solution p0 + p1 t,
    A p1 = -b, A p0 = p1); at the first midpoint where the contact compression crosses ``bottom_compression_m`` or
    the ramp reaches ``load_rise_s`` the solution restarts from that state in the next regime (the elastic force is
    continuous there). With a load the output is the floor force less the loading input."""
    ub = shape.bottom_compression_m
    k, kb = shape.contact_stiffness, shape.bottom_stiffness
    load, t_r = shape.load_n, shape.load_rise_s
    loaded = load > 0.0
    rate = load / t_r if loaded else 0.0
    const = math.isfinite(ub) or loaded
    cache: dict = {}

    def regime_of(bottomed: bool, plateau: bool) -> tuple:
        key = (bottomed, plateau)
        if key not in cache:
            kw = dict(stiffness=kb, offset=(k - kb) * ub) if bottomed else {}
            a, cf, x0 = shape._system(**kw, load=load if plateau else 0.0, const=const)
            p0 = p1 = np.zeros(a.shape[0])
            if loaded and not plateau:  # the ramp rate / M on the foot mass's velocity (state 0)
                n0 = a.shape[0] - 1
                b = np.zeros(n0)
                b[0] = rate / shape.mass_kg
                p1 = np.append(np.linalg.solve(a[:n0, :n0], -b), 0.0)
                p0 = np.append(np.linalg.solve(a[:n0, :n0], p1[:n0]), 0.0)
            lam, vec = np.linalg.eig(a)
            cache[key] = (a, cf, x0, lam, vec, p0, p1)
        return cache[key]

    ic = 3 if shape.tip_mass_kg > 0.0 else 1
    v = shape.speed_mps if const else 1.0
    x = regime_of(False, not loaded)[2] * v
    if const:
        x[-1] = 1.0
    h = 1.0 / (fs * _OVERSAMPLE)
    block, n_max = 8192, int(_MAX_DURATION_S / h)
    out: list[np.ndarray] = []
    peak, u_max, done, first, t0 = 0.0, 0.0, 0, 0.5, 0.0
    bottomed, plateau = False, not loaded
    while done < n_max and len(out) < 10_000:
        _, cf, _, lam, vec, p0, p1 = regime_of(bottomed, plateau)
        coef = np.linalg.solve(vec, (x - p0 - p1 * t0).astype(complex))
        switched = False
        for start in range(0, n_max - done, block):
            t = (first + start + np.arange(block)) * h
            t_abs = t0 + t
            states = np.real((np.exp(np.outer(t, lam)) * coef) @ vec.T) + p0 + np.outer(t_abs, p1)
            f, u = states @ cf, states[:, ic]
            r = f - (load if plateau else rate * t_abs) if loaded else f
            past_peak = np.ones(block, dtype=bool)
            if r.max() > peak:
                peak = float(r.max())
                past_peak = np.arange(block) > np.argmax(r)
            if loaded:  # the foot stays: stop once the residual has died out over a whole block at the plateau
                quiet = plateau and bool(np.all(past_peak)) and float(np.abs(r).max()) < 1e-4 * peak
                stop = np.flatnonzero(f <= 0.0)
                if quiet and not stop.size:
                    stop = np.array([block - 1])
            else:
                stop = np.flatnonzero((f <= 0.0) | (past_peak & (f < 1e-5 * peak)))
            stop = stop[stop > 0] if done + start == 0 else stop
            cross = np.flatnonzero(u > ub) if not bottomed else np.flatnonzero(u < ub)
            if not plateau:
                cross = np.union1d(cross, np.flatnonzero(t_abs >= t_r))
            cross = cross[cross > 0] if start == 0 else cross
            end_at = stop[0] if stop.size else block
            if cross.size and cross[0] < end_at and (math.isfinite(ub) or not plateau):
                i = int(cross[0])
                out.append(r[: i + 1])
                u_max = max(u_max, float(u[: i + 1].max()))
                if not plateau and t_abs[i] >= t_r:
                    plateau = True
                if (u[i] > ub) != bottomed and math.isfinite(ub):
                    bottomed = not bottomed
                x, first, switched, t0 = states[i], 1.0, True, float(t_abs[i])
                done += start + i + 1
                break
            out.append(r[:end_at])
            u_max = max(u_max, float(u[:end_at].max(initial=0.0)))
            if stop.size:
                done = n_max
                break
        else:
            done = n_max
        if not switched:
            break
    fine = np.concatenate(out)
    fine = (fine if loaded else np.maximum(fine, 0.0)) / v
    fine = np.concatenate([fine, np.zeros((-fine.shape[0]) % _OVERSAMPLE)])
    samples = fine.reshape(-1, _OVERSAMPLE).mean(axis=1)
    samples.setflags(write=False)
    return samples, u_max / v


def floor_stiffness(surface: Surface) -> float:
    """K_f = 8 sqrt(B s') [N/m] of ``surface``'s top plate on its resilient layer or bond; 0 for a single plate."""
    if surface.spring_n_per_m3 is None:
        return 0.0
    return 8.0 * math.sqrt(surface.top.bending_stiffness * surface.spring_n_per_m3)


def contact_shape(footwear: Footwear, surface: Surface, leg_mass_kg: float) -> ContactShape:
    """The collision of ``leg_mass_kg`` [kg] (foot + the leg's share) in ``footwear`` on ``surface``."""
    if not (math.isfinite(leg_mass_kg) and leg_mass_kg > 0.0):
        raise ValueError(f"leg_mass_kg must be > 0, got {leg_mass_kg!r}")
    area, perim = footwear.contact_area_m2, footwear.contact_perimeter_m
    springs = [(layer.stiffness(area, perim), layer.loss_factor) for layer in footwear.layers]
    floor_area = area
    cover = surface.covering
    k_cover = k_dense = math.inf
    if cover is not None:
        a_eff = math.sqrt(area / math.pi) + 0.5 * cover.thickness_m
        floor_area = math.pi * a_eff**2
        k_cover = cover.stiffness(floor_area, 2.0 * math.pi * a_eff)
        k_dense = cover.densified_stiffness(floor_area)
        springs.append((k_cover, cover.loss_factor))
    springs.append((surface.top.indentation_stiffness(floor_area), surface.top.loss_factor))
    k, eta = series_stiffness(springs)
    bottom = {}
    if math.isfinite(k_dense):  # the covering's compression k u_c / k_cover reaches its travel h eps_D
        dense = [(k_dense, cover.loss_factor) if i == len(springs) - 2 else p for i, p in enumerate(springs)]
        bottom = {"bottom_compression_m": k_cover * cover.travel_m / k,
                  "bottom_stiffness": series_stiffness(dense)[0]}  # fmt: skip
    kf = floor_stiffness(surface)
    total = leg_mass_kg + footwear.added_mass_kg
    tip = footwear.tip
    m_contact = tip.mass_kg if tip is not None else total
    c = eta * math.sqrt(k * m_contact)  # eta k / omega at omega = sqrt(k / m)
    if tip is None:
        return ContactShape(total, k, c, surface.top.point_impedance, floor_stiffness=kf, loss_model="zener",
                            **bottom)  # fmt: skip
    m_body = total - tip.mass_kg
    cs = tip.post_loss_factor * math.sqrt(tip.post_stiffness_n_per_m * m_body)
    return ContactShape(m_body, k, c, surface.top.point_impedance, floor_stiffness=kf, loss_model="zener",
                        tip_mass_kg=tip.mass_kg,
                        post_stiffness=tip.post_stiffness_n_per_m, post_damping=cs, **bottom)  # fmt: skip
