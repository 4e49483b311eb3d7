"""Floor radiation: contact force F(t) [N] on the floor -> sound pressure p(t) [Pa] at a microphone.

    p(t) = G(r) [F(t) + (h_res * F)(t)],      G(r) = -rho0 / (2 pi r m'')

* Forced part (point force on a thin plate below coincidence): the plate's net volume acceleration is F / m'', which
  radiates as a baffled monopole, p = rho0 F / (2 pi r m''). Checked against the reference: 2 N s on 150 mm concrete
  at 1 m, half-sine tau = 1/3/10 ms -> L_AFmax 69.5/56.5/37.6 dB (tests).
* Resonant part: the plate's free bending waves, excited with power |F|^2 Re(Y) / 2 (Y = 1 / (8 sqrt(B m''))), hold
  the energy P / (omega eta) and radiate with efficiency sigma(f); relative to the forced power this is
  R(f) = pi sigma(f) f_c / (4 f eta(f)) (SEA; sigma after EN 12354-1 Annex B, eta(f) = eta_int + c / sqrt(f)).
  h_res is a bank of damped modes, ``modes_per_octave`` per octave from 20 Hz to min(20 kHz, 0.45 fs), each
  a_j exp(-pi f_j eta t) sin(2 pi f_j t) with a_j^2 = 8 pi f_j eta(f_j) df_j R(f_j) so that its band-averaged
  |H_res(f)|^2 = R(f); frequencies jittered and signs drawn with a seed from the plate name (deterministic). The
  tail is cut at ``tail_s`` (raised-cosine fade over the last 10%). It is radiated as if from the contact point.

Microphones sit ``mic_height_m`` above the floor on each leg, like the paper's leg-mounted microphones: the
microphone of leg l is at that foot's sole centre (horizontally) plus ``mic_offset_m`` sideways, so the distance from
a contact at foot f is r = sqrt(|xy_f - xy_l|^2 + offset^2 + height^2), taken at the touchdown step.
"""

from __future__ import annotations

import zlib
from functools import lru_cache

import numpy as np

from .materials import AIR_DENSITY, SOUND_SPEED, Plate

__all__ = ["forced_gain", "microphone_distances", "radiation_efficiency", "resonant_impulse_response",
           "resonant_to_forced_ratio", "surface_kernel"]  # fmt: skip


def forced_gain(distance_m: np.ndarray, plate: Plate) -> np.ndarray:
    """G(r) = -rho0 / (2 pi r m'') [Pa/N] (negative: the floor is pushed away from the microphone)."""
    r = np.asarray(distance_m, dtype=np.float64)
    if np.any(~np.isfinite(r)) or np.any(r <= 0.0):
        raise ValueError("microphone distances must be positive and finite [m]")
    return -AIR_DENSITY / (2.0 * np.pi * r * plate.mass_per_area)


def microphone_distances(touchdown_foot: np.ndarray, foot_xy: np.ndarray, *, mic_height_m: float,
                         mic_offset_m: float) -> np.ndarray:  # fmt: skip
    """(M, 2) distance [m] from each touchdown's contact point to the microphone on leg 0 and leg 1.

    ``touchdown_foot`` (M,) 0/1; ``foot_xy`` (M, 2 feet, 2) horizontal positions [m] at the touchdown step.
    """
    if not (np.isfinite(mic_height_m) and mic_height_m > 0.0):
        raise ValueError(f"mic_height_m must be > 0, got {mic_height_m}")
    if not (np.isfinite(mic_offset_m) and mic_offset_m >= 0.0):
        raise ValueError(f"mic_offset_m must be >= 0, got {mic_offset_m}")
    m = touchdown_foot.shape[0]
    contact_xy = foot_xy[np.arange(m), touchdown_foot]  # (M, 2)
    d2 = np.sum((foot_xy - contact_xy[:, None, :]) ** 2, axis=-1)  # (M, 2 mics)
    return np.sqrt(d2 + mic_offset_m**2 + mic_height_m**2)


def radiation_efficiency(f_hz: np.ndarray, plate: Plate) -> np.ndarray:
    """Radiation efficiency sigma(f) [-] of the floor panel (EN 12354-1 Annex B, simply supported, capped at 2)."""
    f = np.asarray(f_hz, dtype=np.float64)
    c, fc = SOUND_SPEED, plate.coincidence_frequency_hz
    l1, l2 = plate.panel_size_m
    s1 = 1.0 / np.sqrt(np.maximum(1.0 - fc / np.maximum(f, fc * (1 + 1e-9)), 1e-12))
    s2 = 4.0 * l1 * l2 * (f / c) ** 2
    s3 = np.sqrt(2.0 * np.pi * f * (l1 + l2) / (16.0 * c))
    f11 = c**2 / (4.0 * fc) * (1.0 / l1**2 + 1.0 / l2**2)
    lam = np.sqrt(np.minimum(f / fc, 1.0 - 1e-9))
    d1 = ((1 - lam**2) * np.log((1 + lam) / (1 - lam)) + 2 * lam) / (4 * np.pi**2 * (1 - lam**2) ** 1.5)
    d2 = 8 * c**2 * (1 - 2 * lam**2) / (fc**2 * np.pi**4 * l1 * l2 * lam * np.sqrt(1 - lam**2))
    d2 = np.where(f < fc / 2, d2, 0.0)
    below = 2.0 * (l1 + l2) / (l1 * l2) * c / fc * d1 + d2
    if f11 <= fc / 2:
        below = np.where((f < f11) & (below > s2), s2, below)
    sigma = np.where(f >= fc, np.minimum(s1, s3), np.minimum(below, s3))
    return np.minimum(sigma, 2.0)


def resonant_to_forced_ratio(f_hz: np.ndarray, plate: Plate) -> np.ndarray:
    """R(f) = pi sigma(f) f_c / (4 f eta(f)) [-]: resonant over forced radiated power for a point force."""
    f = np.asarray(f_hz, dtype=np.float64)
    return np.pi * radiation_efficiency(f, plate) * plate.coincidence_frequency_hz / (4.0 * f * plate.loss_factor_at(f))


@lru_cache(maxsize=16)
def resonant_impulse_response(plate: Plate, fs: float, modes_per_octave: int = 48, tail_s: float = 1.0) -> np.ndarray:
    """Discrete h_res[n] = h_res(n / fs) / fs [-] (so that (h_res * F)[n] = sum_m h_res[m] F[n - m]). Read-only."""
    if modes_per_octave < 1 or tail_s <= 0.0:
        raise ValueError("modes_per_octave must be >= 1 and tail_s > 0")
    f_lo, f_hi = 20.0, min(20000.0, 0.45 * fs)
    n_modes = int(np.ceil(np.log2(f_hi / f_lo) * modes_per_octave))
    edges = f_lo * (f_hi / f_lo) ** (np.arange(n_modes + 1) / n_modes)
    rng = np.random.default_rng(zlib.crc32(plate.name.encode()))
    f_j = edges[:-1] * (edges[1:] / edges[:-1]) ** rng.uniform(0.1, 0.9, n_modes)
    df_j = np.diff(edges)
    decay = np.pi * f_j * plate.loss_factor_at(f_j)
    amp = np.sqrt(8.0 * decay * df_j * resonant_to_forced_ratio(f_j, plate)) * rng.choice([-1.0, 1.0], n_modes)
    n_tail = int(round(tail_s * fs))
    h = np.zeros(n_tail)
    for fj, dj, aj in zip(f_j, decay, amp):
        n_j = min(n_tail, int(np.ceil(18.4 / dj * fs)))  # 80 dB down
        t = np.arange(n_j) / fs
        h[:n_j] += aj * np.exp(-dj * t) * np.sin(2.0 * np.pi * fj * t)
    n_fade = max(1, n_tail // 10)
    h[-n_fade:] *= 0.5 * (1.0 + np.cos(np.pi * np.arange(1, n_fade + 1) / n_fade))
    h /= fs
    h.setflags(write=False)
    return h


def surface_kernel(plate: Plate, fs: float, *, resonant: bool = True, modes_per_octave: int = 48,
                   tail_s: float = 1.0) -> np.ndarray:  # fmt: skip
    """The dimensionless discrete kernel delta + h_res (or just delta) mapping G(r) F[n] to pressure. Read-only."""
    if not resonant:
        k = np.ones(1)
    else:
        k = resonant_impulse_response(plate, float(fs), int(modes_per_octave), float(tail_s)).copy()
        k[0] += 1.0
    k.setflags(write=False)
    return k
