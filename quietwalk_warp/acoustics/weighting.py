"""Frequency weightings (A, Z) and the fast time weighting of IEC 61672-1, written in SciPy.

A-weighting is the analog transfer function of IEC 61672-1 (Annex E)

    H_A(s) = k s^4 / ((s + w1)^2 (s + w2) (s + w3) (s + w4)^2),   k = w4^2 10^(2/20)  (A(1 kHz) = 0 dB)

with f1 = 20.598997, f2 = 107.65265, f3 = 737.86223, f4 = 12194.217 Hz, mapped to a digital filter by one of two
designs:

* ``"matched_z"`` (default): poles and zeros mapped by z = exp(s/fs), plus two zeros at z = -b fitted so the digital
  magnitude follows the analog one (minimax over 10 Hz - min(20 kHz, fs/4)); normalised to 0 dB at 1 kHz. Error
  against the analog curve (measured): <= 0.02 dB from 10 Hz to 20 kHz at 96 kHz; at 48 kHz <= 0.04 dB to 10 kHz,
  0.06 dB at 12.5 kHz, 0.4 dB at 16 kHz, 1.4 dB at 20 kHz.
* ``"bilinear"``: ``scipy.signal.bilinear_zpk`` (no pre-warp). Loses 1.2 dB at 10 kHz at 48 kHz and 0.26 dB at 96 kHz.

Z-weighting here is the paper's analysis band, 20 Hz - 20 kHz (2nd-order Butterworth edges), not a flat pass-through:
an impact pulse carries a net impulse, so an unbounded low end would make "unweighted" levels depend on the record
length.

Fast time weighting (tau = 125 ms): y[n] = y[n-1] + alpha (x[n]^2 - y[n-1]), alpha = 1 - exp(-1/(fs tau)), from rest;
L_F = 10 log10(y / p0^2), p0 = 20 uPa. Check: a 1 Pa rms 1 kHz tone reads 93.98 dB (A or Z).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import optimize, signal

__all__ = [
    "A_WEIGHTING_POLES_HZ",
    "FAST_TIME_CONSTANT_S",
    "MIN_A_WEIGHTING_RATE_HZ",
    "P_REF_PA",
    "Z_BAND_HZ",
    "a_weighting_analog_db",
    "apply_weighting",
    "fast_alpha",
    "fast_time_weighting",
    "frequency_response_db",
    "level_db",
    "time_weighted_level",
    "weighting_sos",
]

P_REF_PA = 20e-6
"""Reference sound pressure [Pa]."""
FAST_TIME_CONSTANT_S = 0.125
"""IEC 61672-1 'F' (fast) exponential time constant [s]."""
A_WEIGHTING_POLES_HZ = (20.598997, 107.65265, 737.86223, 12194.217)
"""IEC 61672-1 pole frequencies f1, f2, f3, f4 [Hz]."""
Z_BAND_HZ = (20.0, 20000.0)
"""Band [Hz] used for the Z (unweighted) reference level: the paper's analysis band."""
MIN_A_WEIGHTING_RATE_HZ = 44100.0
"""Lowest sample rate [Hz] accepted for A/Z weighting: the weighting must reach 20 kHz."""
DESIGNS = ("matched_z", "bilinear")
CURVES = ("A", "Z")


def _check_rate(fs: float, *, name: str = "fs") -> float:
    try:
        fs = float(fs)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number [Hz], got {fs!r}") from None
    if not math.isfinite(fs) or fs <= 0.0:
        raise ValueError(f"{name} must be a positive finite sample rate [Hz], got {fs}")
    return fs


def _check_curve(curve: str) -> str:
    c = str(curve).upper()
    if c not in CURVES:
        raise ValueError(f"curve must be one of {CURVES}, got {curve!r}")
    return c


def _analog_zpk() -> tuple[np.ndarray, np.ndarray, float]:
    f1, f2, f3, f4 = A_WEIGHTING_POLES_HZ
    w1, w2, w3, w4 = (2.0 * np.pi * f for f in (f1, f2, f3, f4))
    z = np.zeros(4)
    p = -np.array([w1, w1, w2, w3, w4, w4])
    k = w4**2 * 10.0 ** (2.0 / 20.0)
    return z, p, k


def a_weighting_analog_db(f_hz: np.ndarray | float) -> np.ndarray:
    """The analog IEC 61672-1 A-weighting magnitude [dB] at frequencies ``f_hz`` [Hz] (any shape)."""
    f = np.asarray(f_hz, dtype=np.float64)
    if np.any(~np.isfinite(f)) or np.any(f <= 0.0):
        raise ValueError("frequencies must be positive and finite [Hz]")
    z, p, k = _analog_zpk()
    s = 2j * np.pi * f[..., None]
    h = k * np.prod(s - z, axis=-1) / np.prod(s - p, axis=-1)
    return 20.0 * np.log10(np.abs(h))


def _normalise_1k(z: np.ndarray, p: np.ndarray, fs: float) -> np.ndarray:
    _, h = signal.freqz_zpk(z, p, 1.0, worN=np.array([1000.0]), fs=fs)
    return signal.zpk2sos(z, p, 1.0 / abs(h[0]))


def _matched_z_sos(fs: float) -> np.ndarray:
    z, p, _ = _analog_zpk()
    pd = np.exp(p / fs)
    f_hi = min(20000.0, 0.25 * fs)  # a fit closer to Nyquist spoils 10 kHz at 48 kHz
    f_fit = np.geomspace(10.0, f_hi, 300)
    target = a_weighting_analog_db(f_fit)

    def design(b: float) -> np.ndarray:
        return _normalise_1k(np.r_[np.exp(z / fs), -b, -b], pd, fs)

    def max_error(b: float) -> float:
        _, h = signal.sosfreqz(design(b), worN=f_fit, fs=fs)
        return float(np.max(np.abs(20.0 * np.log10(np.abs(h)) - target)))

    best = optimize.minimize_scalar(max_error, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-6})
    return design(float(best.x))


@lru_cache(maxsize=32)
def _weighting_sos_cached(curve: str, fs: float, design: str) -> np.ndarray:
    if curve == "Z":
        lo, hi = Z_BAND_HZ
        return signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    if design == "matched_z":
        return _matched_z_sos(fs)
    z, p, k = _analog_zpk()
    zd, pd, kd = signal.bilinear_zpk(z, p, k, fs)
    return signal.zpk2sos(zd, pd, kd)


def weighting_sos(curve: str, fs: float, design: str = "matched_z") -> np.ndarray:
    """Second-order sections (n_sections, 6) of the ``curve`` ('A' or 'Z') weighting at sample rate ``fs`` [Hz].

    ``design`` ('matched_z' or 'bilinear') applies to A only. Raises ValueError for ``fs`` below 44.1 kHz: the
    weighting must reach 20 kHz (record at 48 kHz or more, or resample first).
    """
    curve = _check_curve(curve)
    fs = _check_rate(fs)
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}")
    if fs < MIN_A_WEIGHTING_RATE_HZ:
        raise ValueError(
            f"fs = {fs:g} Hz is too low for {curve}-weighting (needs >= {MIN_A_WEIGHTING_RATE_HZ:g} Hz to reach 20 kHz)"
        )
    return _weighting_sos_cached(curve, fs, design).copy()


def frequency_response_db(sos: np.ndarray, f_hz: np.ndarray | float, fs: float) -> np.ndarray:
    """Magnitude [dB] of the digital filter ``sos`` at frequencies ``f_hz`` [Hz] for sample rate ``fs``."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=np.float64))
    _, h = signal.sosfreqz(sos, worN=f, fs=_check_rate(fs))
    return 20.0 * np.log10(np.maximum(np.abs(h), 1e-300))


def _check_signal(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] == 0:
        raise ValueError(f"{name} must be a non-empty signal with time on the last axis, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or inf")
    return x


def apply_weighting(p: np.ndarray, fs: float, curve: str = "A", design: str = "matched_z") -> np.ndarray:
    """Weight a sound pressure signal ``p`` [Pa] (time on the last axis, sampled at ``fs`` [Hz]); filter from rest."""
    p = _check_signal(p, "p")
    return signal.sosfilt(weighting_sos(curve, fs, design), p, axis=-1)


def fast_alpha(fs: float, time_constant_s: float = FAST_TIME_CONSTANT_S) -> float:
    """The one-pole smoothing coefficient alpha = 1 - exp(-1/(fs tau)) of the exponential time weighting."""
    fs = _check_rate(fs)
    if not (math.isfinite(time_constant_s) and time_constant_s > 0.0):
        raise ValueError(f"time_constant_s must be positive, got {time_constant_s}")
    return -math.expm1(-1.0 / (fs * time_constant_s))


def fast_time_weighting(
    p: np.ndarray, fs: float, time_constant_s: float = FAST_TIME_CONSTANT_S, initial: float | np.ndarray = 0.0
) -> np.ndarray:
    """Exponentially time-weighted mean square [Pa^2] of ``p`` [Pa] (time on the last axis).

    y[n] = y[n-1] + alpha (p[n]^2 - y[n-1]) with y[-1] = ``initial`` (default: from rest).
    """
    p = _check_signal(p, "p")
    a = fast_alpha(fs, time_constant_s)
    zi = (1.0 - a) * np.broadcast_to(np.asarray(initial, dtype=np.float64), p.shape[:-1])[..., None]
    y, _ = signal.lfilter([a], [1.0, -(1.0 - a)], p * p, axis=-1, zi=zi)
    return y


def level_db(mean_square_pa2: np.ndarray | float) -> np.ndarray:
    """Sound level [dB re 20 uPa] of a mean-square pressure [Pa^2]; zero gives -inf."""
    ms = np.asarray(mean_square_pa2, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(ms / P_REF_PA**2)


def time_weighted_level(p: np.ndarray, fs: float, curve: str = "A", design: str = "matched_z") -> np.ndarray:
    """L_AF(t) (or L_ZF) [dB] of pressure ``p`` [Pa] at every sample: weighting, then fast time weighting."""
    return level_db(fast_time_weighting(apply_weighting(p, fs, curve, design), fs))
