"""Zero-copy torch <-> Warp exchange for the kernels of this package.

Every public kernel entry point takes torch tensors, validates them with :func:`check_tensor` (clear errors naming the
argument), wraps them for Warp without copying (:func:`as_warp`, :func:`warp_arg`) and launches on the torch current
stream of the tensors' device (:func:`launch`). CPU and CUDA take the same code path; only the device differs.
"""

from collections.abc import Sequence

import torch
import warp as wp

__all__ = [
    "FLOAT_DTYPES",
    "as_warp",
    "check_tensor",
    "launch",
    "torch_stream_as_warp",
    "warp_arg",
    "warp_device_of",
    "warp_scalar",
]

FLOAT_DTYPES = (torch.float32, torch.float64)
"""Floating dtypes the kernels accept."""

_WARP_SCALAR = {torch.float32: wp.float32, torch.float64: wp.float64, torch.int32: wp.int32, torch.int64: wp.int64}
_streams: dict[tuple[int, int], wp.Stream] = {}


def warp_device_of(tensor: torch.Tensor) -> str:
    """The Warp device string (``"cpu"`` or ``"cuda:N"``) holding ``tensor``.

    Raises:
        ValueError: for devices Warp cannot address (e.g. ``mps``, ``meta``).
    """
    device = tensor.device
    if device.type == "cpu":
        return "cpu"
    if device.type == "cuda":
        return f"cuda:{torch.cuda.current_device() if device.index is None else device.index}"
    raise ValueError(f"tensor on device {str(device)!r}: Warp kernels run only on 'cpu' or 'cuda:N'")


def warp_scalar(dtype: torch.dtype):
    """The Warp scalar type of a torch dtype (float32/float64/int32/int64)."""
    try:
        return _WARP_SCALAR[dtype]
    except KeyError:
        raise TypeError(f"no Warp scalar type for torch dtype {dtype}") from None


def _fmt_shape(shape: Sequence[int | str | None]) -> str:
    dims = ["*" if d is None else str(d) for d in shape]
    return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def check_tensor(
    tensor,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    dtype: torch.dtype | Sequence[torch.dtype] | None = None,
    device: str | torch.device | None = None,
    contiguous: bool = True,
) -> torch.Tensor:
    """Validate a tensor argument and return it unchanged.

    Args:
        tensor: the value to check.
        name: the argument's name, used in every error message.
        shape: expected shape; ``None`` entries match any size, e.g. ``(None, 2, 29)``.
        dtype: the dtype, or a sequence of accepted dtypes.
        device: required device (``"cpu"``, ``"cuda:0"`` or a ``torch.device``); a bare ``"cuda"`` means the current
            CUDA device.
        contiguous: require C-contiguous memory (the kernels index raw memory; no silent copies are made).

    Raises:
        TypeError: ``tensor`` is not a torch.Tensor, or has a wrong dtype.
        ValueError: wrong shape, device or memory layout.
    """
    if not isinstance(tensor, torch.Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor, got {type(tensor).__name__}")
    if shape is not None:
        shape = tuple(shape)
        if tensor.dim() != len(shape) or any(
            want is not None and got != want for got, want in zip(tensor.shape, shape)
        ):
            raise ValueError(f"{name}: expected shape {_fmt_shape(shape)}, got {_fmt_shape(tuple(tensor.shape))}")
    if dtype is not None:
        allowed = (dtype,) if isinstance(dtype, torch.dtype) else tuple(dtype)
        if tensor.dtype not in allowed:
            want = " or ".join(str(d) for d in allowed)
            raise TypeError(f"{name}: expected dtype {want}, got {tensor.dtype}")
    if device is not None:
        want_device = torch.device(device)
        if want_device.type == "cuda" and want_device.index is None and torch.cuda.is_available():
            want_device = torch.device("cuda", torch.cuda.current_device())
        if tensor.device != want_device:
            raise ValueError(f"{name}: expected a tensor on {str(want_device)!r}, got one on {str(tensor.device)!r}")
    elif tensor.device.type not in ("cpu", "cuda"):
        raise ValueError(f"{name}: on device {str(tensor.device)!r}; Warp kernels run only on 'cpu' or 'cuda:N'")
    if contiguous and not tensor.is_contiguous():
        raise ValueError(
            f"{name}: expected a contiguous tensor (call .contiguous() first), got strides {tensor.stride()}"
        )
    return tensor


def as_warp(tensor: torch.Tensor, dtype=None) -> wp.array:
    """Wrap a tensor as a ``wp.array`` sharing its memory (no copy, no gradient); ``dtype`` may be a Warp vector type."""
    return wp.from_torch(tensor, dtype=dtype, requires_grad=False)


def warp_arg(tensor: torch.Tensor, dtype=None):
    """Wrap a tensor as a Warp array descriptor for :func:`launch` (no copy; cheaper than :func:`as_warp`).

    The descriptor keeps ``tensor`` alive; pass it only to kernels whose overload matches its dtype.
    """
    desc = wp.from_torch(tensor, dtype=dtype, requires_grad=False, return_ctype=True)
    desc._wp_dtype = dtype  # lets launch() rebuild a wp.array while a graph is captured
    return desc


def torch_stream_as_warp(device: str) -> wp.Stream | None:
    """The torch current stream of a CUDA device as a (cached) ``wp.Stream``; ``None`` for the CPU."""
    if not device.startswith("cuda"):
        return None
    torch_stream = torch.cuda.current_stream(torch.device(device))
    key = (torch_stream.device_index, torch_stream.cuda_stream)
    stream = _streams.get(key)
    if stream is None:
        stream = wp.stream_from_torch(torch_stream)
        _streams[key] = stream
    return stream


def launch(kernel, dim, inputs: Sequence, outputs: Sequence = (), *, device: str, on_torch_stream: bool = True) -> None:
    """Launch a Warp kernel on ``device``, never recorded on an active ``wp.Tape``.

    On CUDA the kernel goes to the torch current stream (so it orders with torch work and needs no host
    synchronisation), except while Warp captures a graph on that device (``wp.ScopedCapture``): then, like with
    ``on_torch_stream=False``, it goes to Warp's current stream so the capture records it. On the CPU it runs
    synchronously, or is recorded by an active CPU graph capture. A captured launch keeps the tensors' memory: pass
    the entry points' ``out=`` buffers and keep every tensor alive while the graph is replayed.
    """
    stream = None
    if wp.get_device(device).is_capturing:
        # graph capture (CPU APIC in particular) records wp.array objects, not raw descriptors
        inputs, outputs = [_capturable(a) for a in inputs], [_capturable(a) for a in outputs]
    elif on_torch_stream and device.startswith("cuda"):
        stream = torch_stream_as_warp(device)
    wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device, stream=stream, record_tape=False)


def _capturable(arg):
    if hasattr(arg, "_wp_dtype") and not isinstance(arg, wp.array):  # a descriptor from warp_arg()
        return as_warp(arg._ref, arg._wp_dtype)
    return arg
