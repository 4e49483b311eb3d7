"""Figures of the paper protocol (matplotlib, PNG + SVG): MNL/PNL bars per floor (Fig. 6), footwear x floor heat maps
(Fig. 7), a GRF-vs-time overlay of policies at one cell, and the trade-off of an alpha sweep (from one run's
policies, or from several runs' JSON files: :func:`merge_results`)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..io import atomic_write

_LABEL = {"barefoot": "barefoot", "skate_shoe": "skate shoe", "sneaker": "sneaker", "high_heel": "high heel",
          "concrete": "concrete", "carpet": "carpet", "wood": "wood", "yoga_mat": "yoga mat"}  # fmt: skip


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> list[Path]:
    out = []
    for ext in ("png", "svg"):
        p = path.with_suffix(f".{ext}")
        atomic_write(p, lambda tmp, ext=ext: fig.savefig(tmp, dpi=130, format=ext, bbox_inches="tight"))
        out.append(p)
    _plt().close(fig)
    return out


def _fell(stats: dict, cell: str) -> bool:
    """Every trial of the cell fell (its noise is not scored)."""
    return ((stats.get(cell, {}).get("fall_rate") or {}).get("mean") or 0.0) >= 1.0


def _cell(stats: dict, cell: str, key: str) -> tuple[float, float]:
    s = stats.get(cell, {}).get(key) or {}
    m, sd = s.get("mean"), s.get("std")
    return (np.nan if m is None else float(m)), (0.0 if sd is None else float(sd))


def _trials(result: dict) -> int:
    """Trials per cell (for the captions)."""
    for p in result["policies"].values():
        for st in p["cells"].values():
            return int((st.get("fall_rate") or {}).get("n") or 0)
    return 0


def noise_by_floor(result: dict, path: str | Path, *, footwear: str = "barefoot") -> list[Path]:
    """Fig. 6: MNL and PNL [dBA] per floor, one bar per policy, error bars = std over trials."""
    plt = _plt()
    pols = list(result["policies"])
    floors = [c.split("/")[1] for c in next(iter(result["policies"].values()))["cells"] if c.startswith(footwear + "/")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    width = 0.8 / max(len(pols), 1)
    x = np.arange(len(floors))
    for ax, key, title in zip(axes, ("mnl_dba", "pnl_dba"), ("mean noise level (MNL)", "peak noise level (PNL)")):
        lo = np.inf
        for i, name in enumerate(pols):
            st = result["policies"][name]["cells"]
            vals = [_cell(st, f"{footwear}/{f}", key) for f in floors]
            m, sd = np.array([v[0] for v in vals]), np.array([v[1] for v in vals])
            xs = x + (i - (len(pols) - 1) / 2) * width
            bars = ax.bar(xs, m, width, yerr=sd, capsize=3, label=name)
            # beyond three policies the values stand upright (side by side they overlap their neighbours')
            ax.bar_label(bars, labels=["" if not np.isfinite(v) else f"{v:.1f}" for v in m], padding=2,
                         fontsize=7 if len(pols) <= 3 else 6, rotation=0 if len(pols) <= 3 else 90)  # fmt: skip
            for xi, f in zip(xs, floors):
                if _fell(st, f"{footwear}/{f}"):
                    ax.annotate("fell", (xi, 0), xycoords=("data", "axes fraction"), xytext=(0, 4),
                                textcoords="offset points", ha="center", fontsize=7, color="tab:red")  # fmt: skip
            lo = min(lo, np.nanmin(m - sd) if np.isfinite(m).any() else lo)
        ax.set_xticks(x, [_LABEL.get(f, f) for f in floors])
        ax.set_xlim(-0.5, len(floors) - 0.5)  # NaN bars (cells where every trial fell) set no limits
        ax.set_ylabel(f"{key[:3].upper()} [dBA]")
        ax.set_title(f"{title}, {_LABEL.get(footwear, footwear)}")
        if np.isfinite(lo):
            ax.set_ylim(bottom=max(0.0, lo - 10.0))
        else:
            ax.set_ylim(0.0, 100.0)
        ax.grid(axis="y", alpha=0.3)
        ax.margins(y=0.12)  # headroom for the upright labels
    # one legend below both panels: inside an axis it covered the bars of a quiet floor
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, title="policy", fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.0),
               ncol=min(len(pols), 7))  # fmt: skip
    fig.suptitle(f"Simulated footstep noise at 1.2 m/s (relative levels, uncalibrated); bars: mean over the trials "
                 f"that did not fall ({_trials(result)} per cell), error bars: std", fontsize=10)  # fmt: skip
    fig.tight_layout()
    return _save(fig, Path(path))


def noise_heatmaps(result: dict, policy: str, path: str | Path) -> list[Path]:
    """Fig. 7: MNL and PNL [dBA] of one policy over footwear (rows) x floor (columns), values written in the cells
    ("fell" where every trial fell: their noise is not scored)."""
    plt = _plt()
    st = result["policies"][policy]["cells"]
    fws = list(dict.fromkeys(c.split("/")[0] for c in st))
    fls = list(dict.fromkeys(c.split("/")[1] for c in st))
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 4.6), layout="constrained")
    for i, (ax, key) in enumerate(zip(axes, ("mnl_dba", "pnl_dba"))):
        grid = np.array([[_cell(st, f"{fw}/{fl}", key)[0] for fl in fls] for fw in fws])
        im = ax.imshow(grid, cmap="magma", aspect="auto")
        for (r, c), v in np.ndenumerate(grid):
            if np.isfinite(v):
                bright = np.isfinite(grid).any() and v > np.nanmean(grid)
                ax.text(c, r, f"{v:.1f}", ha="center", va="center", fontsize=9, color="black" if bright else "white")
            else:  # blank: every trial fell (noise is scored on walks only), or not measured
                ax.text(c, r, "fell" if _fell(st, f"{fws[r]}/{fls[c]}") else "–", ha="center", va="center",
                        fontsize=9, color="tab:red")  # fmt: skip
        ax.set_xticks(range(len(fls)), [_LABEL.get(f, f) for f in fls])
        ax.set_yticks(range(len(fws)), [_LABEL.get(f, f) for f in fws])
        ax.set_xlabel("floor")
        if i == 0:
            ax.set_ylabel("footwear")
        ax.set_title(f"{key[:3].upper()} [dBA] of {policy}")
        fig.colorbar(im, ax=ax, label=f"{key[:3].upper()} [dBA]")
    fig.suptitle(f"Footwear x floor at 1.2 m/s (simulated, relative levels; mean over the trials that did "
                 f"not fall, {_trials(result)} per cell)", fontsize=10)  # fmt: skip
    return _save(fig, Path(path))


def grf_overlay(runs: dict, path: str | Path, *, cell: str = "barefoot/concrete", seconds: float = 1.5) -> list[Path]:
    """True vertical GRF [N] vs time [s] of both feet (one panel each) at one cell (trial 0), one line per policy
    (solid, dashed, ...: identical policies stay visible), over the last ``seconds`` of the rollout: the 500 Hz
    substeps where the run recorded them (``CellRun.substeps``), else the max over each 20 ms step's substeps."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.6), sharex=True, layout="constrained")
    styles, rate = ("-", "--", ":", "-."), set()
    for i, (name, run) in enumerate(runs.items()):
        names = [c.name for c in run.cells]
        if cell not in names:
            continue
        w = names.index(cell) * run.trials
        if run.substeps is not None:
            g, dt = run.substeps["grf_500hz"][:, w], float(run.substeps["sim_dt"])
            rate.add("500 Hz substeps")
        elif run.arrays is not None:
            g, dt = run.arrays["grf_max"][:, w], float(run.env_config["sim_dt"] * run.env_config["decimation"])
            rate.add("max over the 500 Hz substeps of each 20 ms step")
        else:
            continue
        k = min(len(g), int(round(seconds / dt)))
        t = (np.arange(len(g)) + 1)[-k:] * dt  # sample i ends at (i + 1) dt
        for foot, ax in enumerate(axes):
            ax.plot(t, g[-k:, foot], styles[i % len(styles)], lw=1.3, label=name)
    for foot, ax in enumerate(axes):
        ax.set_ylabel(f"{('left', 'right')[foot]} foot\nvertical GRF [N]")
        ax.grid(alpha=0.3)
        ax.legend(title="policy", fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time since the start of the rollout [s]")
    where = cell.replace("/", " on ").replace("_", " ")
    fig.suptitle(f"True GRF at {where}, 1.2 m/s, trial 0 ({'; '.join(sorted(rate)) or 'no recording'})", fontsize=10)
    return _save(fig, Path(path))


TRADEOFF_KEYS = {"mnl_dba": "MNL [dBA]", "pnl_dba": "PNL [dBA]", "landing_force_n": "landing force [N]",
                 "peak_grf_n": "peak GRF, 500 Hz [N]"}  # fmt: skip
"""Quietness measures of the trade-off plot (y axes), plotted where the results hold them."""


def _floor_means(result: dict, name: str, footwear: str) -> tuple[float, dict[str, float]]:
    """(velocity error [m/s], {TRADEOFF_KEYS key: value}) of one policy, means over the floors at ``footwear``."""
    if name not in result["policies"]:
        raise ValueError(f"alpha trade-off: no policy {name!r} in the results")
    st = result["policies"][name]["cells"]
    cells = [c for c in st if c.startswith(footwear + "/")]
    if not cells:
        raise ValueError(f"alpha trade-off: policy {name!r} has no {footwear}/... cell")
    mean = lambda k: float(np.nanmean([_cell(st, c, k)[0] for c in cells]))  # noqa: E731
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN mean: a measure the result lacks
        return mean("mean_velocity_error_m_s"), {k: mean(k) for k in TRADEOFF_KEYS}


def alpha_tradeoff(result: dict, alphas: dict[str, float], path: str | Path, *, footwear: str = "barefoot",
                   controls: tuple[str, ...] = (), excluded: tuple[str, ...] = ()) -> list[Path]:  # fmt: skip
    """The alpha sweep: noise (MNL, PNL [dBA]) and impact (landing force, peak GRF [N]) against the velocity
    tracking error [m/s], one panel each, one point per policy (means over the floors at ``footwear``), joined in
    order of alpha and labelled with it. ``controls`` (policy names: D1-continued, the oracle, the contact-velocity
    baseline) are drawn apart as labelled squares, so D2 is seen against them; ``excluded`` sweep points (those the
    pick rule rejects, e.g. a quiet shuffle) are drawn hollow. ``result`` is ``protocols.evaluate``'s or
    :func:`merge_results`' dict."""
    plt = _plt()
    pts = [(name, a, *_floor_means(result, name, footwear)) for name, a in sorted(alphas.items(), key=lambda kv: kv[1])]
    ctl = [(name, *_floor_means(result, name, footwear)) for name in controls if name not in alphas]
    keys = [k for k in TRADEOFF_KEYS if any(np.isfinite(p[3][k]) for p in pts)]
    if not keys:
        raise ValueError("alpha trade-off: the results hold none of " + ", ".join(TRADEOFF_KEYS))
    cols = min(2, len(keys))  # noise on the first row, impact on the second
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.8 * rows), layout="constrained", squeeze=False)
    for ax in axes.flat[len(keys) :]:
        ax.set_visible(False)
    for ax, key in zip(axes.flat, keys):
        xs, ys = [p[2] for p in pts], [p[3][key] for p in pts]
        ax.plot(xs, ys, "-", color="tab:blue")
        for name, a, x, m in pts:
            out = name in excluded
            ax.plot(x, m[key], "o", ms=7, color="tab:blue", mfc="white" if out else "tab:blue")
            ax.annotate(f"α={a:g} ({name}{', out' if out else ''})", (x, m[key]), textcoords="offset points",
                        xytext=(6, 4), fontsize=8)  # fmt: skip
        for j, (name, x, m) in enumerate(ctl):
            ax.plot(x, m[key], "s", ms=7, color=f"C{(j + 1) % 10}")
            ax.annotate(name, (x, m[key]), textcoords="offset points", xytext=(6, -10), fontsize=8,
                        color=f"C{(j + 1) % 10}")  # fmt: skip
        ax.set_xlabel("velocity tracking error [m/s]")
        ax.set_ylabel(TRADEOFF_KEYS[key])
        ax.margins(x=0.25, y=0.2)
        ax.grid(alpha=0.3)
    what = "the α sweep" + (" and the controls (squares)" if ctl else "") + (", hollow: ruled out" if excluded else "")
    fig.suptitle(f"Quietness vs tracking over {what} ({footwear.replace('_', ' ')}, mean over floors; lower left is "
                 "better)", fontsize=10)  # fmt: skip
    return _save(fig, Path(path))


def merge_results(paths) -> tuple[dict, dict[str, float]]:
    """Paper-protocol results from ``quietwalk eval`` JSON files (``paper.json``) as one ``{"policies": {name:
    {"cells": ...}}}`` dict, and {name: alpha} of the policies whose JSON records an alpha. A name seen in two files
    is prefixed with the file's folder name.

    Raises:
        ValueError: a file that is not a paper-protocol result.
    """
    import json

    merged, alphas = {"protocol": "paper", "policies": {}}, {}
    for path in map(Path, paths):
        js = json.loads(path.read_text())
        if js.get("protocol") != "paper" or "policies" not in js:
            raise ValueError(f"{path}: not a `quietwalk eval --protocol paper` JSON (protocol {js.get('protocol')!r})")
        for name, p in js["policies"].items():
            key = name if name not in merged["policies"] else f"{path.parent.name}/{name}"
            merged["policies"][key] = p
            if p.get("alpha") is not None:
                alphas[key] = float(p["alpha"])
    return merged, alphas
