"""Kolmogorov-Arnold network layers: learnable cubic B-splines on a uniform grid plus a SiLU base path.

Each edge (input i -> output o) carries phi_oi(x) = w_base[o, i] * silu(x) + sum_j c[o, i, j] * B_j(x), where B_j
are the ``grid_size + spline_order`` B-spline bases of order ``spline_order`` on a uniform knot vector over
``grid_range`` (extended by ``spline_order`` knots on each side, as efficient-kan does). Output o is the sum of its
edges. Evaluation is batched: all bases of all inputs are computed at once by the Cox-de Boor recursion as a
(B, in, G + k) tensor, then one matmul with the (in * (G + k), out) coefficient matrix.

Inside ``grid_range`` the bases sum to one; they fall smoothly (C^{k-1}) to zero within ``k`` knot spacings
outside it, beyond which only the SiLU path remains. :class:`KAN` therefore LayerNorms every hidden activation,
and expects its inputs already standardised (its optional ``input_shift``/``input_scale`` buffers do that).
All operations support reverse- and forward-mode autograd (``torch.func.jvp``), and double backward.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import nn


def uniform_knots(grid_size: int, spline_order: int, grid_range: tuple[float, float]) -> torch.Tensor:
    """Uniform knot vector, shape (grid_size + 2 * spline_order + 1,), float64."""
    lo, hi = grid_range
    h = (hi - lo) / grid_size
    return lo + h * torch.arange(-spline_order, grid_size + spline_order + 1, dtype=torch.float64)


def bspline_bases(x: torch.Tensor, knots: torch.Tensor, spline_order: int) -> torch.Tensor:
    """All B-spline bases of order ``spline_order`` at ``x`` by the Cox-de Boor recursion.

    Args:
        x: any shape (...), the evaluation points.
        knots: shape (K,), non-decreasing, same dtype/device as ``x``.
        spline_order: polynomial degree k (3 = cubic).

    Returns:
        Shape (..., K - 1 - k): B_j(x) for j = 0 .. K - k - 2.
    """
    x = x.unsqueeze(-1)
    bases = ((x >= knots[:-1]) & (x < knots[1:])).to(x.dtype)
    for k in range(1, spline_order + 1):
        left = (x - knots[: -(k + 1)]) / (knots[k:-1] - knots[: -(k + 1)]) * bases[..., :-1]
        right = (knots[k + 1 :] - x) / (knots[k + 1 :] - knots[1:-k]) * bases[..., 1:]
        bases = left + right
    return bases


def uniform_cubic_bases(x: torch.Tensor, lo: float, h: float, num_bases: int,
                        basis_index: torch.Tensor | None = None) -> torch.Tensor:
    """The cubic B-spline bases on the uniform knots ``lo + h * (j - 3)``, j = 0 .. num_bases + 3, in closed form.

    On uniform knots every basis is a translate of the cardinal cubic B-spline: with s = |u - j - 2| and u the
    position in knot spacings, B_j = ((2 - s)_+^3 - 4 (1 - s)_+^3) / 6. Equal to :func:`bspline_bases` on
    :func:`uniform_knots` (``spline_order=3``), in a few elementwise ops instead of the recursion's dozens (the
    GRF predictor's hot path); C^2, so forward-mode and double backward work as before.

    Args:
        basis_index: optional cached ``arange(num_bases)`` in ``x``'s dtype and device (saves a kernel per call).

    Returns:
        Shape (..., num_bases).
    """
    j = basis_index if basis_index is not None else torch.arange(num_bases, dtype=x.dtype, device=x.device)
    t = (x.unsqueeze(-1) - lo) / h + 1.0 - j  # u - j - 2 with u = (x - (lo - 3h)) / h
    s = torch.where(t >= 0.0, t, -t)  # |t| with a one-sided derivative at 0 (abs' zero subgradient there would
    # zero the second derivative at the knots)
    a = (2.0 - s).clamp_min(0.0)
    b = (1.0 - s).clamp_min(0.0)
    return (a * a * a - 4.0 * (b * b * b)) * (1.0 / 6.0)


def uniform_cubic_bases_and_slopes(x: torch.Tensor, lo: float, h: float, num_bases: int,
                                   basis_index: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`uniform_cubic_bases` and their derivatives dB_j/dx, each (..., num_bases), in closed form (no
    autograd): dB/ds = -(2 - s)_+^2 / 2 + 2 (1 - s)_+^2 and ds/dx = sign(t) / h (dB/ds is 0 at s = 0, so sign(0) = 0
    is exact; written with abs/sign, not a ``where`` on the sign, which Triton 3 failed to compile when fused)."""
    j = basis_index if basis_index is not None else torch.arange(num_bases, dtype=x.dtype, device=x.device)
    t = x.unsqueeze(-1) * (1.0 / h) - (j + (lo / h - 1.0))  # (x - lo) / h + 1 - j, in as few kernels as it takes
    s = t.abs()
    a = (2.0 - s).clamp_min(0.0)
    b = (1.0 - s).clamp_min(0.0)
    a2, b2 = a * a, b * b
    bases = torch.addcmul(a2 * a, b2, b, value=-4.0) * (1.0 / 6.0)
    return bases, torch.sign(t) * torch.add(b2, a2, alpha=-0.25) * (2.0 / h)


def _silu_and_slope(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """silu(x) = x sigmoid(x) and its derivative sigmoid(x) (1 + x (1 - sigmoid(x)))."""
    sig = torch.sigmoid(x)
    silu = x * sig
    return silu, torch.addcmul(sig + silu, silu, sig, value=-1.0)  # = sig + silu (1 - sig)


class KANLayer(nn.Module):
    """One KAN layer: ``in_features`` -> ``out_features`` through learnable per-edge functions.

    Args:
        in_features: input width.
        out_features: output width.
        grid_size: number of grid intervals G over ``grid_range``.
        spline_order: B-spline degree k (3 = cubic).
        grid_range: (lo, hi) of the grid in input units; inputs should mostly lie inside.
        spline_init_scale: standard deviation of the initial spline coefficients.
        base_init: "kaiming" (default) or "zero" for the SiLU path weights.
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        *,
        grid_size: int = 5,
        spline_order: int = 3,
        grid_range: tuple[float, float] = (-2.0, 2.0),
        spline_init_scale: float = 0.1,
        base_init: str = "kaiming",
    ):
        super().__init__()
        if in_features < 1 or out_features < 1:
            raise ValueError(f"KANLayer: in_features and out_features must be >= 1, got {in_features}, {out_features}")
        if grid_size < 1:
            raise ValueError(f"KANLayer: grid_size must be >= 1, got {grid_size}")
        if spline_order < 0:
            raise ValueError(f"KANLayer: spline_order must be >= 0, got {spline_order}")
        if not grid_range[1] > grid_range[0]:
            raise ValueError(f"KANLayer: grid_range must be (lo, hi) with hi > lo, got {grid_range}")
        if base_init not in ("kaiming", "zero"):
            raise ValueError(f"KANLayer: base_init must be 'kaiming' or 'zero', got {base_init!r}")
        self.in_features = in_features
        self.out_features = out_features
        self.grid_size = grid_size
        self.spline_order = spline_order
        self.grid_range = (float(grid_range[0]), float(grid_range[1]))
        self.num_bases = grid_size + spline_order
        self.register_buffer("knots", uniform_knots(grid_size, spline_order, self.grid_range).float())
        self.register_buffer("basis_index", torch.arange(self.num_bases, dtype=torch.float32), persistent=False)
        self.base_weight = nn.Parameter(torch.empty(out_features, in_features))
        self.spline_weight = nn.Parameter(torch.empty(out_features, in_features, self.num_bases))
        if base_init == "kaiming":
            nn.init.kaiming_uniform_(self.base_weight, a=5**0.5)
        else:
            nn.init.zeros_(self.base_weight)
        nn.init.normal_(self.spline_weight, std=spline_init_scale / (in_features**0.5))

    def bases(self, x: torch.Tensor) -> torch.Tensor:
        """B-spline bases of each input, shape (..., in_features, grid_size + spline_order) (cubic: closed form)."""
        if self.spline_order == 3:
            lo, hi = self.grid_range
            j = self.basis_index if self.basis_index.dtype == x.dtype else None
            return uniform_cubic_bases(x, lo, (hi - lo) / self.grid_size, self.num_bases, j)
        return bspline_bases(x, self.knots.to(x.dtype), self.spline_order)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Map (..., in_features) -> (..., out_features)."""
        if x.shape[-1] != self.in_features:
            raise ValueError(f"KANLayer: expected last dim {self.in_features}, got {tuple(x.shape)}")
        lead = x.shape[:-1]
        x2 = x.reshape(-1, self.in_features)
        base = nn.functional.linear(nn.functional.silu(x2), self.base_weight)
        spline = self.bases(x2).reshape(x2.shape[0], -1) @ self.spline_weight.reshape(self.out_features, -1).t()
        return (base + spline).reshape(*lead, self.out_features)

    def forward_with_slopes(self, x: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """(B, in) -> output (B, out) and what :meth:`tangent` and :meth:`adjoint` use (cubic splines only): the local
        slopes [silu'(x), dB_j/dx] (B, in, nb + 1) and the matching edge weights [w_base, c] (out, in * (nb + 1))."""
        if self.spline_order != 3:
            raise ValueError("KANLayer.forward_with_slopes: closed-form slopes need spline_order=3")
        lo, hi = self.grid_range
        j = self.basis_index if self.basis_index.dtype == x.dtype else None
        bases, bases_slope = uniform_cubic_bases_and_slopes(x, lo, (hi - lo) / self.grid_size, self.num_bases, j)
        silu, silu_slope = _silu_and_slope(x)
        y = torch.addmm(nn.functional.linear(silu, self.base_weight), bases.reshape(x.shape[0], -1),
                        self._spline_matrix().t())  # fmt: skip
        # the SiLU path as one more "basis": slopes (B, in, nb + 1) against weights (out, in * (nb + 1))
        slopes = torch.cat([silu_slope.unsqueeze(-1), bases_slope], dim=-1)
        weights = torch.cat([self.base_weight.unsqueeze(-1), self.spline_weight], dim=-1).reshape(self.out_features, -1)
        return y, (slopes, weights)

    def tangent(self, slopes: tuple[torch.Tensor, torch.Tensor], x_dot: torch.Tensor) -> torch.Tensor:
        """Forward-mode derivative: d(output) (B, out) along an input direction ``x_dot`` (B, in)."""
        local, weights = slopes
        return (local * x_dot.unsqueeze(-1)).reshape(x_dot.shape[0], -1) @ weights.t()

    def adjoint(self, slopes: tuple[torch.Tensor, torch.Tensor], y_bar: torch.Tensor) -> torch.Tensor:
        """Reverse-mode derivative: y_bar^T d(output)/d(input), (B, in), for output weights ``y_bar`` (B, out)."""
        local, weights = slopes
        return ((y_bar @ weights).reshape(local.shape) * local).sum(-1)

    def _spline_matrix(self) -> torch.Tensor:
        return self.spline_weight.reshape(self.out_features, -1)

    def extra_repr(self) -> str:
        return (
            f"in_features={self.in_features}, out_features={self.out_features}, grid_size={self.grid_size}, "
            f"spline_order={self.spline_order}, grid_range={self.grid_range}"
        )


class KAN(nn.Module):
    """A stack of :class:`KANLayer` with LayerNorm (no affine) before every layer but the first.

    Inputs are standardised first by ``(x - input_shift) / input_scale`` (buffers, identity by default; set them
    from training-data statistics with :meth:`set_input_stats`) so they land inside the grid.

    Args:
        widths: layer widths, input first, e.g. (29, 64, 435).
        final_init_scale: multiplies the last layer's initial weights (small => near-zero initial output).
        **layer_kwargs: passed to every :class:`KANLayer` (grid_size, spline_order, grid_range, ...).
    """

    def __init__(self, widths: Sequence[int], *, final_init_scale: float = 1.0, **layer_kwargs):
        super().__init__()
        widths = tuple(int(w) for w in widths)
        if len(widths) < 2:
            raise ValueError(f"KAN: widths needs at least (in, out), got {widths}")
        self.widths = widths
        self.layers = nn.ModuleList(KANLayer(a, b, **layer_kwargs) for a, b in itertools.pairwise(widths))
        self.norms = nn.ModuleList(nn.LayerNorm(w, elementwise_affine=False) for w in widths[1:-1])
        with torch.no_grad():
            self.layers[-1].base_weight.mul_(final_init_scale)
            self.layers[-1].spline_weight.mul_(final_init_scale)
        self.register_buffer("input_shift", torch.zeros(widths[0]))
        self.register_buffer("input_scale", torch.ones(widths[0]))

    def set_input_stats(self, mean: torch.Tensor, std: torch.Tensor, min_std: float = 1e-3) -> None:
        """Standardise inputs by these statistics (shape (in,) each); ``std`` is floored at ``min_std``."""
        if mean.shape != (self.widths[0],) or std.shape != (self.widths[0],):
            raise ValueError(f"KAN.set_input_stats: expected shapes ({self.widths[0]},), got {mean.shape}, {std.shape}")
        self.input_shift.copy_(mean)
        self.input_scale.copy_(std.clamp_min(min_std))

    def forward_and_tape(self, x: torch.Tensor) -> tuple[torch.Tensor, list]:
        """The forward pass (B, widths[0]) -> (B, widths[-1]) keeping what :meth:`tangent` and :meth:`adjoint` need
        (the layers' local slopes, the LayerNorms' outputs and scales): closed-form derivatives without autograd,
        for inference (cubic splines only; no parameter gradients flow through the tape's derivatives)."""
        h = (x - self.input_shift) / self.input_scale
        tape = []
        for i, layer in enumerate(self.layers):
            norm = None
            if i > 0:  # one kernel for the normalised output and 1 / sigma (B, 1)
                h, _, inv_std = torch.native_layer_norm(h, [h.shape[-1]], None, None, self.norms[i - 1].eps)
                norm = (h, inv_std)
            h, slopes = layer.forward_with_slopes(h)
            tape.append((norm, slopes))
        return h, tape

    def tangent(self, tape: list, x_dot: torch.Tensor) -> torch.Tensor:
        """d(output) (B, widths[-1]) along the input direction ``x_dot`` (B, widths[0]) (forward mode)."""
        h_dot = x_dot / self.input_scale
        for layer, (norm, slopes) in zip(self.layers, tape, strict=True):
            if norm is not None:
                h_dot = _layer_norm_derivative(norm, h_dot)
            h_dot = layer.tangent(slopes, h_dot)
        return h_dot

    def adjoint(self, tape: list, y_bar: torch.Tensor) -> torch.Tensor:
        """y_bar^T d(output)/d(input) (B, widths[0]) for output weights ``y_bar`` (B, widths[-1]) (reverse mode)."""
        h_bar = y_bar
        for layer, (norm, slopes) in zip(reversed(self.layers), reversed(tape), strict=True):
            h_bar = layer.adjoint(slopes, h_bar)
            if norm is not None:
                h_bar = _layer_norm_derivative(norm, h_bar)  # the LayerNorm's Jacobian is symmetric
        return h_bar / self.input_scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Map (..., widths[0]) -> (..., widths[-1])."""
        h = (x - self.input_shift) / self.input_scale
        for i, layer in enumerate(self.layers):
            if i > 0:
                h = self.norms[i - 1](h)
            h = layer(h)
        return h


def _layer_norm_derivative(norm: tuple[torch.Tensor, torch.Tensor], v: torch.Tensor) -> torch.Tensor:
    """The Jacobian of a LayerNorm without affine at its output n with 1/sigma ``inv_std`` applied to v (B, d):
    (v - mean(v) - n mean(n v)) / sigma; the matrix is symmetric, so this serves forward and reverse mode."""
    n, inv_std = norm
    return torch.addcmul(v - v.mean(-1, keepdim=True), n, (n * v).mean(-1, keepdim=True), value=-1.0) * inv_std
