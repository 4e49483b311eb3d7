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

import warnings
from pathlib import Path

import torch

from .critic import HEADS, with_estimates
from .data import EXTRA_INPUT_FIELDS, field_slices
from .model import GRFPINN
from .train import load_checkpoint

OUTPUTS = ("mean", "peak", "both")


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
            with ``peak_head`` only), each (N, 2) [N]; "both": the two heads of one forward, (N, 2, 2) [N] with the last
            axis (mean, peak) (what a critic built of both reads, ``grf.critic``: one network pass a step, not two).
    """

    def __init__(self, model: GRFPINN, *, use_cuda_graph: bool = True, zero_copy: bool = True, warmup: int = 3,
                 compile: bool = False, output: str = "mean"):
        if output not in OUTPUTS:
            raise ValueError(f"GRFPredictor: output must be one of {OUTPUTS}, got {output!r}")
        if output in ("peak", "both") and not model.config.peak_head:
            raise ValueError(f"GRFPredictor: output={output!r} needs a model with the landing-peak head (peak_head)")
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
            if self.output == "both":
                return torch.stack([out.force, out.peak], dim=-1)[:, 0]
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
        estimates = {"mean": "grf_mean", "peak": "grf_max", "both": HEADS}[self.output]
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
