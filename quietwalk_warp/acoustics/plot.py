"""Level-vs-time figure of one world: L_AF(t) per microphone with MNL / PNL marked, L_ZF(t) faint."""

from __future__ import annotations

import os

import numpy as np

from ..io import atomic_write
from .measure import MIC_NAMES
from .synthesis import LevelCurve

__all__ = ["plot_levels"]


def plot_levels(curve: LevelCurve, path: str | os.PathLike, *, title: str = "", floor_db: float | None = None):
    """Write a PNG (or any matplotlib format by suffix) of ``curve``; returns the path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t = curve.time_s + curve.t0_s
    finite = curve.laf_db[np.isfinite(curve.laf_db)]
    if floor_db is None:
        floor_db = (float(finite.max()) - 60.0) if finite.size else 0.0
    fig, ax = plt.subplots(figsize=(10, 4), dpi=120)
    colors = ("tab:blue", "tab:red")
    for m, name in enumerate(MIC_NAMES):
        ax.plot(t, np.maximum(curve.lzf_db[m], floor_db), color=colors[m], alpha=0.25, lw=0.8)
        ax.plot(t, np.maximum(curve.laf_db[m], floor_db), color=colors[m], lw=1.2,
                label=f"{name}: MNL {curve.mnl_db[m]:.1f} / PNL {curve.pnl_db[m]:.1f} dBA")  # fmt: skip
        if np.isfinite(curve.mnl_db[m]):
            ax.axhline(curve.mnl_db[m], color=colors[m], ls="--", lw=0.8)
            ax.axhline(curve.pnl_db[m], color=colors[m], ls=":", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("level [dB re 20 uPa]")
    ax.set_title(title or "L_AF(t) (solid), L_ZF(t) (faint); MNL dashed, PNL dotted")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_ylim(bottom=floor_db)
    fig.tight_layout()
    suffix = os.path.splitext(str(path))[1].lstrip(".") or "png"
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format=suffix))
    finally:
        plt.close(fig)
