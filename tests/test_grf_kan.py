"""KAN layer: batched Cox-de Boor bases vs a direct scalar recursion and SciPy, layer output vs per-edge sums."""

import numpy as np
import pytest
import torch
from scipy.interpolate import BSpline

from quietwalk_warp.grf.kan import KAN, KANLayer, bspline_bases, uniform_cubic_bases, uniform_knots


def _cox_de_boor(i: int, k: int, t: np.ndarray, x: float) -> float:
    """B_{i,k}(x) by the textbook recursion (half-open support [t_i, t_{i+k+1}))."""
    if k == 0:
        return 1.0 if t[i] <= x < t[i + 1] else 0.0
    left = (x - t[i]) / (t[i + k] - t[i]) * _cox_de_boor(i, k - 1, t, x)
    right = (t[i + k + 1] - x) / (t[i + k + 1] - t[i + 1]) * _cox_de_boor(i + 1, k - 1, t, x)
    return left + right


@pytest.mark.parametrize("grid_size,order", [(5, 3), (8, 2), (3, 1)])
def test_bases_match_direct_recursion_and_scipy(grid_size, order):
    knots = uniform_knots(grid_size, order, (-2.0, 2.0))
    x = torch.linspace(-3.9, 3.9, 157, dtype=torch.float64)  # inside the grid and in the extended knot region
    got = bspline_bases(x, knots, order).numpy()
    assert got.shape == (157, grid_size + order)
    t = knots.numpy()
    expected = np.array([[_cox_de_boor(j, order, t, xi) for j in range(grid_size + order)] for xi in x.tolist()])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    for j in range(grid_size + order):
        ref = BSpline.basis_element(t[j : j + order + 2], extrapolate=False)(x.numpy())
        np.testing.assert_allclose(got[:, j], np.nan_to_num(ref), rtol=0, atol=1e-12)


@pytest.mark.parametrize("grid_size, grid_range", [(5, (-2.0, 2.0)), (8, (-1.0, 3.0))])
def test_closed_form_cubic_equals_recursion_with_derivatives(grid_size, grid_range):
    """The layer's fast path (closed-form cardinal cubic) equals Cox-de Boor on the uniform knots, values and first
    and second derivatives (the PINN differentiates twice), also outside the grid and at the knots themselves."""
    lo, hi = grid_range
    h = (hi - lo) / grid_size
    knots = uniform_knots(grid_size, 3, grid_range)
    x = torch.cat([torch.linspace(lo - 5 * h, hi + 5 * h, 4001, dtype=torch.float64), knots]).requires_grad_()
    fast = uniform_cubic_bases(x, lo, h, grid_size + 3)
    ref = bspline_bases(x, knots, 3)
    torch.testing.assert_close(fast, ref, rtol=0, atol=1e-12)
    w = torch.randn(grid_size + 3, dtype=torch.float64)
    (d_fast,) = torch.autograd.grad((fast @ w).sum(), x, create_graph=True)
    (d_ref,) = torch.autograd.grad((ref @ w).sum(), x, create_graph=True)
    interior = torch.ones_like(x, dtype=torch.bool)
    interior[-knots.numel():] = False  # the recursion's derivative is one-sided at a knot; compare elsewhere
    torch.testing.assert_close(d_fast[interior], d_ref[interior], rtol=0, atol=1e-9)
    (dd_fast,) = torch.autograd.grad(d_fast.sum(), x)
    (dd_ref,) = torch.autograd.grad(d_ref.sum(), x)
    torch.testing.assert_close(dd_fast[interior], dd_ref[interior], rtol=0, atol=1e-7)


def test_partition_of_unity_inside_grid():
    knots = uniform_knots(5, 3, (-2.0, 2.0))
    x = torch.linspace(-2.0, 1.999, 101, dtype=torch.float64)
    np.testing.assert_allclose(bspline_bases(x, knots, 3).sum(-1).numpy(), 1.0, atol=1e-12)


def test_layer_equals_per_edge_sum():
    torch.manual_seed(0)
    layer = KANLayer(4, 3, grid_size=5, spline_order=3, grid_range=(-2.0, 2.0)).double()
    with torch.no_grad():
        layer.spline_weight.normal_()
    x = torch.randn(7, 4, dtype=torch.float64) * 1.5
    t = uniform_knots(5, 3, (-2.0, 2.0)).numpy()  # exact knots (the float32 buffer is rounded)
    expected = np.zeros((7, 3))
    for b in range(7):
        for o in range(3):
            for i in range(4):
                xi = float(x[b, i])
                silu = xi / (1.0 + np.exp(-xi))
                spline = sum(float(layer.spline_weight[o, i, j]) * _cox_de_boor(j, 3, t, xi) for j in range(8))
                expected[b, o] += float(layer.base_weight[o, i]) * silu + spline
    np.testing.assert_allclose(layer(x).detach().numpy(), expected, rtol=1e-10, atol=1e-12)
    # leading batch dims are kept
    assert layer(x.reshape(7, 1, 4)).shape == (7, 1, 3)


def test_kan_derivatives_forward_and_reverse_mode_agree_with_finite_differences():
    torch.manual_seed(1)
    net = KAN((3, 8, 2)).double()
    x = torch.randn(5, 3, dtype=torch.float64)
    v = torch.randn(5, 3, dtype=torch.float64)
    _, jvp = torch.func.jvp(net, (x,), (v,))
    h = 1e-6
    fd = (net(x + h * v) - net(x - h * v)) / (2 * h)
    np.testing.assert_allclose(jvp.detach().numpy(), fd.detach().numpy(), rtol=1e-6, atol=1e-8)
    xr = x.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(net(xr)[:, 0].sum(), xr)
    np.testing.assert_allclose((g * v).sum(-1).numpy(), fd[:, 0].detach().numpy(), rtol=1e-6, atol=1e-8)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="grid_size"):
        KANLayer(2, 2, grid_size=0)
    with pytest.raises(ValueError, match="grid_range"):
        KANLayer(2, 2, grid_range=(1.0, -1.0))
    with pytest.raises(ValueError, match="last dim"):
        KANLayer(2, 2)(torch.zeros(3, 5))
