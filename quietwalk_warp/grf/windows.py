"""Sliding H-frame windows over dataset sessions, as torch tensors for training, validation and evaluation.

Frames of all sessions of one split are concatenated once (no copy per window); a window is a start index whose
H frames lie inside one session, so no window crosses a session boundary. :meth:`WindowSet.gather` builds a batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from .data import FEATURE_FIELDS, FIELDS, LABEL_FIELDS, PEAK_FIELD, DatasetSchemaError, Session, session_motion_modes


def session_pairing(meta: dict) -> str:
    """``footwear/surface`` of a session's metadata ("?" for a missing key)."""
    return f"{meta.get('footwear', '?')}/{meta.get('surface', '?')}"


class WindowSet:
    """Windows of ``history`` consecutive frames from ``sessions``.

    Args:
        sessions: the sessions of one split.
        history: H, frames per window (oldest first).
        label: the field used as the GRF target ("grf_insole" or "grf").
        motion_modes: the file's per-step motion-mode names (for per-step ``motion_mode`` arrays).
        device: where the tensors live.
        fields: the per-frame input fields, concatenated in order (``data.FEATURE_FIELDS``; a torque-aware model
            uses ``data.TORQUE_FEATURES``: every session must then hold ``tau``).
        peak: also load the landing-peak labels ``grf_max`` (every session must hold them): a peak-head model's
            training set. Without it they are loaded where every session has them (evaluation reports them).

    Attributes:
        features: (N, F) float32, per-frame input (F = 93: [q, qd, qdd, base_ang_vel, projected_gravity]; 122 with tau).
        labels: (N, 2) float32 [N], the target GRF per foot.
        grf_true: (N, 2) float32 [N] true GRF where every session has it, else None.
        grf_max: (N, 2) float32 [N] the within-step peak of the true GRF where every session has it, else None.
        mode_index: (N,) long, index into ``mode_names``.
        starts: (num_windows,) long, first frame of each window.
    """

    def __init__(
        self,
        sessions: Sequence[Session],
        *,
        history: int,
        label: str = "grf_insole",
        motion_modes: tuple[str, ...] = (),
        device: str | torch.device = "cpu",
        fields: tuple[str, ...] = FEATURE_FIELDS,
        peak: bool = False,
    ):
        if history < 1:
            raise ValueError(f"WindowSet: history must be >= 1, got {history}")
        if label not in LABEL_FIELDS:
            raise ValueError(f"WindowSet: label must be one of {LABEL_FIELDS}, got {label!r}")
        self.history = history
        self.label = label
        self.peak = bool(peak)
        self.session_ids = [s.id for s in sessions]
        features, labels, truths, peaks, modes, starts, session_index = [], [], [], [], [], [], []
        offset = 0
        for k, s in enumerate(sessions):
            if label not in s.arrays:
                raise DatasetSchemaError(
                    f"label field missing (training label is {label!r})", session=s.id, field=label
                )
            if peak and PEAK_FIELD not in s.arrays:
                raise DatasetSchemaError("landing-peak label missing (the model has a peak head)", session=s.id,
                                         field=PEAK_FIELD)  # fmt: skip
            for name in fields:
                if name not in s.arrays:
                    raise DatasetSchemaError("input field missing (the model reads it every frame)", session=s.id,
                                             field=name)
            features.append(np.concatenate([s.arrays[name] for name in fields], axis=1))
            labels.append(s.arrays[label])
            truths.append(s.arrays.get("grf"))
            peaks.append(s.arrays.get(PEAK_FIELD))
            modes.append(session_motion_modes(s, motion_modes))
            if s.num_steps >= history:
                starts.append(offset + np.arange(s.num_steps - history + 1))
            session_index.append(np.full(s.num_steps, k))
            offset += s.num_steps
        mode_names = sorted(set(np.concatenate(modes).tolist())) if modes else []
        lookup = {m: i for i, m in enumerate(mode_names)}
        self.mode_names = mode_names
        self.device = torch.device(device)
        def as_t(a, dt=torch.float32):
            return torch.as_tensor(np.ascontiguousarray(a), dtype=dt, device=self.device)
        empty = np.zeros((0,))
        width = sum(FIELDS[name].row_shape[0] for name in fields)
        self.features = as_t(np.concatenate(features) if features else np.zeros((0, width)))
        self.labels = as_t(np.concatenate(labels) if labels else np.zeros((0, 2)))
        self.grf_true = as_t(np.concatenate(truths)) if truths and all(t is not None for t in truths) else None
        self.grf_max = as_t(np.concatenate(peaks)) if peaks and all(p is not None for p in peaks) else None
        self.mode_index = as_t(np.array([lookup[m] for m in np.concatenate(modes)]) if modes else empty, torch.long)
        self.session_index = as_t(np.concatenate(session_index) if session_index else empty, torch.long)
        self.starts = as_t(np.concatenate(starts) if starts else empty, torch.long)
        self._offsets = torch.arange(history, device=self.device)

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.features.shape[0])

    def frame_index(self, windows: torch.Tensor) -> torch.Tensor:
        """(b,) window indices -> (b, H) frame indices."""
        return self.starts[windows][:, None] + self._offsets

    def gather(self, windows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Batch of windows: features (b, H, 93), labels (b, H, 2), mode (b,) of the last frame, grf_true and grf_max
        (b, H, 2) if loaded."""
        idx = self.frame_index(windows)
        batch = {"features": self.features[idx], "labels": self.labels[idx], "mode": self.mode_index[idx[:, -1]]}
        if self.grf_true is not None:
            batch["grf_true"] = self.grf_true[idx]
        if self.grf_max is not None:
            batch["grf_max"] = self.grf_max[idx]
        return batch

    def stats(self) -> dict[str, torch.Tensor]:
        """Per-frame mean/std of the features (93,) and of the labels per foot (2,), over all frames (train set);
        with ``peak``, the std of ``grf_max`` per foot (2,) too."""
        if self.num_frames < 2:
            raise ValueError("WindowSet.stats: need at least 2 frames")
        extra = {"peak_std": self.grf_max.std(0).clamp_min(1e-3)} if self.peak else {}
        return {
            **extra,
            "feature_mean": self.features.mean(0),
            "feature_std": self.features.std(0),
            "force_mean": self.labels.mean(0),
            "force_std": self.labels.std(0).clamp_min(1e-3),
        }
