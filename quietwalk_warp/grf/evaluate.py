"""Evaluation of GRF PINN checkpoints on the held-out set: paper Table I (per-foot RMSE, MAE, R^2) and plots.

Each test window contributes its last frame (the deployable, causal prediction), hard clamp max(f_raw, 0).
Metrics (paper Sec. IV-B), per foot over the N test samples: RMSE = sqrt(mean((y^ - y)^2)) [N],
MAE = mean(|y^ - y|) [N], R^2 = 1 - sum((y^ - y)^2) / sum((y - mean(y))^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .data import RATE_HZ, GRFDataset, load_dataset
from .losses import ABLATION_LABELS
from .train import load_checkpoint
from .windows import WindowSet

FEET = ("left", "right")


def grf_metrics(pred: np.ndarray, target: np.ndarray) -> dict[str, dict[str, float]]:
    """Per-foot RMSE, MAE [N] and R^2 of (N, 2) predictions vs targets; ``n`` is the sample count."""
    pred, target = np.asarray(pred, np.float64), np.asarray(target, np.float64)
    if pred.shape != target.shape or pred.ndim != 2 or pred.shape[1] != 2:
        raise ValueError(f"grf_metrics: need two (N, 2) arrays, got {pred.shape} and {target.shape}")
    out = {}
    for k, foot in enumerate(FEET):
        err = pred[:, k] - target[:, k]
        ss_tot = float(((target[:, k] - target[:, k].mean()) ** 2).sum())
        out[foot] = {
            "rmse": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
            "mae": float(np.mean(np.abs(err))) if err.size else math.nan,
            "r2": 1.0 - float((err**2).sum()) / ss_tot if ss_tot > 0 else math.nan,
            "n": int(err.size),
        }
    return out


@dataclass
class EvalResult:
    """Metrics of one checkpoint: ``overall`` and ``per_mode`` (motion mode -> metrics), plus the raw series."""

    overall: dict
    per_mode: dict[str, dict] = field(default_factory=dict)
    pred: np.ndarray | None = None  # (N, 2) [N]
    target: np.ndarray | None = None  # (N, 2) [N]
    mode: np.ndarray | None = None  # (N,) names
    session: np.ndarray | None = None  # (N,) session ids

    def to_dict(self) -> dict:
        return {"overall": self.overall, "per_mode": self.per_mode}


@torch.no_grad()
def predict_windows(model, windows: WindowSet, batch_size: int = 1024) -> np.ndarray:
    """Last-frame predictions (num_windows, 2) [N] with the hard clamp."""
    model.eval()
    preds = []
    for start in range(0, len(windows), batch_size):
        idx = torch.arange(start, min(start + batch_size, len(windows)), device=windows.device)
        out = model(windows.gather(idx)["features"], last_only=True, smooth=False)
        preds.append(out.force[:, -1].cpu())
    return torch.cat(preds).numpy() if preds else np.zeros((0, 2))


def checkpoint_split_sessions(ckpt: dict, dataset: GRFDataset, split: str) -> list:
    """The sessions of ``split``: "test" = those marked held out; "train"/"val" = the ids the checkpoint's training
    run assigned (stored in the checkpoint).

    Raises:
        ValueError: the dataset has no such session.
    """
    if split == "test":
        sessions = [s for s in dataset.sessions if s.meta.get("split") == "test"]
    else:
        ids = set(ckpt["dataset"].get(f"{split}_sessions", []))
        sessions = [s for s in dataset.sessions if s.id in ids]
    if not sessions:
        raise ValueError(f"evaluate: no {split!r} sessions in the dataset (mark held-out sessions split='test')")
    return sessions


def evaluate_checkpoint(
    checkpoint: str | Path,
    data: str | Path | GRFDataset,
    *,
    split: str = "test",
    target: str | None = None,
    device: str = "cpu",
    batch_size: int = 1024,
) -> EvalResult:
    """Metrics of a checkpoint on the sessions of ``split`` (default the held-out test sessions).

    Args:
        target: field compared against ("grf_insole" or "grf"); default the checkpoint's training label.
    """
    model, ckpt = load_checkpoint(checkpoint, device)
    dataset = data if isinstance(data, GRFDataset) else load_dataset(data, expected_rate_hz=RATE_HZ)
    target = target or ckpt["config"]["label"]
    sessions = checkpoint_split_sessions(ckpt, dataset, split)
    windows = WindowSet(sessions, history=model.config.history, label=target, motion_modes=dataset.motion_modes,
                        device=next(model.parameters()).device, fields=model.config.feature_fields)  # fmt: skip
    pred = predict_windows(model, windows, batch_size)
    last = windows.frame_index(torch.arange(len(windows), device=windows.device))[:, -1]
    truth = windows.labels[last].cpu().numpy()
    modes = np.asarray(windows.mode_names, dtype=object)[windows.mode_index[last].cpu().numpy()]
    session = np.asarray(windows.session_ids, dtype=object)[windows.session_index[last].cpu().numpy()]
    per_mode = {m: grf_metrics(pred[modes == m], truth[modes == m]) for m in windows.mode_names}
    return EvalResult(grf_metrics(pred, truth), per_mode, pred, truth, modes, session)


def format_table(results: dict[str, EvalResult], *, per_mode: bool = True) -> str:
    """Text rendering of Table I: one row per config (and per motion mode), per-foot RMSE / MAE [N] and R^2."""
    foot = "{:>8} {:>8} {:>7}"
    head = (
        f"{'Config':<16} {'mode':<10} | {foot.format('L RMSE', 'L MAE', 'L R2')} | "
        f"{foot.format('R RMSE', 'R MAE', 'R R2')} | {'N':>6}"
    )
    lines = [head, "-" * len(head)]

    def row(name, mode, m):
        L, R = m["left"], m["right"]
        return (
            f"{name:<16} {mode:<10} | {L['rmse']:8.2f} {L['mae']:8.2f} {L['r2']:7.4f} | "
            f"{R['rmse']:8.2f} {R['mae']:8.2f} {R['r2']:7.4f} | {L['n']:6d}"
        )

    for name, res in results.items():
        label = ABLATION_LABELS.get(name, name)
        lines.append(row(label, "all", res.overall))
    if per_mode:
        for name, res in results.items():
            for mode, m in res.per_mode.items():
                lines.append(row(ABLATION_LABELS.get(name, name), mode, m))
    return "\n".join(lines)


def plot_predictions(
    results: dict[str, EvalResult], out_dir: str | Path, *, seconds: float = 6.0, max_sessions: int = 8
) -> list[Path]:
    """Predicted-vs-measured plots: for the first ``max_sessions`` test sessions a time series (first ``seconds``) of
    both feet with every config overlaid, and per config a scatter of prediction vs measurement. Returns the PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    first = next(iter(results.values()))
    steps = int(seconds * RATE_HZ)
    for sid in list(dict.fromkeys(first.session.tolist()))[:max_sessions]:
        mask = first.session == sid
        fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
        t = np.arange(int(mask.sum()))[:steps] / RATE_HZ
        for k, ax in enumerate(axes):
            ax.plot(t, first.target[mask][:steps, k], color="k", lw=2.0, label="measured")
            for name, res in results.items():
                ax.plot(t, res.pred[res.session == sid][:steps, k], lw=1.0, label=ABLATION_LABELS.get(name, name))
            ax.set_ylabel(f"{FEET[k]} f_z [N]")
            ax.grid(alpha=0.3)
        axes[0].set_title(f"session {sid} ({first.mode[mask][0]})")
        axes[0].legend(fontsize=8, ncol=3)
        axes[-1].set_xlabel("time [s]")
        fig.tight_layout()
        path = out_dir / f"grf_{sid}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    for name, res in results.items():
        fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
        top = max(float(res.target.max()), float(res.pred.max()), 1.0)
        for k, ax in enumerate(axes):
            ax.scatter(res.target[:, k], res.pred[:, k], s=3, alpha=0.4)
            ax.plot([0, top], [0, top], "k--", lw=1)
            m = res.overall[FEET[k]]
            ax.set_title(f"{FEET[k]}: RMSE {m['rmse']:.1f} N, R2 {m['r2']:.3f}")
            ax.set_xlabel("measured f_z [N]")
            ax.set_ylabel("predicted f_z [N]")
        fig.suptitle(ABLATION_LABELS.get(name, name))
        fig.tight_layout()
        path = out_dir / f"scatter_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def checkpoints_in(path: str | Path) -> dict[str, Path]:
    """Checkpoints to evaluate: a file or a run folder (its best.pt), or an ablation folder with C1..C5 runs."""
    path = Path(path)
    if path.is_file():
        return {path.stem if path.stem != "best" else path.parent.name: path}
    if (path / "best.pt").is_file():
        return {path.name: path / "best.pt"}
    found = {p.parent.name: p for p in sorted(path.glob("*/best.pt"))}
    if not found:
        raise FileNotFoundError(f"no GRF checkpoint (best.pt) in {path} or its subfolders")
    return found
