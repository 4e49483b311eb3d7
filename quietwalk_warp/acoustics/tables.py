"""Batched scoring without full audio synthesis: per-shape tables + exact energy bookkeeping of the fast weighting.

Everything between force and level is linear and time invariant except the squaring, and a microphone sees pulse i as
c_i^(1/2) g_s(t - t_i), with c_i = (G(r_i) a_i)^2 (a_i the pulse's amplitude) and g_s the weighted response of the
floor to the unit pulse shape s (a collision per footwear x surface, a loading half-sine per duration on a 1 % grid).
So for each floor and weighting curve we tabulate, per shape, with the same discrete filters as the audio path:

    S     = sum_n g[n]^2                               (energy)
    Ymax  = max_n y[n],  npk = argmax                  (fast-weighted mean square of g alone, from rest)
    Q     = alpha sum_n g[n]^2 (1 - alpha)^(-n)        (what remains of y after the pulse, rewound to its onset)

With onset samples s_i in a window of N_w samples:

    background before pulse k   B_k = sum_{j<k} c_j Q_j (1 - alpha)^(s_k - s_j)   (recursion over pulses)
    PNL = max_k [c_k Ymax_k + B_k (1 - alpha)^npk_k]
    MNL = (1/N_w) sum_k c_k [S_k(d_k) - (1 - alpha)^d_k Q_k(d_k) / alpha],   d_k = N_w - s_k

where S(d), Q(d) are the partial sums over the first d samples (stored every 0.5 ms and interpolated), so a pulse
whose ringing runs past the window end counts only up to the end, as in the audio path.

A loaded collision on a covering that holds is one of a family per contact and loading rise, a function of
lambda = load / speed alone (``loaded``): its entries are interpolated between nodes of the family
(``ShapeLevelTable._interpolate``; within 0.01 dB of a table of its own for the presets' light landings).

This equals the audio-rate result when pulse responses do not overlap; overlapping ones (a collision and its
loading pulse start together) drop their cross terms and the background is taken at the peak of the pulse alone.
Tests bound the difference to the audio path on synthetic walks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import fft as sp_fft, signal

from .impacts import Pulses
from .loaded import NODE_STEP, LoadNode, lambda_index, node_family, superposed
from .materials import Surface
from .radiation import forced_gain, surface_kernel
from .weighting import fast_alpha, weighting_sos

__all__ = ["ShapeLevelTable", "score_pulses", "shape_table"]

_FILTER_TAIL_S = 0.1
INTERPOLATION_TOLERANCE = 1e-3
"""Relative miss (0.004 dB) of a shape's own force energy that an interpolated table entry may show
(``ShapeLevelTable._interpolate``); beyond it the entry is tabulated at the shape's own lambda."""
PEAK_SHIFT_S = 2e-3
"""Nodes whose fast-weighted peaks lie further apart than this [s] are not interpolated between."""


@dataclass
class ShapeLevelTable:
    """Lazily filled per-shape table for one floor construction and one weighting curve (module docstring)."""

    surface: Surface
    curve: str
    fs: float
    design: str = "matched_z"
    resonant: bool = True
    modes_per_octave: int = 48
    tail_s: float = 1.0
    interpolate: bool = True
    """Loaded collisions that do not bottom out take their entries from nodes in lambda (``_interpolate``); False:
    one table per shape (the reference)."""
    _entries: dict = field(default_factory=dict, repr=False)
    _partial: dict = field(default_factory=dict, repr=False)
    _spectra: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        kernel = surface_kernel(self.surface, self.fs, resonant=self.resonant, modes_per_octave=self.modes_per_octave,
                                tail_s=self.tail_s)  # fmt: skip
        tail = int(round(_FILTER_TAIL_S * self.fs))
        impulse = np.concatenate([kernel, np.zeros(tail)])
        self._g = signal.sosfilt(weighting_sos(self.curve, self.fs, self.design), impulse)
        self.alpha = fast_alpha(self.fs)
        self.partial_step = max(1, int(round(5e-4 * self.fs)))
        """Samples between stored partial sums."""
        self._max_len = self._g.shape[0]
        self._growth = np.zeros(0)

    def _spectrum(self, nfft: int) -> np.ndarray:
        """rfft of the weighted floor response at ``nfft`` points (cached: most shapes share a few lengths)."""
        if nfft not in self._spectra:
            if len(self._spectra) > 8:
                self._spectra.clear()
            self._spectra[nfft] = sp_fft.rfft(self._g, nfft)
        return self._spectra[nfft]

    def _compute(self, shape) -> None:
        x = np.asarray(shape.samples(self.fs), dtype=np.float64)
        n = self._g.shape[0] + x.shape[0]
        # a length rounded up to a multiple of 2048 samples shares the floor's spectrum with most other shapes
        nfft = sp_fft.next_fast_len(-(-n // 2048) * 2048, real=True)
        g = sp_fft.irfft(sp_fft.rfft(x, nfft) * self._spectrum(nfft), nfft)[:n]
        x2 = g * g
        y = signal.lfilter([self.alpha], [1.0, -(1.0 - self.alpha)], x2)
        if self._growth.shape[0] < n:
            self._growth = np.exp(np.arange(n) * -math.log1p(-self.alpha))
        # Q's weights (1 - alpha)^(-n) grow along the response: sum in a scaled form to stay finite
        cum_s = np.concatenate([[0.0], np.cumsum(x2)])
        cum_q = np.concatenate([[0.0], self.alpha * np.cumsum(x2 * self._growth[:n])])
        self._entries[shape] = (float(cum_s[-1]), float(y.max()), float(np.argmax(y)), float(cum_q[-1]))
        self._partial[shape] = (cum_s[:: self.partial_step].copy(), cum_q[:: self.partial_step].copy())
        self._max_len = max(self._max_len, n)

    def _interpolate(self, shape) -> bool:
        """Fill a loaded, non-bottoming collision's entries from three neighbouring ``loaded.LoadNode``s of its family,
        quadratic in lambda = load / speed (on a fixed support the entries are exactly quadratic in lambda; the
        support, up to where the foot leaves, drifts slowly). The nodes around the shape's lambda are taken if the same
        interpolation gives the shape's own force energy to ``INTERPOLATION_TOLERANCE``, else the three to its left,
        else to its right (the foot leaving at another bounce, or staying, is a jump in the shape between two nodes);
        where none passes, or the nodes' fast-weighted peaks lie more than ``PEAK_SHIFT_S`` apart, the node at the
        shape's own lambda (exact, shared by every (v, L) of that ratio). False where the shape bottoms out: it gets
        its own table."""
        x = superposed(shape, self.fs) if getattr(shape, "load_n", 0.0) > 0.0 else None
        if x is None:
            return False
        family, rise, j = node_family(shape), float(shape.load_rise_s), lambda_index(shape)
        lam, energy = shape.load_n / shape.speed_mps, float(x @ x)
        centre = int(round(j / NODE_STEP))
        for first in (centre - 1, centre - 2, centre):
            nodes = [LoadNode(family, rise, (first + d) * NODE_STEP) for d in range(3)]
            lams = [node.lam for node in nodes]
            w = np.array([math.prod((lam - lams[b]) / (lams[a] - lams[b]) for b in range(3) if b != a)
                          for a in range(3)])  # Lagrange weights
            guess = float(w @ np.array([float(node.samples(self.fs) @ node.samples(self.fs)) for node in nodes]))
            if abs(guess / energy - 1.0) <= INTERPOLATION_TOLERANCE:
                break
        else:
            nodes = []
        for node in nodes:
            if node not in self._entries:
                self._compute(node)
        # the fast-weighted peak of a long (staying) shape can move to a second maximum between nodes: a kink
        if not nodes or np.ptp([self._entries[node][2] for node in nodes]) > PEAK_SHIFT_S * self.fs:
            nodes, w = [LoadNode(family, rise, j)], np.ones(1)  # exact at the shape's own ratio, shared by all of it
            if nodes[0] not in self._entries:
                self._compute(nodes[0])
        entry = tuple(float(v) for v in w @ np.array([self._entries[node] for node in nodes]))
        if min(entry[0], entry[1], entry[3]) <= 0.0:
            return False
        size = max(self._partial[node][0].shape[0] for node in nodes)
        pad = lambda a: np.concatenate([a, np.full(size - a.shape[0], a[-1])])  # noqa: E731 (sums stay at the total)
        self._partial[shape] = tuple(w @ np.stack([pad(self._partial[node][k]) for node in nodes]) for k in (0, 1))
        self._entries[shape] = entry
        return True

    def lookup(self, shapes: list) -> np.ndarray:
        """(len(shapes), 4): S, Ymax, npk, Q per shape (per unit G a)."""
        for s in shapes:
            if s not in self._entries and not (self.interpolate and self._interpolate(s)):
                self._compute(s)
        return np.array([self._entries[s] for s in shapes]).reshape(-1, 4)

    def partial(self, shape, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S(d), Q(d)): the sums over the first ``samples`` samples of ``shape``'s response."""
        self.lookup([shape])
        cs, cq = self._partial[shape]
        x = np.arange(cs.shape[0]) * self.partial_step
        d = np.asarray(samples, dtype=np.float64)
        return np.interp(d, x, cs), np.interp(d, x, cq)

    @property
    def response_samples(self) -> int:
        """Length [samples] beyond which every tabulated response is complete (partial sums equal the totals)."""
        return self._max_len


@lru_cache(maxsize=32)
def shape_table(surface: Surface, curve: str, fs: float, design: str = "matched_z", resonant: bool = True,
                modes_per_octave: int = 48, tail_s: float = 1.0) -> ShapeLevelTable:  # fmt: skip
    """The shared (cached) table for these settings."""
    return ShapeLevelTable(surface, curve.upper(), float(fs), design, resonant, int(modes_per_octave), float(tail_s))


def score_pulses(
    pulses: Pulses,
    surfaces: list[Surface],
    *,
    fs: float,
    t0_s: float,
    n_samples: int,
    curve: str = "A",
    design: str = "matched_z",
    resonant: bool = True,
    modes_per_octave: int = 48,
    tail_s: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Energy mean and max of the fast-weighted mean square [Pa^2], each (N worlds, 2 mics).

    Only pulses with onset in [t0, t0 + n_samples / fs) count; the meter starts from rest at t0.
    """
    n_worlds = pulses.num_worlds
    if len(surfaces) != n_worlds:
        raise ValueError(f"need one surface per world ({n_worlds}), got {len(surfaces)}")
    mean_sq = np.zeros((n_worlds, 2))
    max_sq = np.zeros((n_worlds, 2))
    onset = np.round((pulses.time_s - t0_s) * fs).astype(np.int64)
    inside = (onset >= 0) & (onset < n_samples) & (pulses.amplitude > 0.0)
    by_plate: dict[Surface, list[int]] = {}
    for w, p in enumerate(surfaces):
        by_plate.setdefault(p, []).append(w)
    alpha = fast_alpha(fs)
    log_keep = math.log1p(-alpha)
    for plate, worlds in by_plate.items():
        sel = np.flatnonzero(inside & np.isin(pulses.world, worlds))
        if sel.size == 0:
            continue
        table = shape_table(plate, curve, fs, design, resonant, modes_per_octave, tail_s)
        used = np.unique(pulses.shape[sel])
        rows = np.zeros((len(pulses.shapes), 4))
        rows[used] = table.lookup([pulses.shapes[i] for i in used])
        s_e, y_pk, n_pk, q = rows[pulses.shape[sel]].T
        world = pulses.world[sel]
        s = onset[sel]
        c = (forced_gain(pulses.mic_distance_m[sel], plate) * pulses.amplitude[sel][:, None]) ** 2  # (P, 2)
        # Energy mean: closed form per pulse; responses cut by the window end use the partial sums.
        to_end = n_samples - s
        cut = np.flatnonzero(to_end < table.response_samples)
        s_e, q_e = s_e.copy(), q.copy()
        for i in np.unique(pulses.shape[sel][cut]):
            at = cut[pulses.shape[sel][cut] == i]
            s_e[at], q_e[at] = table.partial(pulses.shapes[i], to_end[at])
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
    return mean_sq / n_samples, max_sq


def _scatter(values: np.ndarray, row: np.ndarray, col: np.ndarray, shape: tuple[int, int], fill: float) -> np.ndarray:
    out = np.full(shape + values.shape[1:], fill, dtype=np.float64)
    out[row, col] = values
    return out
