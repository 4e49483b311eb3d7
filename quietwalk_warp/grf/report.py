"""Text renderings of GRF evaluation results: Table I rows (per foot RMSE / MAE [N], R^2) with breakdowns, the
landing-peak table, and the seeded Table I (mean +- std over seeds per config).

Inputs are :class:`quietwalk_warp.grf.evaluate.EvalResult` objects (duck-typed here: ``overall``, ``groups``,
``peak``, ``unseen_pairings``) keyed by run name: ``C1``, a folder name, or ``C1/seed0`` for a seeded ablation.
"""

from __future__ import annotations

import math

import numpy as np

from .losses import ABLATION_LABELS

FEET = ("left", "right")
METRICS = ("rmse", "mae", "r2")
GROUP_TAGS = {"mode": "mode", "pairing": "pair", "file": "file"}
PEAK_ROWS = {
    "label_vs_grf_max": "step-mean label vs peak",
    "mean_head_vs_grf_max": "mean head vs peak",
    "peak_head_vs_grf_max": "peak head vs peak",
    "landing_label_vs_grf_max": "landing: label vs peak",
    "landing_mean_head_vs_label": "landing: mean head vs label",
    "landing_mean_head_vs_grf_max": "landing: mean head vs peak",
    "landing_peak_head_vs_grf_max": "landing: peak head vs peak",
}
"""The landing-peak comparisons (``EvalResult.peak`` keys) and their row labels."""


def run_label(name: str) -> str:
    """Display name of a run: "C1" -> "C1 (full)", "C1/seed2" -> "C1 (full) s2", other names unchanged."""
    config, _, seed = name.partition("/")
    label = ABLATION_LABELS.get(config, config)
    return f"{label} s{seed.removeprefix('seed')}" if seed else label


def _row(name: str, group: str, m: dict, width: int) -> str:
    L, R = m["left"], m["right"]
    return (f"{name:<18} {group:<{width}} | {L['rmse']:8.2f} {L['mae']:8.2f} {L['r2']:7.4f} | "
            f"{R['rmse']:8.2f} {R['mae']:8.2f} {R['r2']:7.4f} | {L['n']:6d}")  # fmt: skip


def _header(first: str, width: int) -> list[str]:
    foot = "{:>8} {:>8} {:>7}"
    head = (f"{'Config':<18} {first:<{width}} | {foot.format('L RMSE', 'L MAE', 'L R2')} | "
            f"{foot.format('R RMSE', 'R MAE', 'R R2')} | {'N':>6}")  # fmt: skip
    return [head, "-" * len(head)]


def format_table(results: dict, *, per_mode: bool = True, breakdowns: tuple[str, ...] | None = None) -> str:
    """Table I: one "all" row per run, then its breakdown rows ("mode=...", "pair=footwear/surface", "file=...";
    a pairing absent from the run's training sessions is marked "*"). ``per_mode=False`` or ``breakdowns=()``: the
    overall rows only; ``breakdowns`` None: every breakdown each result holds."""
    if not per_mode:
        breakdowns = ()
    rows = []
    for name, res in results.items():
        rows.append((run_label(name), "all", res.overall))
    for name, res in results.items():
        for kind, groups in getattr(res, "groups", {"mode": res.per_mode}).items():
            if breakdowns is not None and kind not in breakdowns:
                continue
            unseen = set(getattr(res, "unseen_pairings", ()))
            for group, m in groups.items():
                mark = "*" if kind == "pairing" and group in unseen else ""
                rows.append((run_label(name), f"{GROUP_TAGS.get(kind, kind)}={group}{mark}", m))
    width = max([10] + [len(g) for _, g, _ in rows])
    lines = _header("group", width) + [_row(n, g, m, width) for n, g, m in rows]
    if any(getattr(res, "unseen_pairings", ()) for res in results.values()):
        lines.append("* pairing not in the run's training sessions")
    return "\n".join(lines)


def format_peak_table(results: dict) -> str:
    """The landing-peak comparisons of every run that has them (data holding ``grf_max``); "" when none has."""
    rows = [(run_label(name), PEAK_ROWS[key], res.peak[key]) for name, res in results.items()
            for key in PEAK_ROWS if key in getattr(res, "peak", {})]  # fmt: skip
    if not rows:
        return ""
    width = max(len(label) for _, label, _ in rows)
    return "\n".join(["landing peak (grf_max: the true force's max over each step's substeps)"]
                     + _header("comparison", width) + [_row(n, g, m, width) for n, g, m in rows])  # fmt: skip


def format_label_floor(results: dict) -> str:
    """The insole label's own floor (``EvalResult.label_floor``: the RMSE no force predictor can beat), one line per
    distinct value; "" when no run was scored against insole labels of data holding the true force."""
    floors = {tuple(round(res.label_floor[f], 2) for f in FEET) for res in results.values() if getattr(res, "label_floor", None)}
    return "\n".join(f"insole label floor (its noise at the true force; no predictor's RMSE goes below): "
                     f"L {left:.2f} N, R {right:.2f} N" for left, right in sorted(floors))  # fmt: skip


def summarise_seeds(results: dict) -> dict[str, dict]:
    """Mean and std (over seeds, ddof 0) of each foot's RMSE, MAE [N] and R^2 per config of seeded runs
    ("C1/seed0", "C1/seed1", ...): {config: {"seeds": [names], "left": {"rmse": {"mean", "std"}, ...}, ...}}.
    Runs without a ``/seed`` part are left out."""
    by_config: dict[str, list] = {}
    for name, res in results.items():
        config, sep, _ = name.partition("/")
        if sep:
            by_config.setdefault(config, []).append((name, res.overall))
    out = {}
    for config, runs in by_config.items():
        entry = {"seeds": [name for name, _ in runs]}
        for foot in FEET:
            entry[foot] = {}
            for metric in METRICS:
                values = np.asarray([m[foot][metric] for _, m in runs], dtype=np.float64)
                entry[foot][metric] = {"mean": float(values.mean()), "std": float(values.std())}
        out[config] = entry
    return out


def format_seed_table(summary: dict[str, dict]) -> str:
    """Table I with seeds: per config and foot, RMSE / MAE [N] and R^2 as mean +- std over its seeds."""
    if not summary:
        return ""
    cell = lambda s, digits: f"{s['mean']:.{digits}f}+-{s['std']:.{digits}f}"  # noqa: E731
    head = (f"{'Config':<14} {'seeds':>5} | {'L RMSE':>13} {'L MAE':>13} {'L R2':>15} | "
            f"{'R RMSE':>13} {'R MAE':>13} {'R R2':>15}")  # fmt: skip
    lines = [head, "-" * len(head)]
    for config, e in summary.items():
        L, R = e["left"], e["right"]
        lines.append(f"{ABLATION_LABELS.get(config, config):<14} {len(e['seeds']):>5} | "
                     f"{cell(L['rmse'], 2):>13} {cell(L['mae'], 2):>13} {cell(L['r2'], 4):>15} | "
                     f"{cell(R['rmse'], 2):>13} {cell(R['mae'], 2):>13} {cell(R['r2'], 4):>15}")  # fmt: skip
    worst = max(summary, key=lambda c: np.mean([summary[c][f]["rmse"]["mean"] for f in FEET]))
    if not math.isnan(summary[worst]["left"]["rmse"]["mean"]):
        lines.append(f"worst mean RMSE: {ABLATION_LABELS.get(worst, worst)}")
    return "\n".join(lines)
