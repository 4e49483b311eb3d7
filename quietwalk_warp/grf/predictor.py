"""Frozen, batched GRF inference for the env's impact reward.

``GRFPredictor.predict(history)`` takes the env's proprio history as a (N, H, 93) tensor view (oldest frame first,
per frame [q, qd, qdd, base_ang_vel, projected_gravity] as ``data.FEATURE_FIELDS``; a torque-aware model takes
(N, H, 122) with the joint torques appended, ``data.TORQUE_FEATURES``, and a model with ``extra_inputs`` their
fields too, ``GRFModelConfig.feature_fields``) and returns the last frame's
per-foot vertical GRF (N, 2) [N] with the hard clamp. The call never synchronises with the host: shapes are fixed at
the first call (the same N every step), the dynamics of the last frame only are evaluated, and the gradients that
G = dV/dq and C qd need are taken w.r.t. a detached copy of q with the parameters frozen (``requires_grad=False``),
locally under ``torch.enable_grad``.

On CUDA the whole forward (Sequence-Net, KANs, jvp, autograd of V, the Warp contact-Jacobian and DLS kernels, which
launch on torch's current stream) is captured once into a CUDA graph and replayed. If the first call's history is a
contiguous float32 tensor (the env's ``proprio_history`` buffer, updated in place every step), the graph reads that
buffer directly (zero-copy) and later calls with the same buffer only replay; any other tensor of the same shape is
first copied into the captured buffer. The returned (N, 2) tensor is the graph's static output (valid until the next
call; clone it to keep it). On the CPU it runs eagerly.

Plugging into the env: ``G1Env(cfg, grf_provider=predictor.grf_provider())``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import torch

from .data import EXTRA_INPUT_FIELDS, field_slices
from .model import GRFPINN
from .train import load_checkpoint

OUTPUTS = ("mean", "peak")


class GRFPredictor:
    """Batched inference around a trained :class:`GRFPINN`.

    Args:
        model: a trained model (its parameters are frozen in place; put it on the device first).
        use_cuda_graph: capture the forward into a CUDA graph on CUDA devices (inside an outer capture, e.g. the env's
            step graph, the forward joins that one instead).
        zero_copy: let the graph read the first call's history buffer itself (if contiguous float32); later calls
            must then pass that same buffer. False: the graph owns a private input buffer and every call copies.
        warmup: eager iterations before capture (cuBLAS/allocator warm-up on a side stream).
        compile: ``torch.compile`` the forward (fixed shapes; fuses the KAN's small elementwise ops) before the warm-up
            and the CUDA-graph capture; the first call then takes as long as compiling does. If compiling fails, the
            predictor warns and runs eagerly (``compile`` reads False afterwards).
        output: "mean" (the step-mean force, the paper's) or "peak" (the landing-peak head's within-step peak; models
            with ``peak_head`` only). Both are (N, 2) [N].
    """

    def __init__(self, model: GRFPINN, *, use_cuda_graph: bool = True, zero_copy: bool = True, warmup: int = 3,
                 compile: bool = False, output: str = "mean"):
        if output not in OUTPUTS:
            raise ValueError(f"GRFPredictor: output must be one of {OUTPUTS}, got {output!r}")
        if output == "peak" and not model.config.peak_head:
            raise ValueError("GRFPredictor: output='peak' needs a model with the landing-peak head (peak_head)")
        self.output = output
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.model.dynamics.freeze_anchor()  # frozen parameters: the anchor's KAN value becomes a constant
        self.device = next(model.parameters()).device
        self.history = model.config.history
        self.num_features = model.config.num_features  # 93, or 122 for a torque-aware model
        self.use_cuda_graph = bool(use_cuda_graph) and self.device.type == "cuda"
        self.zero_copy = bool(zero_copy)
        self.warmup = warmup
        self._aliased = False
        self._shape: tuple[int, ...] | None = None
        self._static_in: torch.Tensor | None = None
        self._static_out: torch.Tensor | None = None
        self._graph = None
        self.compile = bool(compile)
        self._compiled_forward = torch.compile(self._forward, dynamic=False) if self.compile else None
        self._compiled_ran = False

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", **kwargs) -> GRFPredictor:
        """Load ``best.pt`` (or a given checkpoint file) onto ``device``."""
        model, _ = load_checkpoint(path, device)
        return cls(model, **kwargs)

    def _forward(self, history: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            out = self.model(history, last_only=True, smooth=False, create_graph=False)
            return (out.peak if self.output == "peak" else out.force)[:, 0]

    def _forward_fn(self, history: torch.Tensor) -> torch.Tensor:
        """The compiled forward if ``compile`` (falling back to eager, with a warning, if compiling fails: a
        torch.compile / Triton failure on some toolchain must not stop training), else the eager one."""
        if self._compiled_forward is None:
            return self._forward(history)
        try:
            out = self._compiled_forward(history)
        except Exception as e:  # dynamo / inductor / triton errors have no common base class
            if self._compiled_ran:
                raise
            first_line = (str(e).strip().splitlines() or [""])[0][:300]
            warnings.warn(f"GRFPredictor: torch.compile failed ({type(e).__name__}: {first_line}); "
                          "running the forward eagerly instead", RuntimeWarning, stacklevel=3)  # fmt: skip
            self._compiled_forward, self.compile = None, False
            return self._forward(history)
        self._compiled_ran = True
        return out

    def _check(self, history: torch.Tensor) -> None:
        if not isinstance(history, torch.Tensor):
            raise TypeError(f"GRFPredictor.predict: expected a torch.Tensor, got {type(history).__name__}")
        if history.ndim != 3 or history.shape[1] != self.history or history.shape[2] != self.num_features:
            raise ValueError(
                f"GRFPredictor.predict: history must be (N, {self.history}, {self.num_features}) "
                f"({', '.join(self.model.config.feature_fields)}), got {tuple(history.shape)}"
            )
        if history.device != self.device:
            raise ValueError(f"GRFPredictor.predict: history on {history.device}, model on {self.device}")
        if self._shape is not None and tuple(history.shape) != self._shape:
            raise ValueError(
                f"GRFPredictor.predict: shape {tuple(history.shape)} differs from the first call's {self._shape} "
                "(fixed shapes); make a new predictor for another number of envs"
            )

    def _capture(self, history: torch.Tensor) -> None:
        if self.zero_copy and history.dtype == torch.float32 and history.is_contiguous() and not history.is_inference():
            self._static_in = history.detach()  # zero-copy: the graph reads the caller's buffer
            self._aliased = True
        else:
            self._static_in = history.detach().to(torch.float32).contiguous().clone()
        stream = torch.cuda.Stream(self.device)
        stream.wait_stream(torch.cuda.current_stream(self.device))
        with torch.cuda.stream(stream):
            for _ in range(self.warmup):
                self._forward_fn(self._static_in)
        torch.cuda.current_stream(self.device).wait_stream(stream)
        self._graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self._graph):
            self._static_out = self._forward_fn(self._static_in)

    def predict(self, history: torch.Tensor) -> torch.Tensor:
        """Per-foot vertical GRF (N, 2) [N] of the last frame of each history window (N, H, 93).

        Works inside ``torch.inference_mode()`` too (rsl-rl's rollouts run there): the dynamics need autograd, so
        the forward leaves inference mode locally, and returns a copy of its output. An inference-mode input tensor
        is read through an ordinary copy (eager) or copied into the graph's private input buffer (CUDA graph: such a
        buffer is never aliased).
        """
        if torch.is_inference_mode_enabled() or history.is_inference():
            with torch.inference_mode(False):
                return self._predict(history).clone()
        return self._predict(history)

    def _predict(self, history: torch.Tensor) -> torch.Tensor:
        self._check(history)
        # inside an outer capture (the env's step graph) the forward joins it: a graph cannot be replayed into another
        outer_capture = history.is_cuda and torch.cuda.is_current_stream_capturing()
        if self._shape is None:
            self._shape = tuple(history.shape)
            if self.use_cuda_graph and not outer_capture:
                self._capture(history)
        if self._graph is None or outer_capture:
            features = history.to(torch.float32)
            return self._forward_fn(features.clone() if features.is_inference() else features)
        if history.data_ptr() != self._static_in.data_ptr():
            if self._aliased:
                raise ValueError(
                    "GRFPredictor.predict: the CUDA graph reads the buffer of the first call (zero_copy=True); pass "
                    "that same buffer, updated in place, or build the predictor with zero_copy=False"
                )
            self._static_in.copy_(history)
        self._graph.replay()
        return self._static_out

    __call__ = predict

    def grf_provider(self):
        """A ``grf_provider`` for ``envs.g1.G1Env``: ``env -> predict(env.proprio_history)`` (N, 2) [N]; a model that
        reads inputs beyond the paper's (joint torques, the accelerometer) gets [proprio_history, the fields of
        env.input_history it reads] through one persistent buffer (written in place each step, so the CUDA graph still
        reads the same memory)."""
        extras = self.model.config.history_inputs
        estimates = "grf_max" if self.output == "peak" else "grf_mean"
        if not extras:
            return with_estimates(lambda env: self.predict(env.proprio_history), estimates)
        slices = field_slices(EXTRA_INPUT_FIELDS)  # the layout of G1Env.input_history
        buffers: dict[int, torch.Tensor] = {}

        def provide(env) -> torch.Tensor:
            proprio, inputs = env.proprio_history, env.input_history
            with torch.inference_mode(False):  # rsl-rl rollouts run in inference mode; the buffer is a normal tensor
                buf = buffers.get(id(env))
                if buf is None:
                    buf = buffers[id(env)] = torch.empty(*proprio.shape[:2], self.num_features, device=proprio.device)
                torch.cat([proprio] + [inputs[..., slices[name]] for name in extras], dim=2, out=buf)
            return self.predict(buf)

        return with_estimates(provide, estimates)


PROVIDER_TRUTHS = ("grf_mean", "grf_max", "grf_overshoot")
"""The env's true forces a GRF provider can stand for (``G1Env.grf_mean``: the step mean; ``grf_max``: the peak over
the step's substeps; ``grf_overshoot``: the peak above the mean), named on the provider as ``provider.estimates``."""


def with_estimates(provider: Callable, estimates: str) -> Callable:
    """``provider`` with ``provider.estimates`` set: which of the env's true forces it predicts, so that the env logs
    the like-for-like truth beside the penalised forces (the critic-exploitation check compares the two)."""
    if estimates not in PROVIDER_TRUTHS:
        raise ValueError(f"estimates: expected one of {PROVIDER_TRUTHS}, got {estimates!r}")
    provider.estimates = estimates
    return provider


def pessimistic_provider(providers: Sequence[Callable], kappa: float = 1.0) -> Callable:
    """One critic from several frozen ones: ``env -> mean + kappa * std`` over the members' forces (N, 2) [N] (the
    unbiased std over M >= 2 members). A policy that finds states where one member under-predicts meets the others'
    disagreement there, which the penalty then prices (an upper confidence bound on the force, the pessimism of
    model-based RL against model exploitation); ``kappa`` = 0 is the plain ensemble mean.

    Raises:
        ValueError: fewer than two members, or ``kappa`` negative or not finite.
    """
    providers = list(providers)
    if len(providers) < 2:
        raise ValueError(f"pessimistic_provider: needs >= 2 members, got {len(providers)}")
    if not (math.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"pessimistic_provider: kappa must be finite and >= 0, got {kappa}")

    def provide(env) -> torch.Tensor:
        forces = torch.stack([p(env) for p in providers])  # (M, N, 2)
        return forces.mean(0) + float(kappa) * forces.std(0)

    truths = {getattr(p, "estimates", None) for p in providers}
    return with_estimates(provide, truths.pop()) if len(truths) == 1 and None not in truths else provide


def momentum_floor_provider(provider: Callable, *, eps_n: float = 1.0) -> Callable:
    """``provider`` (a step-mean critic) whose per-foot forces never sum to less than the floating base's momentum
    balance read off the pelvis IMU: total = m * f_up, with f_up = -imu_acc . projected_gravity the pelvis
    accelerometer's vertical specific force (step mean, ``G1Env.imu_acc``) [m/s^2] and m the lightest world's mass
    (the robot and its footwear; no payload: a floor, not an estimate). Where the critic's total is below it, its
    left/right split is kept and scaled to that total; elsewhere its forces pass unchanged.

    Why: a frozen critic invites the policy to find states where it under-reads, and the cheapest such state is one
    where it reads less than the body weight in total, which no gait can do (over a step the feet carry m (g + a_z)).
    The floor closes that direction with the one force balance the critic's own inputs fix (the IMU is proprioception:
    no ground-truth force enters); the split between the feet is still the critic's. Measured offline
    (``tools/critic_total_check.py``, ``docs/results/d2_round4_2026-12-22.md``): unchanged on D1's held-out walking
    (RMSE 9.9 / 12.3 N vs 9.8 / 12.1), while on a policy that had exploited c1_imu (predicted f^2 0.08x the truth)
    the floored critic reads 0.86x.

    Args:
        provider: ``env -> (N, 2)`` [N] step-mean forces (``provider.estimates == "grf_mean"`` where set).
        eps_n: [N] added to each foot's force in the split, so that a critic reading 0 on both feet splits evenly.

    Raises:
        ValueError: a provider of the within-step peak (the balance holds for the step mean only).
    """
    estimates = getattr(provider, "estimates", "grf_mean")
    if estimates != "grf_mean":
        raise ValueError(f"momentum floor: the critic estimates {estimates!r}; the momentum balance bounds the "
                         "step-mean force only (--grf-output mean)")

    def provide(env) -> torch.Tensor:
        mass = float(env.sim.world_mass.min())  # host array: no device copy inside a captured step
        return momentum_floor(provider(env), env.imu_acc, env.projected_gravity, mass, eps_n=eps_n)

    return with_estimates(provide, "grf_mean")


def peak_floor_provider(peak: Callable, mean: Callable) -> Callable:
    """A landing-peak critic (``peak``: ``env -> (N, 2)`` [N], the within-step max) that never reads a foot below its
    floored step mean (``mean``: a step-mean critic, floored here by ``momentum_floor_provider``): a foot's maximum
    over the substeps is at least its mean over them, so the momentum balance bounds the peak from below too.

    Why: the step-mean term lowers a landing's step force but not the 500 Hz spike inside the step
    (``docs/results/d2_round5_2026-12-22.md``: -24 % landing force, +8 % peak); a peak head prices that spike, and
    this floor keeps it from being fooled in the direction the unfloored critics were (reading less than the body
    carries). Both critics read the same env; no ground-truth force enters.
    """
    got = getattr(peak, "estimates", "grf_max")
    if got != "grf_max":
        raise ValueError(f"peak floor: the peak critic estimates {got!r}, expected 'grf_max'")
    floored_mean = momentum_floor_provider(mean)  # checks that ``mean`` is a step-mean critic

    def provide(env) -> torch.Tensor:
        return torch.maximum(peak(env), floored_mean(env))

    return with_estimates(provide, "grf_max")


def overshoot_provider(peak: Callable, mean: Callable, *, imu_floor: bool = True) -> Callable:
    """The landing transient alone: each foot's within-step peak above its step mean, ``max(peak - mean, 0)`` (N, 2)
    [N], from a landing-peak critic (``peak``) and a step-mean critic (``mean``) of the same env; with ``imu_floor``
    the mean floored at the IMU's momentum balance (``momentum_floor_provider``) and the peak at least that mean
    (``peak_floor_provider``), so the overshoot is ``peak_floor - floored_mean``. Stands for ``G1Env.grf_overshoot``.

    Why: r_impact = -alpha f^2 on a step force (mean or peak) is mostly a stance-load term (a single stance carries the
    body weight every step: ~370 N peak, ~165 N mean); its avoidable part is the landing's rise above that load, and
    pricing the load too taxes weight bearing itself (the heavier alphas of ``docs/results/d2_round6_2026-12-22.md``
    lost tracking). The overshoot reads ~0 in loaded stance and the collision's spike at a touchdown: a landing-only
    term that needs no contact detector (no ground-truth contact gates it). A variant of the paper's, reported as one.
    Measured (``docs/results/d2_round7_2026-12-24.md``): exploited at once, as a difference of two heads invites (the
    predicted overshoot fell to 0.34x the truth while the true one rose 32 %, and tracking halved at alpha 3e-5).
    """
    got = getattr(peak, "estimates", "grf_max")
    if got != "grf_max":
        raise ValueError(f"overshoot: the peak critic estimates {got!r}, expected 'grf_max'")
    if getattr(mean, "estimates", "grf_mean") != "grf_mean":
        raise ValueError(f"overshoot: the mean critic estimates {mean.estimates!r}, expected 'grf_mean'")
    base = momentum_floor_provider(mean) if imu_floor else mean

    def provide(env) -> torch.Tensor:
        return (peak(env) - base(env)).clamp_min(0.0)  # = max(peak, floored mean) - floored mean

    return with_estimates(provide, "grf_overshoot")


def imu_total_force(imu_acc: torch.Tensor, gravity_dir: torch.Tensor, mass_kg: float) -> torch.Tensor:
    """(N,) [N] ``mass_kg`` x the pelvis's vertical specific force: ``imu_acc`` (N, 3) [m/s^2] and the unit gravity
    direction (N, 3), both in the pelvis frame; standing still this is m g, in free fall 0."""
    return (mass_kg * -(imu_acc * gravity_dir).sum(-1)).clamp_min(0.0)


def momentum_floor(forces: torch.Tensor, imu_acc: torch.Tensor, gravity_dir: torch.Tensor, mass_kg: float, *,
                   eps_n: float = 1.0) -> torch.Tensor:
    """``forces`` (N, 2) [N] where they sum to at least ``imu_total_force``, else their left/right split (each foot
    + ``eps_n``) scaled to that total (``momentum_floor_provider``)."""
    total = imu_total_force(imu_acc, gravity_dir, mass_kg).unsqueeze(-1)
    summed = forces.clamp_min(0.0).sum(-1, keepdim=True)
    return torch.where(summed >= total, forces, foot_split(forces, eps_n) * total)


def foot_split(forces: torch.Tensor, eps_n: float = 1.0) -> torch.Tensor:
    """(N, 2) each foot's share of ``forces`` (N, 2) [N] (negative forces read as 0, each foot + ``eps_n`` [N], so
    that a reading of 0 on both feet splits evenly); the rows sum to 1."""
    raw = forces.clamp_min(0.0)
    return (raw + eps_n) / (raw.sum(-1, keepdim=True) + 2.0 * eps_n)
