"""DLS GRF projection: Warp kernels vs NumPy reference, hand-written adjoint vs finite differences, input errors."""

import numpy as np
import pytest
import torch
import warp as wp
from quietwalk_warp.kernels.dls import dls_project, dls_project_reference, dls_project_torch
from conftest import DEVICES

MODES = [{}, {"clamp": False}, {"smooth_beta": 0.05}]


def _random_leg_jacobian(gen, batch, n=29, dtype=torch.float64, block=True):
    """J like the G1's: each row on its own leg's 6 columns (block) or dense (general J Jᵀ)."""
    J = torch.randn(batch, 2, n, generator=gen, dtype=dtype) * 0.3
    if block:
        J[:, 0, 6:] = 0.0
        J[:, 1, :6] = 0.0
        J[:, 1, 12:] = 0.0
    return J


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("options", MODES, ids=["relu", "raw", "softplus"])
def test_matches_reference_dense(device, dtype, options):
    gen = torch.Generator().manual_seed(1)
    J = _random_leg_jacobian(gen, 257, block=False).to(dtype)
    tau = (torch.randn(257, 29, generator=gen, dtype=torch.float64) * 20.0).to(dtype)
    expected = dls_project_reference(J, tau, 0.05, **options)
    got = dls_project(J.to(device), tau.to(device), 0.05, **options)
    assert got.shape == (257, 2) and got.dtype == dtype and got.device == torch.device(device)
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got.cpu().numpy(), expected, rtol=tol, atol=tol * scale)
    np.testing.assert_allclose(dls_project_torch(J, tau, 0.05, **options).numpy(), expected, rtol=tol, atol=tol * scale)


def test_general_2x2_not_diagonal():
    """Dense rows give a non-diagonal J Jᵀ: the result must differ from the diagonal shortcut and match the solve."""
    gen = torch.Generator().manual_seed(2)
    J = _random_leg_jacobian(gen, 64, block=False)
    tau = torch.randn(64, 29, generator=gen, dtype=torch.float64) * 20.0
    offdiag = (J[:, 0] * J[:, 1]).sum(-1)
    assert offdiag.abs().min() > 1e-3
    got = dls_project(J, tau, 0.1, clamp=False)
    np.testing.assert_allclose(got.numpy(), dls_project_reference(J, tau, 0.1, clamp=False), rtol=1e-11, atol=1e-11)
    diagonal_shortcut = torch.einsum("bin,bn->bi", J, tau) / ((J * J).sum(-1) + 0.01)
    assert (got - diagonal_shortcut).abs().max() > 1e-2


@pytest.mark.parametrize("device", DEVICES)
def test_block_jacobian_equals_per_leg_formula(device):
    gen = torch.Generator().manual_seed(3)
    J = _random_leg_jacobian(gen, 128)
    tau = torch.randn(128, 29, generator=gen, dtype=torch.float64) * 20.0
    got = dls_project(J.to(device), tau.to(device), 0.07, clamp=False).cpu()
    per_leg = torch.einsum("bin,bn->bi", J, tau) / ((J * J).sum(-1) + 0.07**2)
    np.testing.assert_allclose(got.numpy(), per_leg.numpy(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_near_singular(device, dtype):
    """Straight legs: rows nearly parallel, or one row nearly zero. λ = 0.1 × median row norm keeps it solvable."""
    gen = torch.Generator().manual_seed(4)
    B = 200
    base = torch.randn(B, 29, generator=gen, dtype=torch.float64) * 0.3
    parallel = torch.stack((base, base + 1e-7 * torch.randn(B, 29, generator=gen, dtype=torch.float64)), dim=1)
    tiny = torch.stack((base, 1e-6 * torch.randn(B, 29, generator=gen, dtype=torch.float64)), dim=1)
    exactly_parallel = torch.stack((base, 2.0 * base), dim=1)
    J = torch.cat((parallel, tiny, exactly_parallel))
    tau = torch.randn(3 * B, 29, generator=gen, dtype=torch.float64) * 20.0
    lam = 0.1 * float(J.norm(dim=-1).median())
    expected = dls_project_reference(J, tau, lam, clamp=False)
    got = dls_project(J.to(device, dtype), tau.to(device, dtype), lam, clamp=False).cpu().double().numpy()
    assert np.isfinite(got).all()
    # cond(J Jᵀ + λ²I) <= (σ_max² + λ²)/λ² ~ 2e3 here: float32 loses ~3 of its 7 digits
    tol = 2e-3 if dtype == torch.float32 else 1e-9
    np.testing.assert_allclose(got, expected, rtol=tol, atol=tol * np.abs(expected).max())


@pytest.mark.parametrize("device", DEVICES)
def test_negative_forces_clamped_to_zero(device):
    gen = torch.Generator().manual_seed(5)
    J = _random_leg_jacobian(gen, 100)
    tau = torch.randn(100, 29, generator=gen, dtype=torch.float64) * 20.0
    raw = dls_project(J.to(device), tau.to(device), 0.05, clamp=False).cpu()
    assert (raw < 0).any() and (raw > 0).any()
    clamped = dls_project(J.to(device), tau.to(device), 0.05).cpu()
    assert torch.equal(clamped[raw <= 0], torch.zeros_like(clamped[raw <= 0]))
    assert torch.equal(clamped[raw > 0], raw[raw > 0])
    smooth = dls_project(J.to(device), tau.to(device), 0.05, smooth_beta=10.0).cpu()
    assert (smooth >= clamped * (1 - 1e-15)).all() and (smooth[raw > -1.0] > 0).all()
    assert (smooth - clamped).max() <= np.log(2.0) / 10.0 + 1e-12


@pytest.mark.parametrize("device", DEVICES)
def test_per_row_damping(device):
    gen = torch.Generator().manual_seed(6)
    J = _random_leg_jacobian(gen, 50, block=False)
    tau = torch.randn(50, 29, generator=gen, dtype=torch.float64)
    lam = torch.rand(50, generator=gen, dtype=torch.float64) + 0.01
    got = dls_project(J.to(device), tau.to(device), lam.to(device), clamp=False).cpu()
    np.testing.assert_allclose(got.numpy(), dls_project_reference(J, tau, lam, clamp=False), rtol=1e-10, atol=1e-12)
    scalar = dls_project(J.to(device), tau.to(device), torch.tensor(0.2, dtype=torch.float64, device=device)).cpu()
    np.testing.assert_allclose(scalar.numpy(), dls_project_reference(J, tau, 0.2), rtol=1e-10, atol=1e-12)


def _away_from_kink(J, tau, lam, margin=0.05):
    raw = dls_project_reference(J, tau, lam, clamp=False)
    keep = torch.from_numpy(np.abs(raw).min(axis=1) > margin)
    return J[keep].contiguous(), tau[keep].contiguous()


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("options", MODES, ids=["relu", "raw", "softplus"])
def test_gradcheck_float64(device, options):
    gen = torch.Generator().manual_seed(7)
    J, tau = _away_from_kink(
        _random_leg_jacobian(gen, 12, n=9, block=False), torch.randn(12, 9, generator=gen, dtype=torch.float64), 0.3
    )
    assert J.shape[0] >= 6
    J = J.to(device).requires_grad_()
    tau = tau.to(device).requires_grad_()
    lam = torch.tensor(0.3, dtype=torch.float64, device=device, requires_grad=True)
    assert torch.autograd.gradcheck(lambda J, t, damping: dls_project(J, t, damping, **options), (J, tau, lam), eps=1e-6, atol=1e-7)
    lam_rows = torch.rand(J.shape[0], dtype=torch.float64, generator=gen).add(0.1).to(device).requires_grad_()
    assert torch.autograd.gradcheck(
        lambda J, t, damping: dls_project(J, t, damping, **options), (J, tau, lam_rows), eps=1e-6, atol=1e-7
    )


@pytest.mark.parametrize("device", DEVICES)
def test_gradients_match_torch_autograd(device):
    """float32 G1-sized batch: Warp adjoint == autograd through the plain-torch closed form."""
    gen = torch.Generator().manual_seed(8)
    J0 = _random_leg_jacobian(gen, 300, dtype=torch.float32, block=False)
    tau0 = torch.randn(300, 29, generator=gen) * 20.0
    weights = torch.randn(300, 2, generator=gen)
    grads = []
    for fn in (dls_project, dls_project_torch):
        J, tau = J0.to(device).requires_grad_(), tau0.to(device).requires_grad_()
        (fn(J, tau, 0.1, smooth_beta=0.2) * weights.to(device)).sum().backward()
        grads.append((J.grad.cpu(), tau.grad.cpu()))
    for ours, ref in zip(grads[0], grads[1]):
        torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-4 * float(ref.abs().max()))


def test_gradient_only_for_requested_inputs():
    gen = torch.Generator().manual_seed(9)
    J = _random_leg_jacobian(gen, 10)
    tau = torch.randn(10, 29, generator=gen, dtype=torch.float64, requires_grad=True)
    dls_project(J, tau, 0.1, clamp=False).sum().backward()
    assert J.grad is None and tau.grad is not None
    with torch.no_grad():
        assert not dls_project(J, tau, 0.1).requires_grad


def test_out_buffer():
    gen = torch.Generator().manual_seed(11)
    J = _random_leg_jacobian(gen, 20, dtype=torch.float32)
    tau = torch.randn(20, 29, generator=gen)
    out = torch.full((20, 2), 5.0)
    assert dls_project(J, tau, 0.1, out=out) is out
    torch.testing.assert_close(out, dls_project(J, tau, 0.1), rtol=0, atol=0)
    with pytest.raises(ValueError, match="out: an output buffer cannot be used while gradients are needed"):
        dls_project(J, tau.requires_grad_(), 0.1, out=out)
    with pytest.raises(ValueError, match=r"out: expected shape \(20, 2\)"):
        dls_project(J, tau.detach(), 0.1, out=torch.zeros(2, 20))


def test_empty_batch():
    out = dls_project(torch.zeros(0, 2, 29), torch.zeros(0, 29), 0.1)
    assert out.shape == (0, 2)


@pytest.mark.gpu
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_cpu_equals_cuda(dtype):
    gen = torch.Generator().manual_seed(10)
    J = _random_leg_jacobian(gen, 1000, dtype=dtype, block=False).requires_grad_()
    tau = (torch.randn(1000, 29, generator=gen) * 20.0).to(dtype).requires_grad_()
    results = {}
    for device in ("cpu", "cuda:0"):
        Jd, taud = J.detach().to(device).requires_grad_(), tau.detach().to(device).requires_grad_()
        f = dls_project(Jd, taud, 0.1, smooth_beta=0.5)
        f.sum().backward()
        results[device] = [x.detach().cpu() for x in (f, Jd.grad, taud.grad)]
    rtol = 1e-5 if dtype == torch.float32 else 1e-12
    for cpu, cuda in zip(results["cpu"], results["cuda:0"]):
        torch.testing.assert_close(cuda, cpu, rtol=rtol, atol=rtol * float(cpu.abs().max()))


def test_input_errors():
    J, tau = torch.zeros(4, 2, 29), torch.zeros(4, 29)
    with pytest.raises(TypeError, match="J: expected a torch.Tensor"):
        dls_project(np.zeros((4, 2, 29)), tau, 0.1)
    with pytest.raises(ValueError, match=r"J: expected shape \(\*, 2, \*\), got \(4, 3, 29\)"):
        dls_project(torch.zeros(4, 3, 29), tau, 0.1)
    with pytest.raises(ValueError, match=r"J: expected shape"):
        dls_project(torch.zeros(2, 29), tau, 0.1)
    with pytest.raises(ValueError, match=r"tau: expected shape \(4, 29\), got \(4, 28\)"):
        dls_project(J, torch.zeros(4, 28), 0.1)
    with pytest.raises(TypeError, match="J: expected dtype torch.float32 or torch.float64, got torch.float16"):
        dls_project(J.half(), tau.half(), 0.1)
    with pytest.raises(TypeError, match="tau: expected dtype torch.float32, got torch.float64"):
        dls_project(J, tau.double(), 0.1)
    with pytest.raises(ValueError, match="tau: expected a contiguous tensor"):
        dls_project(J, torch.zeros(29, 4).t(), 0.1)
    with pytest.raises(ValueError, match="damping: expected a finite float >= 0"):
        dls_project(J, tau, -0.1)
    with pytest.raises(ValueError, match="damping: expected a finite float >= 0"):
        dls_project(J, tau, float("nan"))
    with pytest.raises(ValueError, match=r"damping: expected a float or a tensor of shape"):
        dls_project(J, tau, torch.zeros(3))
    with pytest.raises(TypeError, match="damping: expected dtype torch.float32"):
        dls_project(J, tau, torch.zeros(4, dtype=torch.float64))
    with pytest.raises(ValueError, match="smooth_beta: expected None or a float > 0"):
        dls_project(J, tau, 0.1, smooth_beta=0.0)
    with pytest.raises(ValueError, match="smooth_beta: the smooth clamp needs clamp=True"):
        dls_project(J, tau, 0.1, smooth_beta=1.0, clamp=False)
    if wp.get_cuda_device_count():
        with pytest.raises(ValueError, match="tau: expected a tensor on 'cpu'"):
            dls_project(J, tau.to("cuda:0"), 0.1)


def _bad_inputs(dtype):
    """(J, tau, damping) cases a simulator can hand the projection: NaN / inf torques, a NaN Jacobian entry, and a
    singular J (a zero row, parallel rows) with zero damping."""
    gen = torch.Generator().manual_seed(9)
    J = _random_leg_jacobian(gen, 6, block=False).to(dtype)
    tau = (torch.randn(6, 29, generator=gen, dtype=torch.float64) * 20.0).to(dtype)
    tau[0, 3] = float("nan")
    tau[1, 2] = float("inf")
    tau[2, 5] = -float("inf")
    J[3, 0, 4] = float("nan")
    J[4, 1] = 0.0  # a zero row
    J[5, 1] = 2.0 * J[5, 0]  # parallel rows
    return J, tau


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("options", MODES, ids=["relu", "raw", "softplus"])
@pytest.mark.parametrize("damping", [0.05, 0.0])
def test_bad_input_gives_the_same_answer_as_the_torch_path(device, dtype, options, damping):
    """NaN in means NaN out in the kernel as in torch (never 0 N, which would read as "no contact"); a singular J
    with zero damping gives inf/nan in both."""
    J, tau = _bad_inputs(dtype)
    if damping > 0:  # the singular rows are solvable with damping: only the non-finite inputs are bad then
        J, tau = J[:4], tau[:4]
    expected = dls_project_torch(J, tau, damping, **options)
    got = dls_project(J.to(device), tau.to(device), damping, **options).cpu()
    assert not torch.isfinite(expected).all()
    np.testing.assert_array_equal(torch.isnan(got).numpy(), torch.isnan(expected).numpy())
    np.testing.assert_array_equal(torch.isinf(got).numpy(), torch.isinf(expected).numpy())
    finite = torch.isfinite(expected)
    torch.testing.assert_close(got[finite], expected[finite], rtol=1e-4, atol=1e-3)
    assert torch.isnan(got[0]).any() and torch.isnan(got[3]).all()  # a NaN torque or Jacobian entry shows


@pytest.mark.parametrize("device", DEVICES)
def test_rows_parallel_within_rounding_count_as_singular(device):
    """Rows parallel up to a rounding residue (the GPU's fused multiply-adds leave one where the CPU cancels exactly)
    are singular in both paths: zero damping gives non-finite forces, never a finite 1e8 N."""
    gen = torch.Generator().manual_seed(3)
    J = _random_leg_jacobian(gen, 2, block=False).to(torch.float64)
    J[:, 1] = 2.0 * J[:, 0]
    J[:, 1, 0] += 1e-5 * J[:, 0].norm(dim=1)  # sin^2 of the rows' angle ~1e-11: below GRAM_RTOL
    tau = torch.randn(2, 29, generator=gen, dtype=torch.float64) * 20.0
    expected = dls_project_torch(J, tau, 0.0, clamp=False)
    got = dls_project(J.to(device), tau.to(device), 0.0, clamp=False).cpu()
    assert not torch.isfinite(expected).any() and not torch.isfinite(got).any()
    # with damping the same rows are solved, and the threshold leaves the answer as it was
    damped = dls_project_torch(J, tau, 0.05, clamp=False)
    torch.testing.assert_close(dls_project(J.to(device), tau.to(device), 0.05, clamp=False).cpu(), damped)
