"""D2 from its alpha sweep, and the critic-exploitation check (issue: QuietWalk itself, paper Sec. III-C).

* ``pick_d2``: the stated rule that picks D2 among the sweep's policies from one ``quietwalk eval --protocol paper``
  JSON (D1 and the sweep evaluated together, so every policy meets the same cells and seeds);
* ``critic_exploitation``: from a run's training history (``Trainer.history`` rows), whether the frozen predictor's
  impact fell while the true force did not (the policy found states where its critic under-predicts);
* ``closed_loop_check``: the predictor's RMSE on D2's own rollouts against its held-out RMSE (the target: <= 1.5 x).

``quietwalk d2 pick`` and ``quietwalk d2 critic`` print these as JSON (``--json -``: alone on stdout);
``quietwalk d2 phases`` rolls policies out and prints the critic's error per contact phase (``eval.critic``).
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
    "peak_grf_max_bw); a tie goes to the smaller alpha. No eligible policy (or none quieter than D1): no D2."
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


def pick_d2(result: dict, *, d1: str, alphas: dict[str, float], footwear: str | None = "barefoot",
            metric: str = "peak_grf_max_bw", max_tracking_ratio: float = MAX_TRACKING_RATIO) -> dict:  # fmt: skip
    """D2 from an alpha sweep by ``PICK_RULE``.

    Args:
        result: the paper protocol's evaluation of D1 and every sweep policy (one ``quietwalk eval`` call).
        d1: D1's policy name in ``result``; alphas: {sweep policy name: its final alpha [1/N^2 per s]}.
        footwear: the cells judged (the issue's targets: barefoot on the four floors); metric: ``IMPACT_METRICS``.

    Returns:
        {"rule", "metric", "footwear", "d1": row, "candidates": {name: row}, "picked": name or None,
        "picked_alpha"}; each candidate row adds ``alpha``, ``impact_reduction`` (fraction or dB, > 0 quieter),
        ``tracking_ratio`` (its velocity error / D1's), ``eligible`` and ``why_not`` (the failed conditions).
    """
    if not alphas:
        raise ValueError("alphas: name at least one sweep policy (NAME=ALPHA)")
    base = policy_row(result, d1, footwear=footwear, metric=metric)
    kind = IMPACT_METRICS[metric]
    rows = {}
    for name, alpha in alphas.items():
        row = policy_row(result, name, footwear=footwear, metric=metric)
        reduction, ratio = _versus(row, base, kind)
        why = []
        if not math.isfinite(reduction):
            why.append(f"{metric} not measured")
        elif reduction <= 0:
            why.append(f"not quieter than D1 ({metric})")
        if not ratio <= max_tracking_ratio:
            why.append(f"velocity error {ratio:.2f} x D1's > {max_tracking_ratio:g}")
        if not row["fall_rate"] <= base["fall_rate"] + 1e-12:
            why.append(f"fall rate {row['fall_rate']:.3f} > D1's {base['fall_rate']:.3f}")
        if not row["gait_pass"]:
            why.append("gait out of range: " + "; ".join(row["gait_failed"]))
        rows[name] = {"alpha": float(alpha), **row, "impact_reduction": reduction, "tracking_ratio": ratio,
                      "eligible": not why, "why_not": why}  # fmt: skip
    eligible = [n for n, r in rows.items() if r["eligible"]]
    picked = min(eligible, key=lambda n: (-rows[n]["impact_reduction"], rows[n]["alpha"])) if eligible else None
    return {"rule": PICK_RULE, "metric": metric, "footwear": footwear, "d1": {"name": d1, **base},
            "candidates": rows, "picked": picked,
            "picked_alpha": rows[picked]["alpha"] if picked else None}  # fmt: skip


def sweep_markdown(pick: dict) -> str:
    """The sweep as a Markdown table (one row per policy, D1 first), the picked one marked."""
    unit = "dB" if IMPACT_METRICS[pick["metric"]] == "db" else "%"
    lines = [f"| policy | alpha [1/N^2 per s] | {pick['metric']} | reduction [{unit}] | velocity error [m/s] | "
             "x D1 | falls | gait | picked |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    d1 = pick["d1"]
    lines.append(f"| {d1['name']} (D1) | 0 | {d1['impact']:.3g} | – | {d1['velocity_error_m_s']:.3f} | 1 | "
                 f"{d1['fall_rate']:.3f} | {'ok' if d1['gait_pass'] else 'out of range'} | |")  # fmt: skip
    for name, r in sorted(pick["candidates"].items(), key=lambda kv: kv[1]["alpha"]):
        red = r["impact_reduction"] * (100 if unit == "%" else 1)
        lines.append(f"| {name} | {r['alpha']:g} | {r['impact']:.3g} | {red:.1f} | {r['velocity_error_m_s']:.3f} | "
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


# ------------------------------------------------------------------------------------------------------ CLI
def _sweep_arg(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.rpartition("=")
        if not sep or not name:
            raise ValueError(f"--sweep {item!r}: expected NAME=ALPHA (the policy's name in the evaluation)")
        out[name] = float(value)
    return out


def _emit(report: dict, json_path: str | None, text: str | None = None) -> None:
    """``text`` (a table) and the report: with ``--json -`` the JSON alone on stdout and the table on stderr; with a
    file the JSON goes there; without ``--json`` the table, else the JSON, on stdout."""
    import sys

    from ..io import atomic_write_json, finite_json

    if text:
        print(text, file=sys.stderr if json_path == "-" else sys.stdout)
    if json_path and json_path != "-":
        atomic_write_json(json_path, report)
    elif json_path == "-" or not text:
        print(json.dumps(finite_json(report), indent=2))


def _run_pick(args) -> int:
    result = json.loads(Path(args.eval_json).read_text())
    if result.get("protocol") != "paper":
        raise ValueError(f"{args.eval_json}: a paper-protocol evaluation is needed, got {result.get('protocol')!r}")
    alphas = _sweep_arg(args.sweep)
    footwear = None if args.footwear == "all" else args.footwear
    pick = pick_d2(result, d1=args.d1, alphas=alphas, footwear=footwear, metric=args.metric,
                   max_tracking_ratio=args.max_tracking_ratio)  # fmt: skip
    if args.figure:
        from .figures import alpha_tradeoff

        excluded = tuple(n for n, c in pick["candidates"].items() if not c["eligible"])
        pick["figure"] = [str(p) for p in alpha_tradeoff(result, {args.d1: 0.0, **alphas}, args.figure,
                                                          footwear=footwear or "barefoot", controls=tuple(args.controls),
                                                          excluded=excluded)]  # fmt: skip
    text = sweep_markdown(pick) + f"\nD2: {pick['picked'] or 'none eligible'}"
    if args.controls:
        pick["controls"] = against_controls(result, pick, list(args.controls))
        text += "\n\n" + controls_markdown(pick, pick["controls"])
    _emit(pick, args.json, text)
    return 0


def _run_critic(args) -> int:
    if not args.history and not args.eval_json:
        raise ValueError("give --history (a run's checkpoint or shipped JSON) and/or --eval (a paper evaluation)")
    report = {}
    if args.history:
        rows, task = load_history(args.history)
        report["exploitation"] = {"source": str(args.history), "task": task,
                                  **critic_exploitation(rows, min_drop=args.min_drop, truth=args.truth)}  # fmt: skip
        if task and task != "g1-quiet":
            report["exploitation"]["note"] = (
                f"task {task}: its impact term is not fed by a learned predictor (the oracle's is the true 500 Hz "
                "peak), so a gap here is no critic exploitation")  # fmt: skip
    if args.eval_json:
        if not args.policy:
            raise ValueError("--eval: name D2's policy in it (--policy)")
        result = json.loads(Path(args.eval_json).read_text())
        heldout = args.heldout_rmse
        if heldout is None and args.grf_model:
            from ..models import grf_model_path

            heldout = heldout_rmse_of_model(grf_model_path(args.grf_model).with_suffix(".json"))
        footwear = None if args.footwear == "all" else args.footwear
        report["closed_loop"] = closed_loop_check(result, args.policy, reference=args.reference, heldout_rmse=heldout,
                                                  footwear=footwear)  # fmt: skip
    _emit(report, args.json)
    return 0


def _run_phases(args) -> int:
    from ..grf.predictor import GRFPredictor, momentum_floor_provider
    from ..models import grf_model_path
    from ..policies import load_policy
    from .cells import Cell, run_cells
    from .critic import CriticPhaseObserver, landing_impulse_per_speed, landing_substeps, phase_markdown

    if args.trials < 1 or args.seconds <= args.settle:
        raise ValueError(f"--trials >= 1 and --seconds > --settle expected, got {args.trials}, {args.seconds}")
    if args.imu_floor and args.output != "mean":
        raise ValueError("--imu-floor: the momentum balance bounds the step-mean force; pass --output mean")
    predictor = GRFPredictor.from_checkpoint(grf_model_path(args.grf_model), args.device, output=args.output)
    truth = args.truth or ("peak" if args.output == "peak" else "mean")
    cells = [Cell(f"{fw}/{fl}", tuple(args.command), fw, fl) for fw in args.footwear for fl in args.floors]
    tables, landings, masses = {}, {}, {}
    for path in args.policies:
        policy = load_policy(path, args.device)
        critic = predictor.grf_provider()
        if args.imu_floor:  # the critic a --grf-imu-floor run was trained against
            critic = momentum_floor_provider(critic)
        observer = CriticPhaseObserver(critic, truth=truth, skip_s=args.settle)
        run = run_cells(policy, cells, trials=args.trials, seconds=args.seconds, settle_s=args.settle,
                        device=args.device, seed=args.seed, observers=(observer,),
                        env_overrides={"record_substeps": True})  # fmt: skip
        tables[policy.name] = observer.result()
        steps = run.substeps["substep_grf"]
        skip = round(args.settle / (run.substeps["sim_dt"] * steps.shape[-1]))
        landings[policy.name] = landing_substeps(steps[skip:]).tolist()
        m = landing_impulse_per_speed(steps[skip:], run.substeps["substep_sole_z"][skip:], run.substeps["sim_dt"])
        masses[policy.name] = {"median_kg": round(float(np.median(m)), 2) if m.size else None, "landings": int(m.size)}
    report = {"grf_model": args.grf_model, "output": args.output, "truth": truth, "command": list(args.command),
              "cells": [c.name for c in cells], "trials": args.trials, "seconds": args.seconds, "phases": tables,
              "landing_substep_histogram": landings, "landing_impulse_per_speed": masses}  # fmt: skip
    text = phase_markdown(tables) + "\n\nlandings per substep of the control step (0 = first); the first 3 contact " \
        "substeps' impulse over the striking speed (median):\n" + "\n".join(
            f"  {name}: {hist}; {masses[name]['median_kg']} kg" for name, hist in landings.items())  # fmt: skip
    _emit(report, args.json, text)
    return 0


def register(sub) -> None:
    from ..cli import add_parser

    p = add_parser(sub, "d2", help="D2 from its alpha sweep (the stated rule) and the critic-exploitation check")
    d2 = p.add_subparsers(dest="d2_command", metavar="STEP", required=True)
    q = add_parser(d2, "pick", help="pick D2 from a paper evaluation of D1 and the sweep (rule: eval.d2.PICK_RULE)")
    q.add_argument("eval_json", help="quietwalk eval --protocol paper's paper.json with D1 and every sweep policy")
    q.add_argument("--d1", required=True, help="D1's policy name in the evaluation (its file stem)")
    q.add_argument("--sweep", nargs="+", required=True, metavar="NAME=ALPHA", help="each sweep policy and its alpha")
    q.add_argument("--metric", default="peak_grf_max_bw", choices=sorted(IMPACT_METRICS), help="impact measure")
    q.add_argument("--footwear", default="barefoot", help="cells judged ('all': every cell)")
    q.add_argument("--max-tracking-ratio", type=float, default=MAX_TRACKING_RATIO)
    q.add_argument("--figure", default=None, help="write the trade-off figure here (.png + .svg)")
    q.add_argument("--controls", nargs="*", default=[], metavar="NAME",
                   help="controls drawn apart in the figure (e.g. d1c oracle cv)")
    q.add_argument("--json", default=None, help="write the pick here ('-': to stdout, the table to stderr)")
    q.set_defaults(func=_run_pick)
    c = add_parser(d2, "critic", help="critic exploitation: predicted vs true impact in training, closed-loop RMSE")
    c.add_argument("--history", default=None, help="D2's checkpoint.pt or shipped JSON (its training history)")
    c.add_argument("--min-drop", type=float, default=0.1, help="a predicted fall this large is examined")
    c.add_argument("--truth", default="auto", choices=("auto",) + TRUTHS,
                   help="the history's true term to compare with (auto: the like-for-like one where logged, else the "
                        "peak); a step-mean critic's run without the like-for-like key: impact_f2_true_mean")  # fmt: skip
    c.add_argument("--eval", dest="eval_json", default=None, help="paper.json of an evaluation run with --grf-model")
    c.add_argument("--policy", default=None, help="D2's name in the evaluation")
    c.add_argument("--reference", default=None, help="D1's name in the evaluation (its rollouts: the held-out RMSE)")
    c.add_argument("--heldout-rmse", type=float, default=None, help="[N] the held-out RMSE, given")
    c.add_argument("--grf-model", default=None, help="shipped GRF model whose JSON holds the held-out RMSE (c1, ...)")
    c.add_argument("--footwear", default="barefoot", help="cells judged ('all': every cell)")
    c.add_argument("--json", default=None, help="write the report here ('-': to stdout)")
    c.set_defaults(func=_run_critic)
    f = add_parser(d2, "phases", help="a frozen critic's error per contact phase (swing, touchdown, stance) on rollouts")
    f.add_argument("policies", nargs="+", metavar="POLICY", help="exported policies or checkpoints (D1, D2, ...)")
    f.add_argument("--grf-model", required=True, help="the critic: a shipped GRF model name (c1_imu, ...) or a path")
    f.add_argument("--output", default="peak", choices=("peak", "mean"), help="the critic's head (D2's: peak)")
    f.add_argument("--truth", default=None, choices=("peak", "mean"), help="scored against (default: as --output)")
    f.add_argument("--imu-floor", action="store_true",
                   help="the step-mean critic floored at the IMU's momentum balance (train --grf-imu-floor)")
    f.add_argument("--footwear", nargs="+", default=["barefoot"])
    f.add_argument("--floors", nargs="+", default=["concrete", "wood", "carpet", "yoga_mat"])
    f.add_argument("--command", type=float, nargs=3, default=(1.2, 0.0, 0.0), metavar=("VX", "VY", "WZ"))
    f.add_argument("--trials", type=int, default=2, help="worlds per cell")
    f.add_argument("--seconds", type=float, default=10.0)
    f.add_argument("--settle", type=float, default=2.0, help="seconds from the standing start not scored")
    f.add_argument("--device", default="cpu")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--json", default=None, help="write the report here ('-': to stdout, the table to stderr)")
    f.set_defaults(func=_run_phases)
