"""``quietwalk d2 pick | critic | phases``: the command lines of ``eval.d2`` (the pick, the critic-exploitation check)
and ``eval.critic`` (the critic's error per contact phase on rollouts)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .d2 import (
    IMPACT_METRICS,
    MAX_TRACKING_RATIO,
    TRUTHS,
    against_controls,
    closed_loop_check,
    controls_markdown,
    critic_exploitation,
    heldout_rmse_of_model,
    load_history,
    pick_d2,
    pool_evaluations,
    recipes_markdown,
    sweep_markdown,
)


# ------------------------------------------------------------------------------------------------------ CLI
def _sweep_arg(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.rpartition("=")
        if not sep or not name:
            raise ValueError(f"--sweep {item!r}: expected NAME=ALPHA (the policy's name in the evaluation)")
        out[name] = float(value)
    return out


def _recipe_arg(items: list[str]) -> dict[str, list[str]]:
    out = {}
    for item in items:
        name, sep, members = item.partition("=")
        policies = [m for m in members.split(",") if m]
        if not sep or not name or not policies:
            raise ValueError(f"--recipe {item!r}: expected NAME=POLICY,POLICY (the seeds' names in the evaluation)")
        if name in out:
            raise ValueError(f"--recipe {name!r}: named twice")
        out[name] = policies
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
    results = []
    for path in args.eval_json:
        r = json.loads(Path(path).read_text())
        if r.get("protocol") != "paper":
            raise ValueError(f"{path}: a paper-protocol evaluation is needed, got {r.get('protocol')!r}")
        results.append(r)
    alphas = _sweep_arg(args.sweep)
    footwear = None if args.footwear == "all" else args.footwear
    pick = pick_d2(results, d1=args.d1, alphas=alphas, footwear=footwear, metric=args.metric,
                   max_tracking_ratio=args.max_tracking_ratio, recipes=_recipe_arg(args.recipe))  # fmt: skip
    pick["evaluation_files"] = list(args.eval_json)
    result = pool_evaluations(results)
    if args.figure:
        from .figures import alpha_tradeoff

        excluded = tuple(n for n, c in pick["candidates"].items() if not c["eligible"])
        pick["figure"] = [str(p) for p in alpha_tradeoff(result, {args.d1: 0.0, **alphas}, args.figure,
                                                          footwear=footwear or "barefoot", controls=tuple(args.controls),
                                                          excluded=excluded)]  # fmt: skip
    text = sweep_markdown(pick) + (("\n" + recipes_markdown(pick)) if args.recipe else "")
    text += f"\nD2: {pick['picked'] or 'none eligible'}"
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
    from ..grf.critic import momentum_floor_provider, peak_floor_provider
    from ..grf.predictor import GRFPredictor
    from ..models import grf_model_path
    from ..policies import load_policy
    from .cells import Cell, run_cells
    from .critic import CriticPhaseObserver, landing_impulse_per_speed, landing_substeps, phase_markdown

    if args.trials < 1 or args.seconds <= args.settle:
        raise ValueError(f"--trials >= 1 and --seconds > --settle expected, got {args.trials}, {args.seconds}")
    # a floored peak critic reads both heads of the model in one forward (the peak floored at the floored step mean)
    both = args.imu_floor and args.output == "peak"
    predictor = GRFPredictor.from_checkpoint(grf_model_path(args.grf_model), args.device,
                                             output="both" if both else args.output)  # fmt: skip
    truth = args.truth or ("peak" if args.output == "peak" else "mean")
    cells = [Cell(f"{fw}/{fl}", tuple(args.command), fw, fl) for fw in args.footwear for fl in args.floors]
    tables, landings, masses = {}, {}, {}
    for path in args.policies:
        policy = load_policy(path, args.device)
        critic = predictor.grf_provider()
        if args.imu_floor:  # the critic a --grf-imu-floor run was trained against
            critic = peak_floor_provider(critic) if both else momentum_floor_provider(critic)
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
    q.add_argument("eval_json", nargs="+",
                   help="quietwalk eval --protocol paper's paper.json with D1 and every sweep policy; several (other "
                        "--seed): pooled, and D2 must be quieter than D1 in each")  # fmt: skip
    q.add_argument("--d1", required=True, help="D1's policy name in the evaluation (its file stem)")
    q.add_argument("--sweep", nargs="+", required=True, metavar="NAME=ALPHA", help="each sweep policy and its alpha")
    q.add_argument("--recipe", nargs="+", default=[], metavar="NAME=POLICY,POLICY",
                   help="the sweep policies that are one configuration under other training seeds: the pick is then "
                        "a recipe's, each of its seeds must pass, and D2 is its seed nearest the recipe's mean")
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
                   help="the critic floored at the IMU's momentum balance (train --grf-imu-floor): the step mean, "
                        "or with --output peak each foot's peak at least its floored step mean")  # fmt: skip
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
