"""Explicit device selection: never grab a GPU when ``cpu`` is asked, and fail clearly on unknown devices."""

from __future__ import annotations

import re

_DEVICE_RE = re.compile(r"^(cpu|cuda(:\d+)?)$")


def resolve_device(device: str) -> str:
    """Validate a device string and return its canonical form (``"cpu"`` or ``"cuda:N"``).

    Raises:
        ValueError: for a malformed name, or a CUDA device that this machine does not have.
    """
    if not isinstance(device, str) or not _DEVICE_RE.match(device.strip()):
        raise ValueError(f"device: expected 'cpu' or 'cuda:N', got {device!r}")
    device = device.strip()
    if device == "cpu":
        return "cpu"
    index = int(device.split(":")[1]) if ":" in device else 0
    import warp as wp

    count = wp.get_cuda_device_count()
    if index >= count:
        raise ValueError(
            f"device: {device!r} requested but this machine has {count} CUDA device(s)"
            + ("" if count else " (no CUDA driver found); use --device cpu")
        )
    return f"cuda:{index}"


def torch_device(device: str):
    """The torch.device matching a resolved Warp device string."""
    import torch

    return torch.device(device)
