"""``quietwalk eval`` and ``quietwalk sim2sim``: the evaluation stage composed with the noise measure.

This module sits at the command-line floor (beside ``cli.py``), below both ``eval/`` and ``acoustics/`` in the data
flow, so it is the one place where a rollout meets the noise measure (:func:`score_noise`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TINY = {"trials": 1, "seconds": 2.0, "settle_s": 0.5}
"""``--tiny``: 1 trial, 2 s (CI on the CPU)."""


def score_noise(arrays: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(MNL (N,), PNL (N,)) [dBA] of a recording (``RolloutRecorder.arrays()``): the acoustics package's measure,
    the two leg microphones averaged in dB; NaN for a silent world; (N,) [m/s] each world's median striking speed,
    the touchdown speed the measure sized its collisions from; and (N,) [kg] each world's median impacting mass (the
    mass its collisions arrested, off the 500 Hz windows). With ``substep_grf`` / ``substep_sole_z`` (T, N, 2, S)
    [N, m] (``SubstepObserver``) the touchdowns are read off their 500 Hz windows (speed of the foot's lowest point
    just before the force rises, onset impulse, rise time) rather than the 50 Hz control steps: the speed a policy
    cannot hold low by dropping its foot within a step, as it can the 50 Hz touchdown speed."""
    from .acoustics.measure import measure_rollout
    from .acoustics.windows import touchdown_windows

    arrays = dict(arrays)
    grf, sole_z = arrays.pop("substep_grf", None), arrays.pop("substep_sole_z", None)
    if grf is not None and sole_z is not None:
        arrays.update(touchdown_windows(grf, sole_z, arrays["contact"]))
    rep = measure_rollout(arrays)
    clean = lambda a: np.where(np.isfinite(a), a, np.nan).mean(1)  # noqa: E731
    return clean(rep.mnl_db), clean(rep.pnl_db), rep.touchdown_speed_mps, rep.impact_mass_kg


def _policies(paths, device: str):
    from .policies import load_policy

    return [load_policy(p, device) for p in paths]


def run_eval(args) -> int:
    from .eval import figures, protocols
    from .eval.report import write_tables

    pols = _policies(args.policies, args.device)
    trials, seconds, settle = args.trials, args.seconds, args.settle
    if args.tiny:
        trials, seconds, settle = TINY["trials"], TINY["seconds"], TINY["settle_s"]
    if trials < 1:
        raise ValueError(f"--trials: expected >= 1, got {trials}")
    grf_provider = None
    if args.grf_model:
        from .grf.predictor import GRFPredictor
        from .models import grf_model_path

        grf_provider = GRFPredictor.from_checkpoint(grf_model_path(args.grf_model), args.device).grf_provider()
    kw = dict(trials=trials, seconds=seconds, settle_s=settle, device=args.device, seed=args.seed)
    if args.footwear:
        kw["footwear"] = tuple(args.footwear)
    if args.floors:
        kw["floors"] = tuple(args.floors)
    if args.terrains:
        kw["terrains"] = tuple(args.terrains)
    if args.protocol == "suite" and args.floors is None:
        kw["floors"] = ("concrete",)
        kw.setdefault("footwear", ("barefoot",))
    if args.suite_commands:
        kw["suite_names"] = list(args.suite_commands)
    result = protocols.evaluate(pols, args.protocol, grf_provider=grf_provider,
                                noise=score_noise if args.protocol == "paper" else None, **kw)  # fmt: skip
    alphas = _alphas(pols, args.alpha)
    for name, a in alphas.items():  # recorded in the tables: `quietwalk tradeoff` plots runs of several sweeps
        result["policies"][name]["alpha"] = a
    out = Path(args.out)
    config = {k: v for k, v in kw.items() if k not in ("footwear", "floors", "terrains", "suite_names")}
    config.update(policies={p.name: str(p.path) for p in pols}, tiny=bool(args.tiny), grf_model=args.grf_model)
    paths = {k: str(v) for k, v in write_tables(result, out, config).items()}
    if args.protocol == "paper":
        fw = figure_footwear(result)
        paths["fig6"] = str(figures.noise_by_floor(result, out / "fig6_noise_by_floor", footwear=fw)[0])
        heat = args.heatmap_policy or pols[-1].name
        if heat not in result["policies"]:
            raise ValueError(f"--heatmap-policy: {heat!r} is none of {list(result['policies'])}")
        paths["fig7"] = str(figures.noise_heatmaps(result, heat, out / "fig7_footwear_floor")[0])
        runs = {n: p["run"] for n, p in result["policies"].items()}
        two = dict(list(runs.items())[:2])
        paths["grf_overlay"] = str(figures.grf_overlay(two, out / "grf_overlay", cell=args.overlay_cell)[0])
        if len(alphas) >= 2:
            paths["alpha_tradeoff"] = str(figures.alpha_tradeoff(result, alphas, out / "alpha_tradeoff", footwear=fw)[0])
    summary = {"protocol": args.protocol, "outputs": paths,
               "wall_s": {n: p["wall_s"] for n, p in result["policies"].items()}}  # fmt: skip
    if args.protocol == "suite":
        summary["suite"] = {n: p["run"]["summary"] for n, p in result["policies"].items()}
    print(json.dumps(summary, indent=2))
    return 0


def figure_footwear(result: dict) -> str:
    """The footwear of the paper's per-floor figures: barefoot (the paper's), else the first footwear evaluated (a
    shod-only evaluation drew empty figures and then stopped on the trade-off plot)."""
    cells = [c for p in result["policies"].values() for c in p["cells"]]
    return "barefoot" if any(c.startswith("barefoot/") for c in cells) else cells[0].split("/")[0]


def _alphas(pols, given) -> dict[str, float]:
    """{policy name: alpha}: ``--alpha`` values in policy order, else the checkpoints' impact_alpha (an export's
    layout does not carry it)."""
    if given:
        if len(given) != len(pols):
            raise ValueError(f"--alpha: expected one value per policy ({len(pols)}), got {len(given)}")
        return {p.name: float(a) for p, a in zip(pols, given)}
    return {p.name: float(p.base_env.rewards.impact_alpha) for p in pols if p.kind == "checkpoint"}


def run_tradeoff(args) -> int:
    """``quietwalk tradeoff``: the alpha sweep's trade-off plot from paper-protocol JSON files of earlier runs."""
    from .eval.figures import alpha_tradeoff, merge_results

    result, alphas = merge_results(args.results)
    if args.alpha:
        names = list(result["policies"])
        if len(args.alpha) != len(names):
            raise ValueError(f"--alpha: expected one value per policy in the files ({names}), got {len(args.alpha)}")
        alphas = dict(zip(names, map(float, args.alpha)))
    if len(alphas) < 2:
        raise ValueError(f"tradeoff: {len(alphas)} policy(ies) with an alpha; give --alpha (one per policy in "
                         f"{list(result['policies'])}) or JSON of runs with --alpha")  # fmt: skip
    paths = alpha_tradeoff(result, alphas, Path(args.out), footwear=args.footwear)
    print(json.dumps({"alphas": alphas, "outputs": [str(p) for p in paths]}, indent=2))
    return 0


def run_sim2sim(args) -> int:
    from .io import atomic_write_json
    from .eval.sim2sim import compare

    seconds, trials = (2.0, 1) if args.tiny else (args.seconds, args.trials)
    report = compare(args.policy, command=tuple(args.command), seconds=seconds, settle_s=min(args.settle, seconds / 2),
                     trials=trials, surface=args.surface, seed=args.seed, collisions=args.collisions)  # fmt: skip
    if args.json:
        atomic_write_json(args.json, report)
    print(json.dumps(report, indent=2))
    return 0


class _LiveViewer:
    """The meshcat live viewer (``--viewer meshcat``) as a rollout observer: made when the env exists."""

    def __init__(self, args):
        self.args, self.live = args, None

    def start(self, env, steps: int) -> None:
        from .viz.commands import live_viewer_from_args

        self.live = live_viewer_from_args(self.args, env)

    def observe(self, env, info) -> None:
        if self.live is not None:
            self.live.update()

    def close(self) -> None:
        if self.live is not None:
            self.live.close()


def _settle(args) -> float:
    """``--settle`` as given, else 2 s, or half the run for runs shorter than 4 s (a short run is scored too)."""
    if not args.seconds > 0:
        raise ValueError(f"--seconds: expected a positive duration, got {args.seconds}")
    settle = args.settle if args.settle is not None else min(2.0, 0.5 * args.seconds)
    if not 0 <= settle < args.seconds:
        raise ValueError(f"--settle: expected 0 <= settle < --seconds ({args.seconds}), got {settle}")
    return settle


def _json_default(o):
    """numpy scalars and arrays as plain numbers and lists (the metrics may hold them)."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def run_play(args) -> int:
    import sys

    from .eval.play import play, play_suite
    from .eval.suite import describe_gait_failures
    from .io import refuse_unsafe

    refuse_unsafe(args.checkpoint)  # before any loader: a crafted pickle is refused unread
    settle = _settle(args)
    to_stdout = args.json == "-"  # the JSON is the only thing on stdout; the table goes to stderr
    json_path = None if to_stdout else args.json
    say = (lambda text: print(text, file=sys.stderr)) if to_stdout else print
    if args.suite is not None:
        if args.record or args.html:
            raise ValueError("--suite: --record/--html record one command; run play without --suite for them")
        out = play_suite(args.checkpoint, names=args.suite or None, json_path=json_path, num_envs=args.num_envs,
                         device=args.device, seconds=args.seconds, settle_s=settle)  # fmt: skip
        for name, r in out["results"].items():
            got = [round(v, 2) for v in r["achieved_velocity"] or []]
            say(f"{name:32s} cmd {r['command']}  got {got}  vel err {r['mean_velocity_error_m_s']:.3f} m/s  "
                  f"falls {r['fall_rate']:.1%}  {'PASS' if r['judged']['pass'] else 'fail'}"
                  + (f"  gait: {describe_gait_failures(r)}" if r["judged"].get("gait_failed") else ""))
        print(json.dumps(out if to_stdout else out["summary"], default=_json_default))
        return 0
    viewer = _LiveViewer(args)
    try:
        metrics = play(args.checkpoint, num_envs=args.num_envs, device=args.device, seconds=args.seconds,
                       command=tuple(args.command), record=args.record, json_path=json_path, settle_s=settle,
                       seed=args.seed, observers=(viewer,), keep_arrays=bool(args.html))  # fmt: skip
    finally:
        viewer.close()
    arrays = metrics.pop("_arrays", None)
    if args.html:
        from .viz.meshcat_viewer import write_rollout_html

        write_rollout_html(arrays, args.html)
        metrics["html"] = str(args.html)
    print(json.dumps(metrics, indent=2, default=_json_default))
    return 0


def register(sub) -> None:
    from .cli import add_parser

    p = add_parser(sub, "play", help="roll out a checkpoint or exported policy: locomotion, gait and GRF metrics")
    p.add_argument("checkpoint", metavar="POLICY",
                   help="a training checkpoint (checkpoint.pt) or an export (policy.pt / policy.onnx + policy.json)")
    p.add_argument("--num-envs", type=int, default=64, help="worlds, all under the same command")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N")
    p.add_argument("--seconds", type=float, default=20.0, help="simulated seconds")
    p.add_argument("--command", type=float, nargs=3, default=(1.2, 0.0, 0.0), metavar=("VX", "VY", "WZ"),
                   help="velocity command: vx [m/s], vy [m/s], yaw rate [rad/s]")  # fmt: skip
    p.add_argument("--settle", type=float, default=None,
                   help="seconds from the standing start not scored (default 2, or half of a run shorter than 4 s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the worlds' reset (initial joint offsets)")
    p.add_argument("--suite", nargs="*", default=None, metavar="NAME",
                   help="the command suite (issue 20: velocity and gait ranges per command, robustness block; all "
                   "commands, or the named of eval.suite.COMMAND_SUITE), NUM_ENVS trials each; --json writes it")
    p.add_argument("--record", default=None, help="save the rollout (.rollout.npz) here")
    p.add_argument("--html", default=None, help="write a meshcat HTML recording here")
    p.add_argument("--json", default=None, help="write the metrics JSON here ('-': to stdout, the rest to stderr)")
    from .viz.commands import add_viewer_arguments

    add_viewer_arguments(p)
    p.set_defaults(func=run_play)

    p = add_parser(sub, "eval", help="the paper's evaluation protocol (paper | terrain | suite): tables and figures")
    p.add_argument("policies", nargs="+", metavar="POLICY", help="exported policies (.pt/.onnx + .json) or checkpoints")
    p.add_argument("--protocol", choices=("paper", "terrain", "suite"), default="paper")
    p.add_argument("--trials", type=int, default=5, help="trials (worlds) per cell, fixed seeds (default 5)")
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per rollout (default 10)")
    p.add_argument("--settle", type=float, default=2.0, help="seconds from the standing start not scored (default 2)")
    p.add_argument("--tiny", action="store_true", help="1 trial, 2 s (CI on the CPU)")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N (default cpu)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--footwear", nargs="+", default=None, help="footwear subset (default all four)")
    p.add_argument("--floors", nargs="+", default=None, help="floor subset (default concrete carpet wood yoga_mat)")
    p.add_argument("--terrains", nargs="+", default=None, help="terrain subset (--protocol terrain)")
    p.add_argument("--suite-commands", nargs="+", default=None, metavar="NAME",
                   help="--protocol suite: these commands only (default all of eval.suite.COMMAND_SUITE)")
    p.add_argument("--grf-predictor", "--grf-model", dest="grf_model", default=None,
                   help="GRF predictor scored against the true GRF on the rollouts (path, c1, c1_tau, c1_imu)")
    p.add_argument("--heatmap-policy", default=None, help="policy of the Fig. 7 heat maps (default the last)")
    p.add_argument("--overlay-cell", default="barefoot/concrete", help="cell of the GRF overlay (footwear/floor)")
    p.add_argument("--alpha", type=float, nargs="+", default=None,
                   help="impact alpha per policy (recorded in the tables; 2 or more: the trade-off plot)")
    p.add_argument("--out", default="out/eval", help="output folder (default out/eval)")
    p.set_defaults(func=run_eval)

    p = add_parser(sub, "tradeoff", help="the alpha sweep's trade-off plot (noise, impact vs tracking) from eval JSON")
    p.add_argument("results", nargs="+", metavar="JSON", help="paper.json files of `quietwalk eval --protocol paper`")
    p.add_argument("--alpha", type=float, nargs="+", default=None,
                   help="alpha per policy, in file then policy order (default: the alphas the JSON records)")
    p.add_argument("--footwear", default="barefoot", help="footwear whose cells are averaged (default barefoot)")
    p.add_argument("--out", default="out/eval/alpha_tradeoff", help="figure path without suffix (PNG + SVG)")
    p.set_defaults(func=run_tradeoff)

    p = add_parser(sub, "sim2sim", help="the exported policy in plain MuJoCo C vs the env: suite metrics side by side")
    p.add_argument("policy", metavar="POLICY", help="exported TorchScript policy with its layout JSON")
    p.add_argument("--command", type=float, nargs=3, default=(1.2, 0.0, 0.0), metavar=("VX", "VY", "WZ"))
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--settle", type=float, default=2.0)
    p.add_argument("--trials", type=int, default=1, help="env worlds (MuJoCo C runs one)")
    p.add_argument("--surface", default="flat", help="floor of both simulators (default flat: MuJoCo's contact)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--collisions", choices=("feet", "mjcf"), default="feet",
                   help="MuJoCo C's collision set: feet (the env's: foot spheres vs floor) or mjcf (every link's mesh, "
                        "self-collision included, which the env does not model)")  # fmt: skip
    p.add_argument("--tiny", action="store_true", help="2 s (CI on the CPU)")
    p.add_argument("--json", default=None, help="write the report here")
    p.set_defaults(func=run_sim2sim)
