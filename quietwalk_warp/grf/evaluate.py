"""Evaluation of GRF PINN checkpoints: paper Table I (per-foot RMSE, MAE, R^2), breakdowns, landing peaks, plots.

Each evaluated window contributes its last frame (the deployable, causal prediction), hard clamp max(f_raw, 0).
Metrics (paper Sec. IV-B), per foot over the N samples: RMSE = sqrt(mean((y^ - y)^2)) [N], MAE = mean(|y^ - y|) [N],
R^2 = 1 - sum((y^ - y)^2) / sum((y - mean(y))^2). Breakdowns: per motion mode, per footwear x floor pairing (marked
when the checkpoint's training sessions never had it), per dataset file. Where the data hold ``grf_max`` (the true
force's max over each step's substeps), the landing peak is scored too: the step-mean head against it (what the
paper's critic tells the impact reward about a peak), the peak head if the model has one, and both at landing
steps only (the touchdown step, where the force rises through the contact threshold, and the step after it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .data import RATE_HZ, GRFDataset, load_dataset
from .report import format_seed_table, format_table, run_label, summarise_seeds  # noqa: F401 (re-exported)
from .train import load_checkpoint
from .windows import WindowSet, session_pairing

FEET = ("left", "right")
EVAL_SPLITS = ("test", "val", "train", "all")
BREAKDOWNS = ("mode", "pairing", "file")
LANDING_THRESHOLD_N = 20.0
"""[N] a foot lands at the step its force first exceeds this (the loss's contact threshold)."""


def grf_metrics(pred: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """Per-foot RMSE, MAE [N] and R^2 of (N, 2) predictions vs targets; ``n`` is the sample count. ``mask`` (N, 2)
    bool: each foot's metrics over its own selected samples only (e.g. its landing steps)."""
    pred, target = np.asarray(pred, np.float64), np.asarray(target, np.float64)
    if pred.shape != target.shape or pred.ndim != 2 or pred.shape[1] != 2:
        raise ValueError(f"grf_metrics: need two (N, 2) arrays, got {pred.shape} and {target.shape}")
    mask = np.ones(pred.shape, bool) if mask is None else np.asarray(mask, bool)
    out = {}
    for k, foot in enumerate(FEET):
        y, err = target[mask[:, k], k], pred[mask[:, k], k] - target[mask[:, k], k]
        ss_tot = float(((y - y.mean()) ** 2).sum()) if y.size else 0.0
        out[foot] = {
            "rmse": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
            "mae": float(np.mean(np.abs(err))) if err.size else math.nan,
            "r2": 1.0 - float((err**2).sum()) / ss_tot if ss_tot > 0 else math.nan,
            "n": int(err.size),
        }
    return out


@dataclass
class EvalResult:
    """Metrics of one checkpoint on one split, and the per-window series they come from (last frames, N windows).

    ``groups``: breakdown name ("mode", "pairing", "file") -> group -> metrics; ``peak``: the landing-peak metrics
    (empty when the data hold no ``grf_max``); ``unseen_pairings``: pairings absent from the training sessions."""

    overall: dict
    per_mode: dict[str, dict] = field(default_factory=dict)
    pred: np.ndarray | None = None  # (N, 2) [N]
    target: np.ndarray | None = None  # (N, 2) [N]
    mode: np.ndarray | None = None  # (N,) names
    session: np.ndarray | None = None  # (N,) session ids
    groups: dict[str, dict[str, dict]] = field(default_factory=dict)
    peak: dict[str, dict] = field(default_factory=dict)
    unseen_pairings: list[str] = field(default_factory=list)
    split: str = "test"
    label_floor: dict[str, float] = field(default_factory=dict)  # foot -> RMSE [N] no predictor can beat

    def to_dict(self) -> dict:
        out = {"split": self.split, "overall": self.overall, "per_mode": self.per_mode}
        out.update({f"per_{name}": groups for name, groups in self.groups.items() if name != "mode"})
        if self.unseen_pairings:
            out["pairings_not_in_training"] = self.unseen_pairings
        if self.peak:
            out["peak"] = self.peak
        if self.label_floor:
            out["label_floor_rmse"] = self.label_floor
        return out


@torch.no_grad()
def predict_windows(model, windows: WindowSet, batch_size: int = 1024) -> tuple[np.ndarray, np.ndarray | None]:
    """Last-frame predictions with the hard clamp: step-mean forces (num_windows, 2) [N] and, for a model with a peak
    head, the within-step peaks (num_windows, 2) [N] (else None)."""
    model.eval()
    preds, peaks = [], []
    for start in range(0, len(windows), batch_size):
        idx = torch.arange(start, min(start + batch_size, len(windows)), device=windows.device)
        out = model(windows.gather(idx)["features"], last_only=True, smooth=False)
        preds.append(out.force[:, -1].cpu())
        if out.peak is not None:
            peaks.append(out.peak[:, -1].cpu())
    pred = torch.cat(preds).numpy() if preds else np.zeros((0, 2))
    return pred, (torch.cat(peaks).numpy() if peaks else None)


def checkpoint_split_sessions(ckpt: dict, dataset: GRFDataset, split: str) -> list:
    """The sessions of ``split``: "test" = those marked held out; "train"/"val" = the ids the checkpoint's training
    run assigned (stored in the checkpoint); "all" = every session of the dataset, whatever its metadata says (a new
    file evaluated whole).

    Raises:
        ValueError: an unknown split, or the dataset has no such session.
    """
    if split not in EVAL_SPLITS:
        raise ValueError(f"evaluate: split must be one of {EVAL_SPLITS}, got {split!r}")
    if split == "all":
        sessions = list(dataset.sessions)
    elif split == "test":
        sessions = [s for s in dataset.sessions if s.meta.get("split") == "test"]
    else:
        ids = set(ckpt["dataset"].get(f"{split}_sessions", []))
        sessions = [s for s in dataset.sessions if s.id in ids]
    if not sessions:
        hint = " (mark held-out sessions split='test', or evaluate the whole file with --split all)"
        raise ValueError(f"evaluate: no {split!r} sessions in the dataset{hint if split == 'test' else ''}")
    return sessions


def session_file(dataset: GRFDataset, session_id: str) -> str:
    """The name of the file a session came from (datasets read as one prefix ids with ``<file index>:``)."""
    sources = dataset.meta.get("sources")
    prefix, sep, _ = session_id.partition(":")
    if sources and sep and prefix.isdigit() and int(prefix) < len(sources):
        return Path(str(sources[int(prefix)].get("file", prefix))).name
    return str(dataset.meta.get("file", "-"))


def training_pairings(ckpt: dict, dataset: GRFDataset) -> set[str] | None:
    """The footwear x floor pairings of the checkpoint's training sessions: stored in newer checkpoints, else looked
    up by session id in ``dataset`` (None when neither tells)."""
    stored = ckpt.get("dataset", {}).get("train_pairings")
    if stored is not None:
        return set(stored)
    ids = set(ckpt.get("dataset", {}).get("train_sessions", []))
    found = {session_pairing(s.meta) for s in dataset.sessions if s.id in ids}
    return found or None


def landing_mask(force: np.ndarray, session: np.ndarray, threshold: float = LANDING_THRESHOLD_N) -> np.ndarray:
    """(N, 2) bool: the touchdown step of each foot (force rises through ``threshold`` [N] from the previous step of
    the same session) and the step after it. ``force`` (N, 2) [N] and ``session`` (N,) are in time order."""
    force = np.asarray(force)
    same = np.zeros(len(force), bool)
    same[1:] = session[1:] == session[:-1]
    touch = np.zeros(force.shape, bool)
    touch[1:] = (force[1:] > threshold) & (force[:-1] <= threshold) & same[1:, None]
    after = np.zeros_like(touch)
    after[1:] = touch[:-1] & same[1:, None]
    return touch | after


def insole_label_rmse_floor(sessions: list, draws: int = 32, seed: int = 0) -> dict[str, float]:
    """Per foot, the RMSE against insole labels that no predictor of the force can go below (``insole_label_floor``:
    the label's spread over insole draws at the session's true force), over every step of ``sessions``."""
    from .insole import insole_label_floor

    rng = np.random.default_rng(seed)
    floor = np.concatenate([insole_label_floor(s.arrays["grf"], rng, draws=draws) for s in sessions])
    return {foot: float(np.sqrt(floor[:, i].mean())) for i, foot in enumerate(("left", "right"))}


def evaluate_checkpoint(
    checkpoint: str | Path,
    data: str | Path | GRFDataset,
    *,
    split: str = "test",
    target: str | None = None,
    device: str = "cpu",
    batch_size: int = 1024,
    breakdowns: tuple[str, ...] = BREAKDOWNS,
) -> EvalResult:
    """Metrics of a checkpoint on the sessions of ``split`` (default the held-out test sessions; "all": every one).

    Args:
        target: field compared against ("grf_insole" or "grf"); default the checkpoint's training label.
        breakdowns: which of ``BREAKDOWNS`` to compute (per mode is always computed).
    """
    unknown = sorted(set(breakdowns) - set(BREAKDOWNS))
    if unknown:
        raise ValueError(f"evaluate: unknown breakdown(s) {unknown}; known: {list(BREAKDOWNS)}")
    model, ckpt = load_checkpoint(checkpoint, device)
    dataset = data if isinstance(data, GRFDataset) else load_dataset(data, expected_rate_hz=RATE_HZ)
    target = target or ckpt["config"]["label"]
    sessions = checkpoint_split_sessions(ckpt, dataset, split)
    windows = WindowSet(sessions, history=model.config.history, label=target, motion_modes=dataset.motion_modes,
                        device=next(model.parameters()).device, fields=model.config.feature_fields)  # fmt: skip
    pred, peak_pred = predict_windows(model, windows, batch_size)
    last = windows.frame_index(torch.arange(len(windows), device=windows.device))[:, -1]
    truth = windows.labels[last].cpu().numpy()
    modes = np.asarray(windows.mode_names, dtype=object)[windows.mode_index[last].cpu().numpy()]
    session = np.asarray(windows.session_ids, dtype=object)[windows.session_index[last].cpu().numpy()]
    per_mode = {m: grf_metrics(pred[modes == m], truth[modes == m]) for m in windows.mode_names}
    result = EvalResult(grf_metrics(pred, truth), per_mode, pred, truth, modes, session, split=split)
    result.groups["mode"] = per_mode
    by_id = {s.id: s for s in sessions}
    keys = {"pairing": lambda sid: session_pairing(by_id[sid].meta), "file": lambda sid: session_file(dataset, sid)}
    for name in breakdowns:
        if name == "mode" or (name == "file" and not dataset.meta.get("sources")):
            continue
        lookup = {sid: keys[name](sid) for sid in windows.session_ids}
        label = np.asarray([lookup[sid] for sid in session], dtype=object)
        names = sorted(set(lookup.values()))
        result.groups[name] = {g: grf_metrics(pred[label == g], truth[label == g]) for g in names}
    if target == "grf_insole" and all("grf" in s.arrays for s in sessions):
        # the same for every checkpoint scored on these sessions (eval-grf of a Table I folder): once per dataset
        memo = dataset.__dict__.setdefault("_label_floor", {})
        key = tuple(s.id for s in sessions)
        if key not in memo:
            memo[key] = insole_label_rmse_floor(sessions)
        result.label_floor = dict(memo[key])
    seen = training_pairings(ckpt, dataset)
    if seen is not None and "pairing" in result.groups:
        result.unseen_pairings = sorted(set(result.groups["pairing"]) - seen)
    if windows.grf_max is not None:
        peak_truth = windows.grf_max[last].cpu().numpy()
        landing = landing_mask(peak_truth, session)
        result.peak = {"label_vs_grf_max": grf_metrics(truth, peak_truth),
                       "mean_head_vs_grf_max": grf_metrics(pred, peak_truth),
                       "landing_label_vs_grf_max": grf_metrics(truth, peak_truth, landing),
                       "landing_mean_head_vs_grf_max": grf_metrics(pred, peak_truth, landing),
                       "landing_mean_head_vs_label": grf_metrics(pred, truth, landing)}  # fmt: skip
        if peak_pred is not None:
            result.peak["peak_head_vs_grf_max"] = grf_metrics(peak_pred, peak_truth)
            result.peak["landing_peak_head_vs_grf_max"] = grf_metrics(peak_pred, peak_truth, landing)
    return result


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
                ax.plot(t, res.pred[res.session == sid][:steps, k], lw=1.0, label=run_label(name))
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
        fig.suptitle(run_label(name))
        fig.tight_layout()
        path = out_dir / f"scatter_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def checkpoints_in(path: str | Path) -> dict[str, Path]:
    """Checkpoints to evaluate: a file or a run folder (its best.pt), an ablation folder with C1..C5 runs, or a seeded
    ablation folder (``<config>/seed<k>/best.pt``, named ``<config>/seed<k>``)."""
    path = Path(path)
    if path.is_file():
        return {path.stem if path.stem != "best" else path.parent.name: path}
    if (path / "best.pt").is_file():
        return {path.name: path / "best.pt"}
    found = {p.parent.name: p for p in sorted(path.glob("*/best.pt"))}
    found.update({f"{p.parent.parent.name}/{p.parent.name}": p for p in sorted(path.glob("*/seed*/best.pt"))})
    if not found:
        raise FileNotFoundError(f"no GRF checkpoint (best.pt) in {path} or its subfolders")
    return found
