"""Batched scoring without full audio synthesis: per-pulse tables + exact energy bookkeeping of the fast weighting.

Everything between force and level is linear and time invariant except the squaring, and a microphone sees pulse i as
c_i^(1/2) g_tau_i(t - t_i), with c_i = (G(r_i) J_i)^2 and g_tau the weighted response of the floor to a unit-impulse
half-sine of duration tau. So for each floor and weighting curve we tabulate, on a log grid of tau (ratio 1.01,
0.1 ms - 100 ms; entries computed lazily, only where pulses fall), using the same discrete filters as the audio path:

    S(tau)    = sum_n g[n]^2                               (energy)
    Ymax(tau) = max_n y[n],  npk(tau) = argmax            (fast-weighted mean square of g alone, from rest)
    Q(tau)    = alpha sum_n g[n]^2 (1 - alpha)^(-n)       (what remains of y after the pulse, rewound to its onset)

and interpolate log S, log Ymax, log Q and npk linearly in log tau. With onset samples s_i in a window of N_w samples:

    background before pulse k   B_k = sum_{j<k} c_j Q_j (1 - alpha)^(s_k - s_j)   (recursion over pulses)
    PNL = max_k [c_k Ymax_k + B_k (1 - alpha)^npk_k]
    MNL = (1/N_w) sum_k c_k [S_k(d_k) - (1 - alpha)^d_k Q_k(d_k) / alpha],   d_k = N_w - s_k

where S(d), Q(d) are the partial sums over the first d samples (stored every 0.5 ms and interpolated), so a pulse
whose ringing runs past the window end counts only up to the end, as in the audio path.

This equals the audio-rate result exactly when pulse responses do not overlap; overlapping tails (bottoming pairs,
ringing floors) drop their cross terms and the background is taken at the peak of the pulse alone. Tests bound the
difference to the audio path (< 0.05 dB on synthetic walks). Pulses with tau outside the grid are clamped and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import fft as sp_fft, signal

from .impacts import Pulses
from .materials import Plate
from .radiation import forced_gain, surface_kernel
from .synthesis import half_sine_samples
from .weighting import fast_alpha, weighting_sos

__all__ = ["PulseLevelTable", "TAU_GRID_RANGE_S", "pulse_table", "score_pulses"]

TAU_GRID_RANGE_S = (1e-4, 0.1)
"""Range [s] of the pulse-duration grid."""
_FILTER_TAIL_S = 0.1


@dataclass
class PulseLevelTable:
    """Lazily filled per-tau table for one floor plate and one weighting curve (see module docstring)."""

    plate: Plate
    curve: str
    fs: float
    design: str = "matched_z"
    resonant: bool = True
    modes_per_octave: int = 48
    tail_s: float = 1.0
    ratio: float = 1.01
    _entries: dict = field(default_factory=dict, repr=False)
    _partial: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if not (1.0 < self.ratio <= 1.5):
            raise ValueError(f"tau grid ratio must be in (1, 1.5], got {self.ratio}")
        kernel = surface_kernel(self.plate, self.fs, resonant=self.resonant, modes_per_octave=self.modes_per_octave,
                                tail_s=self.tail_s)  # fmt: skip
        tail = int(round(_FILTER_TAIL_S * self.fs))
        impulse = np.concatenate([kernel, np.zeros(tail)])
        self._g = signal.sosfilt(weighting_sos(self.curve, self.fs, self.design), impulse)
        self.alpha = fast_alpha(self.fs)
        lo, hi = TAU_GRID_RANGE_S
        self.n_grid = int(math.ceil(math.log(hi / lo) / math.log(self.ratio))) + 1
        n_max = self._g.shape[0] + int(math.ceil(hi * self.fs)) + 1
        self._nfft = sp_fft.next_fast_len(n_max, real=True)
        self._G = np.fft.rfft(self._g, self._nfft)
        self.partial_step = max(1, int(round(5e-4 * self.fs)))
        """Samples between stored partial sums."""

    def tau(self, j: np.ndarray) -> np.ndarray:
        """Grid durations [s] at indices j."""
        return TAU_GRID_RANGE_S[0] * self.ratio ** np.asarray(j, dtype=np.float64)

    def _compute(self, js: list[int]) -> None:
        decay = -math.log1p(-self.alpha)  # 1 / (fs T)
        for start in range(0, len(js), 8):
            batch = js[start : start + 8]
            spectra = np.stack([np.fft.rfft(half_sine_samples(float(self.tau(j)), self.fs), self._nfft) for j in batch])
            g = np.fft.irfft(spectra * self._G[None, :], self._nfft, axis=-1)
            x2 = g * g
            y = signal.lfilter([self.alpha], [1.0, -(1.0 - self.alpha)], x2, axis=-1)
            n = np.arange(x2.shape[-1])
            cum_s = np.concatenate([np.zeros((len(batch), 1)), np.cumsum(x2, axis=-1)], axis=-1)
            cum_q = np.concatenate([np.zeros((len(batch), 1)), self.alpha * np.cumsum(x2 * np.exp(n * decay), axis=-1)],
                                   axis=-1)  # fmt: skip
            for b, j in enumerate(batch):
                self._entries[j] = (float(cum_s[b, -1]), float(y[b].max()), float(np.argmax(y[b])), float(cum_q[b, -1]))
                self._partial[j] = (cum_s[b, :: self.partial_step].copy(), cum_q[b, :: self.partial_step].copy())

    def _index(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = np.asarray(tau_s, dtype=np.float64)
        lo, hi = TAU_GRID_RANGE_S
        clamped = (tau < lo) | (tau > hi * (1 + 1e-12))
        u = np.log(np.clip(tau, lo, hi) / lo) / math.log(self.ratio)
        j0 = np.clip(np.floor(u).astype(np.int64), 0, self.n_grid - 2)
        return j0, np.clip(u - j0, 0.0, 1.0), clamped

    def partial(self, tau_s: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S(d), Q(d)): the sums over the first ``samples`` samples of the responses to pulses ``tau_s`` (1-D)."""
        j0, w, _ = self._index(tau_s)
        self.lookup(tau_s)
        d = np.asarray(samples, dtype=np.float64)
        out_s, out_q = np.zeros(j0.shape), np.zeros(j0.shape)
        for j in np.unique(j0):
            at = j0 == j
            for jj, weight in ((j, 1.0 - w[at]), (j + 1, w[at])):
                cs, cq = self._partial[int(jj)]
                x = np.arange(cs.shape[0]) * self.partial_step
                out_s[at] += weight * np.interp(d[at], x, cs)
                out_q[at] += weight * np.interp(d[at], x, cq)
        return out_s, out_q

    @property
    def response_samples(self) -> int:
        """Length [samples] beyond which a pulse's response is complete (partial sums equal the totals)."""
        return self._g.shape[0] + int(math.ceil(TAU_GRID_RANGE_S[1] * self.fs))

    def lookup(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(S, Ymax, npk, Q, clamped) for durations ``tau_s`` [s] (any shape), per unit G J."""
        j0, w, clamped = self._index(tau_s)
        need = sorted(set(np.unique(j0).tolist()) | set((np.unique(j0) + 1).tolist()) - set(self._entries))
        if need:
            self._compute(need)
        table = np.array([self._entries.get(j, (np.nan,) * 4) for j in range(int(j0.max(initial=0)) + 2)])
        a, b = table[j0], table[j0 + 1]
        out = []
        for col in range(4):
            if col == 2:
                out.append((1 - w) * a[..., col] + w * b[..., col])
            else:
                out.append(np.exp((1 - w) * np.log(a[..., col]) + w * np.log(b[..., col])))
        return out[0], out[1], out[2], out[3], clamped


@lru_cache(maxsize=32)
def pulse_table(plate: Plate, curve: str, fs: float, design: str = "matched_z", resonant: bool = True,
                modes_per_octave: int = 48, tail_s: float = 1.0, ratio: float = 1.01) -> PulseLevelTable:  # fmt: skip
    """The shared (cached) table for these settings."""
    return PulseLevelTable(plate, curve.upper(), float(fs), design, resonant, int(modes_per_octave), float(tail_s),
                           float(ratio))  # fmt: skip


def score_pulses(
    pulses: Pulses,
    plates: list[Plate],
    *,
    fs: float,
    t0_s: float,
    n_samples: int,
    curve: str = "A",
    design: str = "matched_z",
    resonant: bool = True,
    modes_per_octave: int = 48,
    tail_s: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Energy mean and max of the fast-weighted mean square [Pa^2], each (N worlds, 2 mics), and the clamped count.

    Only pulses with onset in [t0, t0 + n_samples / fs) count; the meter starts from rest at t0.
    """
    n_worlds = pulses.num_worlds
    if len(plates) != n_worlds:
        raise ValueError(f"need one plate per world ({n_worlds}), got {len(plates)}")
    mean_sq = np.zeros((n_worlds, 2))
    max_sq = np.zeros((n_worlds, 2))
    onset = np.round((pulses.time_s - t0_s) * fs).astype(np.int64)
    inside = (onset >= 0) & (onset < n_samples) & (pulses.impulse_ns > 0.0)
    clamped_total = 0
    by_plate: dict[Plate, list[int]] = {}
    for w, p in enumerate(plates):
        by_plate.setdefault(p, []).append(w)
    alpha = fast_alpha(fs)
    log_keep = math.log1p(-alpha)
    for plate, worlds in by_plate.items():
        sel = np.flatnonzero(inside & np.isin(pulses.world, worlds))
        if sel.size == 0:
            continue
        table = pulse_table(plate, curve, fs, design, resonant, modes_per_octave, tail_s)
        s_e, y_pk, n_pk, q, clamped = table.lookup(pulses.tau_s[sel])
        clamped_total += int(clamped.sum())
        world = pulses.world[sel]
        s = onset[sel]
        c = (forced_gain(pulses.mic_distance_m[sel], plate) * pulses.impulse_ns[sel][:, None]) ** 2  # (P, 2)
        # Energy mean: closed form per pulse; responses cut by the window end use the partial sums.
        to_end = n_samples - s
        cut = np.flatnonzero(to_end < table.response_samples)
        if cut.size:
            s_e, q_e = s_e.copy(), q.copy()
            s_e[cut], q_e[cut] = table.partial(pulses.tau_s[sel][cut], to_end[cut])
        else:
            q_e = q
        leak = np.exp(to_end * log_keep)[:, None] * (q_e / alpha)[:, None]
        np.add.at(mean_sq, world, c * (s_e[:, None] - leak))
        # Peak: recursion over each world's pulses in time order (pulses are sorted by world, then time).
        first = np.r_[True, world[1:] != world[:-1]]
        rank = np.arange(sel.size) - np.maximum.accumulate(np.where(first, np.arange(sel.size), 0))
        k_max = int(rank.max()) + 1
        slots = np.unique(world)
        row = np.searchsorted(slots, world)
        grid = lambda v, fill=0.0: _scatter(v, row, rank, (slots.size, k_max), fill)  # noqa: E731
        s_g = grid(s.astype(np.float64), np.inf)
        cq = grid(c * q[:, None])
        cy = grid(c * y_pk[:, None])
        pk = grid(n_pk.astype(np.float64))
        background = np.zeros((slots.size, 2))
        best = np.zeros((slots.size, 2))
        for k in range(k_max):
            valid = np.isfinite(s_g[:, k])[:, None]
            if k > 0:
                gap = np.where(valid[:, 0], s_g[:, k] - np.where(valid[:, 0], s_g[:, k - 1], 0.0), 0.0)
                background = (background + cq[:, k - 1]) * np.exp(gap * log_keep)[:, None]
            peak = cy[:, k] + background * np.exp(pk[:, k] * log_keep)[:, None]
            best = np.where(valid, np.maximum(best, peak), best)
        max_sq[slots] = best
    return mean_sq / n_samples, max_sq, clamped_total


def _scatter(values: np.ndarray, row: np.ndarray, col: np.ndarray, shape: tuple[int, int], fill: float) -> np.ndarray:
    out = np.full(shape + values.shape[1:], fill, dtype=np.float64)
    out[row, col] = values
    return out
