"""D2 from its alpha sweep, and the critic-exploitation check (issue: QuietWalk itself, paper Sec. III-C).

* ``pick_d2``: the stated rule that picks D2 among the sweep's policies from one ``quietwalk eval --protocol paper``
  JSON (D1 and the sweep evaluated together, so every policy meets the same cells and seeds), or from several under
  other seeds (``pool_evaluations``: a reduction must hold under each seed, so that one within the evaluation's
  noise does not pick D2; D2 round 5's two seeds agreed within 2 % of the peak and 0.1 dB);
* ``critic_exploitation``: from a run's training history (``Trainer.history`` rows), whether the frozen predictor's
  impact fell while the true force did not (the policy found states where its critic under-predicts);
* ``closed_loop_check``: the predictor's RMSE on D2's own rollouts against its held-out RMSE (the target: <= 1.5 x).

``quietwalk d2 pick`` and ``quietwalk d2 critic`` print these as JSON (``--json -``: alone on stdout);
``quietwalk d2 phases`` rolls policies out and prints the critic's error per contact phase (``eval.critic``); the
command lines are ``eval.d2_commands``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .gait import judge_gait
from .suite import describe_gait_failures

MAX_TRACKING_RATIO = 1.1
"""D2's velocity error may be at most this many times D1's (the issue's tracking target)."""
MAX_RMSE_RATIO = 1.5
"""The predictor's closed-loop RMSE on D2's rollouts may be at most this many times its held-out RMSE."""
IMPACT_METRICS = {"peak_grf_max_bw": "relative", "peak_grf_bw": "relative", "landing_force_n": "relative",
                  "touchdown_speed_m_s": "relative", "mnl_dba": "db", "pnl_dba": "db"}  # fmt: skip
"""Impact measures ``pick_d2`` can rank by (lower is quieter): a relative reduction 1 - x / x_D1 for forces and speeds,
a difference x_D1 - x [dB] for the noise levels."""
PICK_RULE = (
    "Among the sweep's policies whose velocity error (mean over the footwear's floors, 1.2 m/s forward) is at most "
    "1.1 x D1's, whose fall rate is at most D1's and whose gait is inside eval.gait.GAIT_RANGES on every floor, D2 is "
    "the one with the largest impact reduction against D1 (default: the peak true GRF per step at 500 Hz, "
    "peak_grf_max_bw); a tie goes to the smaller alpha. No eligible policy (or none quieter than D1): no D2. Given "
    "several evaluations (the same policies under other seeds), the numbers are their means and a candidate must be "
    "quieter than D1 in every one of them: a reduction whose sign changes with the seed is evaluation noise. Given "
    "recipes (the same configuration under several training seeds), the rule picks a recipe: every one of its seeds "
    "must pass, its reduction is their mean, and D2 is its seed nearest that mean (the recipe's representative, not "
    "its luckiest seed); a policy in no recipe is a recipe of one seed."
)


# ----------------------------------------------------------------------------------------------------- the sweep
def _cells(result: dict, policy: str, footwear: str | None) -> dict[str, dict]:
    if policy not in result.get("policies", {}):
        raise ValueError(f"policy {policy!r} is not in the evaluation; it has {sorted(result.get('policies', {}))}")
    cells = result["policies"][policy]["cells"]
    picked = {c: s for c, s in cells.items() if footwear is None or c.startswith(footwear + "/")}
    if not picked:
        raise ValueError(f"policy {policy!r}: no {footwear} cells in the evaluation (cells: {sorted(cells)})")
    return picked


def pool_evaluations(results: list[dict]) -> dict:
    """Several paper-protocol evaluations of the same policies and cells (other ``--seed``s) as one: each cell's
    statistic is the mean of the evaluations' means, its ``std`` the spread between them (the evaluation noise a
    single run's trial std does not show), ``n`` the trials summed. One evaluation is returned as it is."""
    if len(results) == 1:
        return results[0]
    first = results[0]
    for i, r in enumerate(results[1:], start=2):
        if set(r.get("policies", {})) != set(first.get("policies", {})):
            raise ValueError(f"evaluation {i}: policies {sorted(r.get('policies', {}))} differ from the first's "
                             f"{sorted(first.get('policies', {}))}")  # fmt: skip
    pooled = {"protocol": first.get("protocol"), "policies": {},
              "config": {"pooled_evaluations": [r.get("config", {}) for r in results]}}  # fmt: skip
    for name, pol in first["policies"].items():
        cells = {}
        for cell, stats in pol["cells"].items():
            per = [r["policies"][name]["cells"].get(cell) for r in results]
            if any(p is None for p in per):
                raise ValueError(f"policy {name!r}: cell {cell!r} is missing from an evaluation; pool only "
                                 "evaluations of the same footwear and floors")  # fmt: skip
            out = {}
            for key in stats:
                means = [_mean(p, key) for p in per]
                if not all(isinstance((p.get(key) or {}).get("mean"), (int, float)) for p in per):
                    continue  # vector statistics (achieved velocity) are not pooled
                out[key] = {"mean": float(np.mean(means)), "std": float(np.std(means)),
                            "n": int(sum((p.get(key) or {}).get("n", 0) for p in per))}  # fmt: skip
            cells[cell] = out
        pooled["policies"][name] = {**{k: v for k, v in pol.items() if k != "cells"}, "cells": cells}
    return pooled


def _mean(stats: dict, key: str) -> float:
    s = stats.get(key) or {}
    m = s.get("mean")
    return float("nan") if m is None or isinstance(m, list) else float(m)


def policy_row(result: dict, policy: str, *, footwear: str | None = "barefoot",
               metric: str = "peak_grf_max_bw") -> dict:  # fmt: skip
    """One policy's numbers over ``footwear``'s cells (None: every cell): the impact ``metric``, the velocity error
    [m/s] and fall rate (means over the cells), and the gait judged per cell (``eval.gait.judge_gait`` on the cell
    means). ``result``: ``quietwalk eval --protocol paper``'s JSON (or ``protocols.evaluate``'s result)."""
    if metric not in IMPACT_METRICS:
        raise ValueError(f"metric: expected one of {sorted(IMPACT_METRICS)}, got {metric!r}")
    cells = _cells(result, policy, footwear)
    gait_failed = []
    for name, stats in cells.items():
        summary = {k: _mean(stats, k) for k in stats}
        judged = judge_gait(summary, standing=False)
        # each failure with its value and the range it missed ("torso_tilt_rms_rad 0.103 outside 0-0.1")
        gait_failed += [f"{name}: {describe_gait_failures({'gait': summary, 'judged': {'gait_failed': [k]}})}"
                        for k, ok in judged["checks"].items() if not ok]  # fmt: skip
    mean = lambda key: _nanmean([_mean(s, key) for s in cells.values()])  # noqa: E731
    return {"impact": mean(metric), "velocity_error_m_s": mean("mean_velocity_error_m_s"), "fall_rate": mean("fall_rate"),
            "gait_pass": not gait_failed, "gait_failed": gait_failed, "cells": sorted(cells)}  # fmt: skip


def _nanmean(values) -> float:
    """The mean of the finite values; NaN if there is none (np.nanmean warns there)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _versus(row: dict, ref: dict, kind: str) -> tuple[float, float]:
    """``row`` against ``ref`` (``policy_row``s): the impact reduction (> 0: ``row`` is quieter; a fraction for a
    "relative" metric, dB for "db") and the ratio of their velocity errors."""
    reduction = (1.0 - row["impact"] / ref["impact"]) if kind == "relative" else ref["impact"] - row["impact"]
    ratio = row["velocity_error_m_s"] / ref["velocity_error_m_s"] if ref["velocity_error_m_s"] > 0 else math.inf
    return reduction, ratio


def pick_d2(result: dict | list[dict], *, d1: str, alphas: dict[str, float], footwear: str | None = "barefoot",
            metric: str = "peak_grf_max_bw", max_tracking_ratio: float = MAX_TRACKING_RATIO,
            recipes: dict[str, list[str]] | None = None) -> dict:  # fmt: skip
    """D2 from an alpha sweep by ``PICK_RULE``.

    Args:
        result: the paper protocol's evaluation of D1 and every sweep policy (one ``quietwalk eval`` call), or a
            list of such evaluations under other seeds (``pool_evaluations``; each candidate must then be quieter
            than D1 in every one).
        d1: D1's policy name in ``result``; alphas: {sweep policy name: its final alpha [1/N^2 per s]}.
        footwear: the cells judged (the issue's targets: barefoot on the four floors); metric: ``IMPACT_METRICS``.
        recipes: {recipe name: its policies under other training seeds} (each named in ``alphas``, with one alpha);
            the pick is then a recipe's (``pick_recipe``).

    Returns:
        {"rule", "metric", "footwear", "d1": row, "candidates": {name: row}, "picked": name or None,
        "picked_alpha"}; each candidate row adds ``alpha``, ``impact_reduction`` (fraction or dB, > 0 quieter),
        ``tracking_ratio`` (its velocity error / D1's), ``eligible`` and ``why_not`` (the failed conditions); with
        ``recipes``, also "recipes": {name: ``pick_recipe``'s row} and "picked_recipe".
    """
    if not alphas:
        raise ValueError("alphas: name at least one sweep policy (NAME=ALPHA)")
    results = result if isinstance(result, list) else [result]
    result = pool_evaluations(results)
    base = policy_row(result, d1, footwear=footwear, metric=metric)
    bases = [policy_row(r, d1, footwear=footwear, metric=metric) for r in results]  # D1 under each seed
    kind = IMPACT_METRICS[metric]
    rows = {}
    for name, alpha in alphas.items():
        row = policy_row(result, name, footwear=footwear, metric=metric)
        reduction, ratio = _versus(row, base, kind)
        each = [_versus(policy_row(r, name, footwear=footwear, metric=metric), b, kind)[0]
                for r, b in zip(results, bases)]  # fmt: skip
        why = []
        if not math.isfinite(reduction):
            why.append(f"{metric} not measured")
        elif reduction <= 0:
            why.append(f"not quieter than D1 ({metric})")
        elif len(results) > 1 and min(each) <= 0:
            scale = 100 if kind == "relative" else 1
            why.append(f"not quieter than D1 in every evaluation ({metric} reductions "
                       + ", ".join(f"{scale * e:+.1f}" for e in each) + (" %)" if kind == "relative" else " dB)"))
        row["reduction_per_evaluation"] = each
        if not ratio <= max_tracking_ratio:
            why.append(f"velocity error {ratio:.2f} x D1's > {max_tracking_ratio:g}")
        if not row["fall_rate"] <= base["fall_rate"] + 1e-12:
            why.append(f"fall rate {row['fall_rate']:.3f} > D1's {base['fall_rate']:.3f}")
        if not row["gait_pass"]:
            why.append("gait out of range: " + "; ".join(row["gait_failed"]))
        rows[name] = {"alpha": float(alpha), **row, "impact_reduction": reduction, "tracking_ratio": ratio,
                      "eligible": not why, "why_not": why}  # fmt: skip
    out = {"rule": PICK_RULE, "metric": metric, "footwear": footwear, "d1": {"name": d1, **base}, "candidates": rows,
           "evaluations": len(results)}  # fmt: skip
    if recipes:
        groups = recipe_rows(rows, recipes)
        eligible = [n for n, g in groups.items() if g["eligible"]]
        best = min(eligible, key=lambda n: (-groups[n]["impact_reduction"], groups[n]["alpha"])) if eligible else None
        picked = groups[best]["representative"] if best else None
        out.update(recipes=groups, picked_recipe=best)
    else:
        eligible = [n for n, r in rows.items() if r["eligible"]]
        picked = min(eligible, key=lambda n: (-rows[n]["impact_reduction"], rows[n]["alpha"])) if eligible else None
    return {**out, "picked": picked, "picked_alpha": rows[picked]["alpha"] if picked else None}


def recipe_rows(rows: dict[str, dict], recipes: dict[str, list[str]]) -> dict[str, dict]:
    """``pick_d2``'s candidate rows grouped by recipe (the same configuration under several training seeds; a policy
    in no recipe is one of its own): {recipe: {"members", "alpha", "impact_reduction" (the members' mean),
    "reduction_per_seed", "tracking_ratio" (the worst member's), "eligible" (every member), "why_not" (each failing
    member's reasons), "representative" (the member whose reduction is nearest the mean)}}.

    Raises:
        ValueError: a member not among the candidates, one in two recipes, or a recipe whose members differ in alpha.
    """
    groups, seen = {}, {}
    for name, members in recipes.items():
        if not members:
            raise ValueError(f"recipe {name!r}: no policies")
        for m in members:
            if m not in rows:
                raise ValueError(f"recipe {name!r}: {m!r} is not a sweep policy (sweep: {sorted(rows)})")
            if m in seen:
                raise ValueError(f"recipe {name!r}: {m!r} is in recipe {seen[m]!r} too")
            seen[m] = name
        alphas = {rows[m]["alpha"] for m in members}
        if len(alphas) > 1:
            raise ValueError(f"recipe {name!r}: its policies have different alphas {sorted(alphas)}")
        groups[name] = list(members)
    for name in rows:
        if name not in seen:
            groups[name] = [name]
    out = {}
    for name, members in groups.items():
        each = [rows[m]["impact_reduction"] for m in members]
        mean = float(np.mean(each))
        why = list(rows[members[0]]["why_not"])
        if len(members) > 1:  # a recipe of several seeds names the seed behind each failed condition
            why = [f"{m}: {w}" for m in members for w in rows[m]["why_not"]]
        out[name] = {"members": members, "alpha": rows[members[0]]["alpha"], "impact_reduction": mean,
                     "reduction_per_seed": each, "tracking_ratio": max(rows[m]["tracking_ratio"] for m in members),
                     "eligible": all(rows[m]["eligible"] for m in members), "why_not": why,
                     "representative": min(members, key=lambda m: abs(rows[m]["impact_reduction"] - mean))}  # fmt: skip
    return out


def recipes_markdown(pick: dict) -> str:
    """``pick_d2``'s recipes as a Markdown table (one row per recipe, its seeds' reductions beside the mean)."""
    unit = "dB" if IMPACT_METRICS[pick["metric"]] == "db" else "%"
    scale = 100 if unit == "%" else 1
    lines = [f"| recipe | seeds | alpha | reduction [{unit}], mean (per seed) | worst x D1 | picked |",
             "|---|---|---|---|---|---|"]
    for name, g in sorted(pick.get("recipes", {}).items(), key=lambda kv: kv[1]["alpha"]):
        per = " / ".join(f"{e * scale:.1f}" for e in g["reduction_per_seed"])
        mark = f"**D2: {g['representative']}**" if name == pick.get("picked_recipe") else "; ".join(g["why_not"])
        lines.append(f"| {name} | {len(g['members'])} | {g['alpha']:g} | {g['impact_reduction'] * scale:.1f} ({per}) | "
                     f"{g['tracking_ratio']:.2f} | {mark} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def sweep_markdown(pick: dict) -> str:
    """The sweep as a Markdown table (one row per policy, D1 first), the picked one marked."""
    unit = "dB" if IMPACT_METRICS[pick["metric"]] == "db" else "%"
    lines = [f"| policy | alpha [1/N^2 per s] | {pick['metric']} | reduction [{unit}] | velocity error [m/s] | "
             "x D1 | falls | gait | picked |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    d1 = pick["d1"]
    lines.append(f"| {d1['name']} (D1) | 0 | {d1['impact']:.3g} | – | {d1['velocity_error_m_s']:.3f} | 1 | "
                 f"{d1['fall_rate']:.3f} | {'ok' if d1['gait_pass'] else 'out of range'} | |")  # fmt: skip
    for name, r in sorted(pick["candidates"].items(), key=lambda kv: kv[1]["alpha"]):
        scale = 100 if unit == "%" else 1
        red = f"{r['impact_reduction'] * scale:.1f}"
        if len(r.get("reduction_per_evaluation") or []) > 1:  # pooled: each seed's reduction beside the mean
            red += " (" + " / ".join(f"{e * scale:.1f}" for e in r["reduction_per_evaluation"]) + ")"
        lines.append(f"| {name} | {r['alpha']:g} | {r['impact']:.3g} | {red} | {r['velocity_error_m_s']:.3f} | "
                     f"{r['tracking_ratio']:.2f} | {r['fall_rate']:.3f} | {'ok' if r['gait_pass'] else 'out'} | "
                     f"{'**D2**' if name == pick['picked'] else '; '.join(r['why_not'])} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def against_controls(result: dict, pick: dict, controls: list[str]) -> dict:
    """Each sweep policy against each control of the same evaluation (the issue's "D2 quieter than D1-continued and
    the contact-velocity baseline at equal or better tracking"): {control: {"row": its ``policy_row``, "vs": {policy:
    {"impact_reduction" (> 0: the policy is quieter; fraction or dB), "tracking_ratio" (the policy's velocity error /
    the control's), "quieter_at_equal_tracking"}}}}. Reported beside the pick; the pick itself compares with D1."""
    kind = IMPACT_METRICS[pick["metric"]]
    out = {}
    for name in controls:
        ref = policy_row(result, name, footwear=pick["footwear"], metric=pick["metric"])
        vs = {}
        for cand, row in pick["candidates"].items():
            red, ratio = _versus(row, ref, kind)
            vs[cand] = {"impact_reduction": red, "tracking_ratio": ratio,
                        "quieter_at_equal_tracking": bool(red > 0 and ratio <= 1.0)}  # fmt: skip
        out[name] = {"row": ref, "vs": vs}
    return out


def controls_markdown(pick: dict, compared: dict) -> str:
    """``against_controls`` as a Markdown table: one row per sweep policy, per control its reduction and the ratio of
    velocity errors."""
    unit = "dB" if IMPACT_METRICS[pick["metric"]] == "db" else "%"
    names = list(compared)
    head = "| policy | " + " | ".join(f"vs {c}: reduction [{unit}] / velocity error x" for c in names) + " |"
    lines = [head, "|---|" + "---|" * len(names)]
    for cand in sorted(pick["candidates"], key=lambda n: pick["candidates"][n]["alpha"]):
        cells = []
        for c in names:
            v = compared[c]["vs"][cand]
            red = v["impact_reduction"] * (100 if unit == "%" else 1)
            note = " (quieter, tracks as well)" if v["quieter_at_equal_tracking"] else ""
            cells.append(f"{red:.1f} / {v['tracking_ratio']:.2f}{note}")
        lines.append(f"| {cand} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------- critic exploitation
TRUTHS = ("impact_f2_true_like", "impact_f2_true_peak", "impact_f2_true_mean")
"""History keys of the truth the exploitation check compares with, in the order ``truth="auto"`` tries them."""


def critic_exploitation(history: list[dict], *, window: int | None = None, min_drop: float = 0.1,
                        follow: float = 0.5, truth: str = "auto") -> dict:  # fmt: skip
    """Did the policy lower its critic's force but not the true one? From training history rows (``Trainer.history``,
    one per checkpoint) holding ``impact_f2_reward`` (f_L^2 + f_R^2 [N^2], world mean, of the forces the impact term
    penalised: the frozen predictor's) and the same of the truth. ``truth="auto"`` takes the first of ``TRUTHS`` that
    every row holds: ``impact_f2_true_like`` (what the penalised forces stand for, with the same touchdown scope: the
    step mean for a step-mean critic, the within-step peak for a peak head or the oracle; logged by newer runs), else
    ``impact_f2_true_peak`` (the within-step peak), else ``impact_f2_true_mean`` (the step-mean force). Histories
    without the like-for-like key cannot tell the heads apart: pass ``truth`` for a step-mean critic's.

    The first and last ``window`` rows (default a fifth of the usable rows, at least one) are averaged; a change is
    late / early - 1. Flagged when the predicted term fell by at least ``min_drop`` while the true one fell by less
    than ``follow`` times as much (or rose). Rows without an impact term (``impact_f2_reward`` 0 or missing, e.g.
    D1-continued) are left out; fewer than two usable rows: ``applicable`` False.

    Returns:
        {"applicable", "flagged", "predicted_change", "true_change", "ratio_early", "ratio_late" (predicted / true),
        "iterations": [first, last], "rows_used", "truth" (the history key compared), "why"}.
    """
    if truth == "auto":
        truth = next((k for k in TRUTHS[:-1] if history and all(r.get(k) for r in history)), TRUTHS[-1])
    elif truth not in TRUTHS:
        raise ValueError(f"truth: expected 'auto' or one of {TRUTHS}, got {truth!r}")

    def usable(r: dict) -> bool:
        p, t = r.get("impact_f2_reward"), r.get(truth)
        return p is not None and t is not None and math.isfinite(p) and math.isfinite(t) and p > 0 and t > 0

    rows = [r for r in history if usable(r)]
    if len(rows) < 2:
        return {"applicable": False, "flagged": False, "rows_used": len(rows),
                "why": "fewer than two history rows with an impact term (impact_f2_reward > 0)"}  # fmt: skip
    k = max(1, len(rows) // 5) if window is None else max(1, min(int(window), len(rows) // 2))
    avg = lambda part, key: float(np.mean([r[key] for r in part]))  # noqa: E731
    early, late = rows[:k], rows[-k:]
    p0, p1 = avg(early, "impact_f2_reward"), avg(late, "impact_f2_reward")
    t0, t1 = avg(early, truth), avg(late, truth)
    dp, dt = p1 / p0 - 1.0, t1 / t0 - 1.0
    flagged = dp <= -min_drop and dt > follow * dp
    if flagged:
        why = (f"the predicted impact term fell {-dp:.1%} but the true one only {-dt:.1%}" if dt < 0 else
               f"the predicted impact term fell {-dp:.1%} while the true one rose {dt:.1%}")  # fmt: skip
        why += ": the policy exploits its frozen critic (fix the predictor, do not hide it)"
        if p1 / t1 >= 0.9:  # what kind: the late prediction is not below the truth
            why += (f"; it ends at {p1 / t1:.2f}x the truth (from {p0 / t0:.2f}x): the policy left states the critic "
                    "over-read, not for ones it under-reads")  # fmt: skip
        has_std = all("action_std" in r for r in early + late)
        std0, std1 = (avg(early, "action_std"), avg(late, "action_std")) if has_std else (None, None)
        if p0 / t0 >= 1.5 and std0 is not None and std1 < std0:
            # a critic fed mean-action rollouts only over-reads PPO's noisy ones (docs/results/d2_round7_2026-12-24.md)
            why += (f"; the early over-read came while the action std fell {std0:.2f} -> {std1:.2f}: check the critic "
                    "under exploration noise (tools/critic_training_check.py --action-std)")  # fmt: skip
    elif dp > -min_drop:
        why = f"the predicted impact term fell {-dp:.1%} (< {min_drop:.0%}): nothing to exploit yet"
    else:
        why = f"the true impact term followed the predicted one ({-dt:.1%} vs {-dp:.1%})"
    return {"applicable": True, "flagged": bool(flagged), "predicted_change": dp, "true_change": dt,
            "ratio_early": p0 / t0, "ratio_late": p1 / t1,
            "iterations": [rows[0].get("iteration"), rows[-1].get("iteration")], "rows_used": len(rows),
            "window": k, "truth": truth, "why": why}  # fmt: skip


def load_history(path: str | Path) -> tuple[list[dict], str | None]:
    """(history rows, task) of a training checkpoint (.pt) or a shipped policy JSON (``training_history``)."""
    path = Path(path)
    if path.suffix == ".json":
        meta = json.loads(path.read_text())
        rows = meta.get("training_history", meta.get("history"))
        if rows is None:
            raise ValueError(f"{path}: no training_history in this JSON")
        return list(rows), meta.get("task")
    from ..rl.train import read_checkpoint

    ckpt = read_checkpoint(path)
    return list(ckpt.get("history", [])), ckpt["train_config"].get("task")


# -------------------------------------------------------------------------------------------- closed-loop RMSE
def closed_loop_rmse(result: dict, policy: str, *, footwear: str | None = "barefoot") -> float:
    """[N] the GRF predictor's RMSE on ``policy``'s own rollouts: the root mean square over ``footwear``'s cells of
    each cell's mean per-world RMSE (``grf_pred_rmse_n``, both feet, against the true step-mean force; present when
    the evaluation ran with ``--grf-model``)."""
    cells = _cells(result, policy, footwear)
    v = np.array([_mean(s, "grf_pred_rmse_n") for s in cells.values()])
    if not np.isfinite(v).any():
        raise ValueError(f"policy {policy!r}: the evaluation has no grf_pred_rmse_n; run quietwalk eval with "
                         "--grf-model (the predictor D2 was trained with)")  # fmt: skip
    return float(np.sqrt(_nanmean(v**2)))


def heldout_rmse_of_model(meta_path: str | Path) -> float:
    """[N] a shipped GRF model's held-out RMSE against the true GRF (``metrics_test_vs_true_grf`` of its JSON, mean of
    the two feet): the same truth ``closed_loop_rmse`` compares with."""
    meta = json.loads(Path(meta_path).read_text())
    m = meta.get("metrics_test_vs_true_grf")
    if not m:
        raise ValueError(f"{meta_path}: no metrics_test_vs_true_grf; pass --heldout-rmse or --reference instead")
    return float(np.mean([m["left"]["rmse"], m["right"]["rmse"]]))


def closed_loop_check(result: dict, policy: str, *, reference: str | None = None, heldout_rmse: float | None = None,
                      footwear: str | None = "barefoot", max_ratio: float = MAX_RMSE_RATIO) -> dict:  # fmt: skip
    """The predictor's closed-loop RMSE on ``policy`` (D2) against its held-out RMSE: ``heldout_rmse`` [N] if given,
    else its RMSE on ``reference``'s (D1's) rollouts in the same evaluation (fresh seeds, so held out from the
    predictor's training sessions, on the gait it was trained on). Passes when the ratio is <= ``max_ratio``."""
    closed = closed_loop_rmse(result, policy, footwear=footwear)
    if heldout_rmse is None:
        if reference is None:
            raise ValueError("closed_loop_check: give reference (D1's name in the evaluation) or heldout_rmse")
        heldout, source = closed_loop_rmse(result, reference, footwear=footwear), f"{reference}'s rollouts"
    else:
        heldout, source = float(heldout_rmse), "given"
    ratio = closed / heldout if heldout > 0 else math.inf
    return {"policy": policy, "closed_loop_rmse_n": closed, "heldout_rmse_n": heldout, "heldout_source": source,
            "ratio": ratio, "max_ratio": max_ratio, "pass": bool(ratio <= max_ratio), "footwear": footwear}  # fmt: skip
