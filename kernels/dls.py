"""Damped-least-squares projection of joint torques onto two vertical foot forces (paper Sec. III-A).

    f_raw = (J Jᵀ + λ² I)⁻¹ J τ          J: (B, 2, n) contact Jacobian, τ: (B, n) joint torques [N m]
    f     = max(f_raw, 0)                 or the smooth stand-in softplus(β f_raw) / β

The 2×2 system is solved in closed form per batch element for a general (not necessarily diagonal) J Jᵀ; one Warp
thread per batch element. :func:`dls_project` is a ``torch.autograd.Function`` whose forward and backward are Warp
kernels (hand-written adjoint): gradients flow to τ, J and a tensor λ. Forces are in N when J is in m/rad and τ in N m.

References: :func:`dls_project_reference` (NumPy, ``np.linalg.solve``) and :func:`dls_project_torch` (plain torch,
closed form, twice differentiable).
"""

import math
from functools import lru_cache
from typing import Any

import numpy as np
import torch
import warp as wp
from quietwalk_warp.kernels._torch import FLOAT_DTYPES, check_tensor, launch, warp_arg, warp_device_of

__all__ = ["dls_project", "dls_project_reference", "dls_project_torch"]

# a Gram determinant below GRAM_RTOL * a00 * a11 (rows within ~0.06 deg of parallel) counts as 0: on the GPU the
# fused multiply-adds leave a rounding residue in a00 a11 - a01^2 where the CPU's product cancels exactly, and a
# singular J with zero damping must give inf/NaN on both (with damping the change is below 1e-6 of det)
GRAM_RTOL = wp.constant(1e-6)
MODE_RAW = 0
MODE_RELU = 1
MODE_SOFTPLUS = 2
AUX_WIDTH = 5
"""Per-row values kept for the backward pass: f_raw (2) and the upper triangle of (J Jᵀ + λ² I)⁻¹ (3)."""


@wp.func
def _activate(x: Any, mode: int, beta: Any):
    zero = type(x)(0.0)
    if wp.isnan(x):  # as torch.relu / softplus: NaN stays NaN (wp.max(NaN, 0) is 0: bad input would read "no contact")
        return x
    if mode == MODE_RELU:
        return wp.max(x, zero)
    if mode == MODE_SOFTPLUS:
        z = beta * x
        return (wp.max(z, zero) + wp.log(type(x)(1.0) + wp.exp(-wp.abs(z)))) / beta
    return x


@wp.func
def _activate_slope(x: Any, mode: int, beta: Any):
    one = type(x)(1.0)
    if mode == MODE_RELU:
        if x > type(x)(0.0):
            return one
        return type(x)(0.0)
    if mode == MODE_SOFTPLUS:
        return one / (one + wp.exp(-beta * x))
    return one


@wp.kernel(enable_backward=False)
def _dls_forward_kernel(
    J: wp.array3d(dtype=Any),
    tau: wp.array2d(dtype=Any),
    damping: wp.array(dtype=Any),
    damping_stride: int,
    mode: int,
    beta: Any,
    f: wp.array2d(dtype=Any),
    aux: wp.array2d(dtype=Any),
):
    b = wp.tid()
    a00 = tau.dtype(0.0)
    a01 = tau.dtype(0.0)
    a11 = tau.dtype(0.0)
    c0 = tau.dtype(0.0)
    c1 = tau.dtype(0.0)
    for k in range(J.shape[2]):
        j0 = J[b, 0, k]
        j1 = J[b, 1, k]
        t = tau[b, k]
        a00 += j0 * j0
        a01 += j0 * j1
        a11 += j1 * j1
        c0 += j0 * t
        c1 += j1 * t
    lam = damping[b * damping_stride]
    lam2 = lam * lam
    # det(J Jᵀ + λ²I) = gram + λ²(a00 + a11) + λ⁴ with the Gram determinant gram >= 0 (Cauchy-Schwarz); clamping the
    # rounded gram keeps det >= λ⁴ for nearly parallel rows (straight legs).
    # (a NaN gram stays NaN: wp.max would turn it into 0)
    gram = a00 * a11 - a01 * a01
    if gram < tau.dtype(GRAM_RTOL) * a00 * a11:
        gram = tau.dtype(0.0)
    det = gram + lam2 * (a00 + a11) + lam2 * lam2
    inv_det = tau.dtype(1.0) / det
    i00 = (a11 + lam2) * inv_det
    i01 = -a01 * inv_det
    i11 = (a00 + lam2) * inv_det
    # numerator / det, as the torch path: a singular J with zero damping gives ±inf or NaN in both, never 0
    r0 = ((a11 + lam2) * c0 - a01 * c1) / det
    r1 = ((a00 + lam2) * c1 - a01 * c0) / det
    f[b, 0] = _activate(r0, mode, beta)
    f[b, 1] = _activate(r1, mode, beta)
    if aux:
        aux[b, 0] = r0
        aux[b, 1] = r1
        aux[b, 2] = i00
        aux[b, 3] = i01
        aux[b, 4] = i11


@wp.kernel(enable_backward=False)
def _dls_backward_kernel(
    J: wp.array3d(dtype=Any),
    tau: wp.array2d(dtype=Any),
    damping: wp.array(dtype=Any),
    damping_stride: int,
    mode: int,
    beta: Any,
    aux: wp.array2d(dtype=Any),
    grad_f: wp.array2d(dtype=Any),
    grad_J: wp.array3d(dtype=Any),
    grad_tau: wp.array2d(dtype=Any),
    grad_damping: wp.array(dtype=Any),
):
    b = wp.tid()
    r0 = aux[b, 0]
    r1 = aux[b, 1]
    i00 = aux[b, 2]
    i01 = aux[b, 3]
    i11 = aux[b, 4]
    u0 = grad_f[b, 0] * _activate_slope(r0, mode, beta)  # dL/df_raw
    u1 = grad_f[b, 1] * _activate_slope(r1, mode, beta)
    w0 = i00 * u0 + i01 * u1  # w = A⁻¹ u = dL/d(J τ)  (A symmetric)
    w1 = i01 * u0 + i11 * u1
    # dL/dA = G = -w f_rawᵀ; A = J Jᵀ + λ²I gives dL/dJ += (G + Gᵀ) J and dL/dλ = 2λ tr(G).
    s00 = tau.dtype(-2.0) * w0 * r0
    s01 = -(w0 * r1 + w1 * r0)
    s11 = tau.dtype(-2.0) * w1 * r1
    for k in range(J.shape[2]):
        j0 = J[b, 0, k]
        j1 = J[b, 1, k]
        if grad_tau:
            grad_tau[b, k] = w0 * j0 + w1 * j1
        if grad_J:
            t = tau[b, k]
            grad_J[b, 0, k] = w0 * t + s00 * j0 + s01 * j1
            grad_J[b, 1, k] = w1 * t + s01 * j0 + s11 * j1
    if grad_damping:
        grad_damping[b] = tau.dtype(-2.0) * damping[b * damping_stride] * (w0 * r0 + w1 * r1)


def _overloads(scalar):
    a1, a2, a3 = wp.array(dtype=scalar), wp.array2d(dtype=scalar), wp.array3d(dtype=scalar)
    forward = wp.overload(_dls_forward_kernel, [a3, a2, a1, int, int, scalar, a2, a2])
    backward = wp.overload(_dls_backward_kernel, [a3, a2, a1, int, int, scalar, a2, a2, a3, a2, a1])
    return forward, backward


_KERNELS = {torch.float32: _overloads(wp.float32), torch.float64: _overloads(wp.float64)}


def _null(tensor: torch.Tensor | None):
    return None if tensor is None else warp_arg(tensor)


def _forward(J, tau, damping, mode: int, beta: float, aux: torch.Tensor | None, f: torch.Tensor | None = None):
    B = J.shape[0]
    if f is None:
        f = torch.empty((B, 2), dtype=J.dtype, device=J.device)
    if B:
        launch(
            _KERNELS[J.dtype][0],
            B,
            inputs=[warp_arg(J), warp_arg(tau), warp_arg(damping), int(damping.shape[0] > 1), mode, beta],
            outputs=[warp_arg(f), _null(aux)],
            device=warp_device_of(J),
        )
    return f


class _DLSProject(torch.autograd.Function):
    """Autograd wrapper: Warp forward, Warp hand-written adjoint."""

    @staticmethod
    def forward(ctx, J, tau, damping, mode, beta):
        aux = torch.empty((J.shape[0], AUX_WIDTH), dtype=J.dtype, device=J.device)
        f = _forward(J, tau, damping, mode, beta, aux)
        ctx.save_for_backward(J, tau, damping, aux)
        ctx.mode, ctx.beta = mode, beta
        return f

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_f):
        J, tau, damping, aux = ctx.saved_tensors
        want_J, want_tau, want_damping = ctx.needs_input_grad[:3]
        B = J.shape[0]
        grad_J = torch.empty_like(J) if want_J else None
        grad_tau = torch.empty_like(tau) if want_tau else None
        grad_rows = torch.empty((B,), dtype=J.dtype, device=J.device) if want_damping else None
        if B and (want_J or want_tau or want_damping):
            launch(
                _KERNELS[J.dtype][1],
                B,
                inputs=[
                    warp_arg(J),
                    warp_arg(tau),
                    warp_arg(damping),
                    int(damping.shape[0] > 1),
                    ctx.mode,
                    ctx.beta,
                    warp_arg(aux),
                    warp_arg(grad_f.contiguous()),
                ],
                outputs=[_null(grad_J), _null(grad_tau), _null(grad_rows)],
                device=warp_device_of(J),
            )
        grad_damping = None
        if want_damping:
            grad_damping = grad_rows if damping.shape[0] > 1 else grad_rows.sum().reshape(1)
        return grad_J, grad_tau, grad_damping, None, None


@lru_cache(maxsize=32)
def _damping_constant(value: float, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.tensor([value], dtype=dtype, device=device)


def _check_inputs(J, tau, damping, smooth_beta, clamp):
    check_tensor(J, "J", shape=(None, 2, None), dtype=FLOAT_DTYPES)
    B, _, n = J.shape
    check_tensor(tau, "tau", shape=(B, n), dtype=J.dtype, device=J.device)
    if isinstance(damping, torch.Tensor):
        if damping.dim() > 1 or (damping.dim() == 1 and damping.shape[0] not in (1, B)):
            raise ValueError(
                f"damping: expected a float or a tensor of shape (), (1,) or ({B},), got {tuple(damping.shape)}"
            )
        check_tensor(damping, "damping", dtype=J.dtype, device=J.device)
        damping_rows = damping.reshape(-1)
    else:
        if (
            isinstance(damping, bool)
            or not isinstance(damping, (int, float))
            or not math.isfinite(damping)
            or damping < 0
        ):
            raise ValueError(f"damping: expected a finite float >= 0 or a tensor, got {damping!r}")
        damping_rows = _damping_constant(float(damping), J.dtype, J.device)
    if smooth_beta is not None:
        if isinstance(smooth_beta, bool) or not isinstance(smooth_beta, (int, float)) or not smooth_beta > 0:
            raise ValueError(f"smooth_beta: expected None or a float > 0, got {smooth_beta!r}")
        if not math.isfinite(smooth_beta):
            raise ValueError(f"smooth_beta: expected a finite float, got {smooth_beta!r}")
        if not clamp:
            raise ValueError("smooth_beta: the smooth clamp needs clamp=True (clamp=False returns f_raw)")
    mode = MODE_RAW if not clamp else (MODE_RELU if smooth_beta is None else MODE_SOFTPLUS)
    return damping_rows, mode, float(smooth_beta or 1.0)


def dls_project(
    J: torch.Tensor,
    tau: torch.Tensor,
    damping: float | torch.Tensor,
    *,
    smooth_beta: float | None = None,
    clamp: bool = True,
    out: torch.Tensor | None = None,
) -> torch.Tensor:
    """Vertical foot forces f = max((J Jᵀ + λ²I)⁻¹ J τ, 0), one Warp thread per batch element, zero-copy.

    Args:
        J: contact Jacobian, shape (B, 2, n), float32 or float64, contiguous [m/rad].
        tau: joint torques, shape (B, n), same dtype and device as ``J`` [N m].
        damping: λ >= 0 (same units as J); a float, or a tensor of shape (), (1,) or (B,) (per row) with J's dtype and
            device. Gradients flow to a tensor λ. λ = 0 with a singular J J^T gives inf/nan.
        smooth_beta: β > 0 for the smooth clamp softplus(β f_raw)/β instead of max(f_raw, 0).
        clamp: False returns f_raw unclamped.
        out: optional (B, 2) output buffer with J's dtype and device, written in place and returned; only when no
            gradient is needed (inference, e.g. inside a captured graph).

    Returns:
        Forces, shape (B, 2) [N], J's dtype and device. Differentiable w.r.t. J, tau and a tensor damping (once).

    Raises:
        TypeError / ValueError: on wrong tensor types, dtypes, shapes, devices, layouts or option values.
    """
    damping_rows, mode, beta = _check_inputs(J, tau, damping, smooth_beta, clamp)
    needs_grad = torch.is_grad_enabled() and (J.requires_grad or tau.requires_grad or damping_rows.requires_grad)
    if out is not None:
        if needs_grad:
            raise ValueError("out: an output buffer cannot be used while gradients are needed (use torch.no_grad())")
        check_tensor(out, "out", shape=(J.shape[0], 2), dtype=J.dtype, device=J.device)
    if needs_grad:
        return _DLSProject.apply(J, tau, damping_rows, mode, beta)
    return _forward(J, tau, damping_rows, mode, beta, aux=None, f=out)


def dls_project_torch(
    J: torch.Tensor,
    tau: torch.Tensor,
    damping: float | torch.Tensor,
    *,
    smooth_beta: float | None = None,
    clamp: bool = True,
) -> torch.Tensor:
    """Plain-torch closed-form equivalent of :func:`dls_project` (same arguments; twice differentiable)."""
    damping_rows, mode, beta = _check_inputs(J, tau, damping, smooth_beta, clamp)
    lam2 = damping_rows.square()  # (1,) or (B,), broadcasts over rows
    j0, j1 = J[:, 0], J[:, 1]
    a00, a01, a11 = (j0 * j0).sum(-1), (j0 * j1).sum(-1), (j1 * j1).sum(-1)
    c = torch.einsum("bin,bn->bi", J, tau)
    gram = a00 * a11 - a01 * a01
    gram = torch.where(gram < GRAM_RTOL * a00 * a11, torch.zeros_like(gram), gram)  # NaN stays NaN
    det = gram + lam2 * (a00 + a11) + lam2 * lam2
    r0 = ((a11 + lam2) * c[:, 0] - a01 * c[:, 1]) / det
    r1 = ((a00 + lam2) * c[:, 1] - a01 * c[:, 0]) / det
    f_raw = torch.stack((r0, r1), dim=-1)
    if mode == MODE_RELU:
        return torch.relu(f_raw)
    if mode == MODE_SOFTPLUS:
        return torch.nn.functional.softplus(f_raw, beta=beta, threshold=20.0)
    return f_raw


def _numpy(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def dls_project_reference(J, tau, damping, smooth_beta: float | None = None, clamp: bool = True) -> np.ndarray:
    """NumPy float64 reference of :func:`dls_project` via ``np.linalg.solve`` (arrays or tensors in, (B, 2) out)."""
    J, tau = _numpy(J), _numpy(tau)
    lam = np.broadcast_to(_numpy(damping).reshape(-1), (J.shape[0],))
    A = J @ J.transpose(0, 2, 1) + (lam**2)[:, None, None] * np.eye(2)
    c = np.einsum("bin,bn->bi", J, tau)
    f_raw = np.linalg.solve(A, c[..., None])[..., 0]
    if not clamp:
        return f_raw
    if smooth_beta is not None:
        return np.logaddexp(0.0, smooth_beta * f_raw) / smooth_beta
    return np.maximum(f_raw, 0.0)
