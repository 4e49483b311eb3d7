"""Loaded collisions that do not bottom out, by superposition: one solve per contact and loading rise serves every
touchdown speed and load.

On a covering that can bottom out, a touchdown's collision is driven by its body-weight loading
(``contact.ContactShape.with_load``): the shape depends on the striking speed v, the load L and its rise t_r, each on
its grid, so varied landings need one shape each (~4 ms to solve, plus two ~0.1 s FFT tables per shape in ``tables``).
While the contact's compression stays below the covering's travel u_b, the model is linear in (v, L): the state is
v x_v(t) + L x_L(t), x_v the free response to unit speed, x_L the response from rest to a unit load ramped in over
t_r, and the shape per unit speed is

    r(t) = r_v(t) + lambda r_L(t),   lambda = L / v [N per m/s],

r the floor force less the loading input, cut where the floor force v f_v + L f_L first reaches zero (the foot
leaves: ``contact._solve`` stops there too). ``LoadBasis`` holds r, f and the compression u on the same fine grid as
``contact._solve`` (8x the audio rate, midpoints; the ramp ends at the first midpoint at or after t_r), so
``superposed`` returns ``_solve``'s samples up to rounding and the residual tail below 1e-4 of the peak that
``_solve`` drops; a shape that would bottom out returns None (``_solve`` handles it).

The shape is then a function of lambda alone, and the level tables of ``tables`` vary slowly and smoothly along it
(< 0.03 dB per 2 % step of lambda for the presets): ``LoadNode`` is the shape at lambda = 1.02^j, the ratio grid that
the 2 % speed and load grids make (``lambda_index``), and ``tables`` interpolates a shape's entries between the nodes
at every ``NODE_STEP``-th j instead of building a table per shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .contact import _MAX_DURATION_S, _OVERSAMPLE, SPEED_RATIO, ContactShape

__all__ = ["NODE_STEP", "LoadBasis", "LoadNode", "lambda_index", "load_basis", "node_family", "superposed"]

NODE_STEP = 10
"""Interpolation nodes of a family sit at every 10th point of the 2 % lambda grid (x1.22 apart)."""
_QUIET = 1e-4
"""A staying foot's residual is cut once it stays below this fraction of its peak (as ``contact._solve``)."""
_BLOCK = 8192
"""``contact._solve``'s block of fine samples."""
_FIRST_CHUNK = 8192
"""Fine samples searched first for the foot leaving (most light collisions leave within a few ms)."""


@dataclass(frozen=True)
class LoadBasis:
    """Fine-grid responses (n,) of one loaded contact: per unit speed [m/s] (``_v``) and per unit load [N] (``_l``)."""

    r_v: np.ndarray
    """Floor force [N per m/s] (no loading input to subtract)."""
    r_l: np.ndarray
    """Floor force less the loading input [N per N]."""
    f_l: np.ndarray
    """Floor force [N per N] (the speed part's is ``r_v``)."""
    u_v: np.ndarray
    """Contact compression [m per m/s]."""
    u_l: np.ndarray
    """Contact compression [m per N]."""
    switch: int
    """Fine index of the last ramp sample (the first midpoint at or after the rise time)."""


def node_family(shape: ContactShape) -> ContactShape:
    """The unloaded, unit-speed shape that keys ``shape``'s basis (every field but speed and load)."""
    return replace(shape, speed_mps=1.0, load_n=0.0, load_rise_s=0.0)


def lambda_index(shape: ContactShape) -> int:
    """j with load / speed = 1.02^j: both sit on the same 2 % log grid (``contact.speed_grid``), so j is whole."""
    return int(round(math.log(shape.load_n / shape.speed_mps) / math.log(SPEED_RATIO)))


def _modal(a: np.ndarray, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(len(t), n) states of x' = a x from x0 at times ``t`` [s] on a uniform grid, solved modally (as
    ``contact._solve``); the modes' exponentials over one block serve every block (rescaled at its start)."""
    lam, vec = np.linalg.eig(a)
    coef = np.linalg.solve(vec, x0.astype(complex))
    out = np.empty((t.shape[0], a.shape[0]))
    block = 8192
    steps = np.exp(np.outer(t[:block] - t[0], lam))
    for start in range(0, t.shape[0], block):
        n = min(block, t.shape[0] - start)
        out[start : start + n] = np.real((steps[:n] * (coef * np.exp(lam * t[start]))) @ vec.T)
    return out


@lru_cache(maxsize=16)
def load_basis(family: ContactShape, rise_s: float, fs: float) -> LoadBasis:
    """The basis of ``family`` (``node_family``) with a loading rise of ``rise_s`` [s] at audio rate ``fs`` [Hz]."""
    a, cf, x0 = family._system(load=0.0, const=True)
    n0 = a.shape[0] - 1  # the constant state is inert without an offset or a load
    a, cf, x0 = a[:n0, :n0], cf[:n0], x0[:n0]
    ic = 3 if family.tip_mass_kg > 0.0 else 1
    h = 1.0 / (fs * _OVERSAMPLE)
    n_max = int(_MAX_DURATION_S / h)
    switch = max(1, int(np.searchsorted((0.5 + np.arange(n_max)) * h, rise_s, side="left")))
    # _solve runs whole blocks from the switch on, past its 0.25 s limit: a staying foot's shape ends where they do
    t = (0.5 + np.arange(switch + 1 + -(-(n_max - switch - 1) // _BLOCK) * _BLOCK)) * h
    x_v = _modal(a, x0, t)
    e = np.zeros(n0)
    e[0] = 1.0 / family.mass_kg  # a unit force on the foot mass (behind the heel post)
    p1 = np.linalg.solve(a, -e / rise_s)  # ramp: x = p0 + p1 t + free, p1 = -A^-1 b, p0 = A^-1 p1
    p0 = np.linalg.solve(a, p1)
    ramp = t[: switch + 1]
    x_l = np.empty_like(x_v)
    x_l[: switch + 1] = _modal(a, -p0, ramp) + p0 + np.outer(ramp, p1)
    x_ss = np.linalg.solve(a, -e)  # the plateau's static state under the unit load
    x_l[switch + 1 :] = _modal(a, x_l[switch] - x_ss, t[switch + 1 :] - t[switch]) + x_ss
    f_l = x_l @ cf
    r_l = f_l - np.where(np.arange(t.shape[0]) <= switch, t / rise_s, 1.0)
    arrays = (x_v @ cf, r_l, f_l, x_v[:, ic].copy(), x_l[:, ic].copy())
    for arr in arrays:
        arr.setflags(write=False)
    return LoadBasis(*arrays, switch=switch)


def _leaves(basis: LoadBasis, lam: float) -> int:
    """First fine index >= 1 where the floor force r_v + lam f_l (per unit speed) is <= 0; -1 if the foot stays."""
    n = basis.r_v.shape[0]
    edges = (0, _FIRST_CHUNK, 4 * _FIRST_CHUNK, n)
    for lo, hi in zip(edges[:-1], edges[1:]):
        hit = np.flatnonzero(basis.r_v[lo:hi] + lam * basis.f_l[lo:hi] <= 0.0)
        hit = hit[hit + lo >= 1]
        if hit.size:
            return int(hit[0]) + lo
    return -1


def _fine(basis: LoadBasis, lam: float, stop: int) -> np.ndarray:
    """The fine residual per unit speed, cut where the foot leaves (``stop`` >= 0) or where it has died out."""
    if stop >= 0:
        return basis.r_v[:stop] + lam * basis.r_l[:stop]
    r = basis.r_v + lam * basis.r_l
    # as _solve: it stops in the first whole block of the plateau that sets no new peak and stays below 1e-4 of it
    # (keeping all but that block's last sample)
    head = basis.switch + 1
    blocks = r[head:].reshape(-1, _BLOCK)
    peak = np.maximum.accumulate(np.concatenate([[r[:head].max()], blocks.max(axis=1)]))
    quiet = np.flatnonzero((blocks.max(axis=1) <= peak[:-1]) & (np.abs(blocks).max(axis=1) < _QUIET * peak[:-1]))
    return r[: head + int(quiet[0]) * _BLOCK + _BLOCK - 1] if quiet.size else r


def _to_samples(fine: np.ndarray) -> np.ndarray:
    fine = np.concatenate([fine, np.zeros((-fine.shape[0]) % _OVERSAMPLE)])
    samples = fine.reshape(-1, _OVERSAMPLE).mean(axis=1)
    samples.setflags(write=False)
    return samples


@lru_cache(maxsize=4096)
def superposed(shape: ContactShape, fs: float) -> np.ndarray | None:
    """(n,) ``shape``'s samples [N per m/s] (as ``ContactShape.samples``) by superposition, or None where the loaded
    contact bottoms out (or carries no load)."""
    if not (shape.load_n > 0.0 and math.isfinite(shape.bottom_compression_m)):
        return None
    basis = load_basis(node_family(shape), float(shape.load_rise_s), float(fs))
    v, load = shape.speed_mps, shape.load_n
    lam = load / v
    stop = _leaves(basis, lam)
    end = stop if stop >= 0 else basis.u_v.shape[0]
    # the compression on the fine grid, as _solve checks it (it is linear in v and L while the covering holds)
    if end and float(np.max(v * basis.u_v[:end] + load * basis.u_l[:end])) > shape.bottom_compression_m:
        return None
    return _to_samples(_fine(basis, lam, stop))


@dataclass(frozen=True)
class LoadNode:
    """The non-bottoming loaded collision of ``family`` per unit speed at lambda = load / speed = 1.02^j [N per m/s]
    (an interpolation node of ``tables``): any (v, L) with that ratio whose covering holds has these samples."""

    family: ContactShape
    rise_s: float
    j: int

    @property
    def lam(self) -> float:
        return SPEED_RATIO**self.j

    def samples(self, fs: float) -> np.ndarray:
        """(n,) floor force less the loading input [N per m/s] at ``fs`` [Hz] (read-only)."""
        return _node_samples(self, float(fs))


@lru_cache(maxsize=512)
def _node_samples(node: LoadNode, fs: float) -> np.ndarray:
    basis = load_basis(node.family, node.rise_s, fs)
    return _to_samples(_fine(basis, node.lam, _leaves(basis, node.lam)))
