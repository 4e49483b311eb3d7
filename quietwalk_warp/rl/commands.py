"""CLI: ``quietwalk train``, ``quietwalk export`` (``quietwalk play`` is the eval stage's: ``eval_cli``)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path


def apply_overrides(cfg, overrides: list[str]):
    """``key.sub=value`` overrides on a (nested) dataclass config; values parsed as JSON, else kept as strings."""
    for item in overrides or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value")
        key, raw = item.split("=", 1)
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        obj, parts = cfg, key.split(".")
        for p in parts[:-1]:
            if isinstance(obj, (list, tuple)):  # a list item by its index: curriculum.2.min_tracking=null
                obj = obj[_list_index(obj, p, key)]
            elif isinstance(obj, dict):
                obj = obj[p]
            elif not hasattr(obj, p):
                raise ValueError(f"--set {key}: no field {p!r}")
            else:
                obj = getattr(obj, p)
        last = parts[-1]
        if isinstance(obj, list):
            obj[_list_index(obj, last, key)] = value
        elif isinstance(obj, dict):
            obj[last] = value
        elif dataclasses.is_dataclass(obj) and last in {f.name for f in dataclasses.fields(obj)}:
            setattr(obj, last, tuple(value) if isinstance(value, list) else value)
        else:
            raise ValueError(f"--set {key}: no field {last!r}")
    return cfg


def _list_index(items, part: str, key: str) -> int:
    """``part`` of a ``--set`` key as an index into ``items`` (a list in the config), or a one-line error."""
    if not part.isdigit() or int(part) >= len(items):
        raise ValueError(f"--set {key}: {part!r} is not an index of a list of {len(items)}")
    return int(part)


def _grf_compile(args, device: str) -> bool:
    """``--grf-compile`` as given, else on for a CUDA env (measured faster there), off on the CPU."""
    flag = getattr(args, "grf_compile", None)
    return bool(flag) if flag is not None else str(device).startswith("cuda")


def _remove_empty_tree(folder: Path) -> None:
    """Remove ``folder`` if it holds folders only (what a run that failed while starting leaves behind)."""
    if not folder.is_dir() or any(p.is_file() or p.is_symlink() for p in folder.rglob("*")):
        return
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
        sub.rmdir()
    folder.rmdir()


def _train(args) -> int:
    run_dir = Path(args.run_dir)
    existed = run_dir.exists()
    try:
        return _train_in(args, run_dir)
    except BaseException:
        if not existed:  # a run that failed before writing anything leaves no empty run folder behind
            _remove_empty_tree(run_dir)
        raise


def _train_in(args, run_dir: Path) -> int:
    from ..devices import resolve_device
    from ..io import finite_json
    from .config import PRESETS, with_alpha, with_contact_velocity
    from .train import Trainer, read_checkpoint

    if args.preset not in PRESETS:
        raise ValueError(f"--preset: unknown {args.preset!r}; known: {sorted(PRESETS)}")
    cfg = PRESETS[args.preset](num_envs=args.num_envs, device=args.device)
    if args.max_iterations is not None:
        cfg.max_iterations = args.max_iterations
    if args.seed is not None:
        cfg.seed = args.seed
    if args.alpha is not None:
        with_alpha(cfg, args.alpha)
    if args.contact_velocity is not None:
        with_contact_velocity(cfg, args.contact_velocity)
    apply_overrides(cfg, args.set)
    if any(item.split("=", 1)[0] == "env.rewards.impact_alpha" for item in args.set or []) and \
            any(s.impact_alpha is not None for s in cfg.curriculum):  # fmt: skip
        # the curriculum writes alpha at every stage: the override would be silently lost at iteration 0
        raise ValueError(f"--set env.rewards.impact_alpha: preset {args.preset}'s curriculum sets alpha at each stage; "
                         "pass --alpha (its final value) instead")
    cfg.validate()  # the whole config, as a real run checks it (also for --dry-run)
    cfg.env.device = resolve_device(cfg.env.device)
    ckpt = run_dir / "checkpoint.pt"
    resume_from = None
    if args.resume:
        resume_from = Path(args.resume) if args.resume != "auto" else ckpt
        if resume_from.is_file():
            read_checkpoint(resume_from)  # a bad or unsafe file fails now, before minutes of env building
        elif args.resume != "auto":
            raise FileNotFoundError(f"--resume: checkpoint not found: {resume_from}")
    if args.distributed:
        from .distributed import setup_distributed

        setup_distributed(cfg)
    from .config import NEEDS_GRF_PREDICTOR

    if args.preset in NEEDS_GRF_PREDICTOR and not args.grf_predictor:
        raise ValueError(f"--preset {args.preset}: its impact term is fed by a frozen GRF predictor; pass "
                         "--grf-predictor (c1, c1_imu or a checkpoint), or use g1-quiet-oracle for the ground truth")
    grf_provider = critic_record = None
    if args.grf_predictor:
        from ..grf.critic import build_critic

        grf_provider, critic_record = build_critic(args.grf_predictor, cfg.env.device, output=args.grf_output,
                                                   imu_floor=bool(getattr(args, "grf_imu_floor", False)),
                                                   kappa=args.grf_kappa, compile=_grf_compile(args, cfg.env.device))
        print(f"impact term fed by {critic_record.pop('how')}", file=sys.stderr)  # stdout: --dry-run JSON
    if args.dry_run:
        from .distributed import rank_info

        plan = {"rank": rank_info(), "device": cfg.env.device, "seed": cfg.seed, "num_envs": cfg.env.num_envs,
                "task": cfg.task, "max_iterations": cfg.max_iterations,
                "curriculum": [{"name": s.name, "start_iteration": s.start_iteration, "impact_alpha": s.impact_alpha,
                                "footwear": s.footwear, "reward_weights": s.reward_weights} for s in cfg.curriculum],
                "rsl_rl": cfg.ppo.to_rsl_rl()}  # fmt: skip
        # one write of the line and its newline (< PIPE_BUF): the ranks of a torchrun share stdout, and print's two
        # writes let their lines interleave
        sys.stdout.write(json.dumps(plan, default=str) + "\n")
        sys.stdout.flush()
        return 0
    trainer = Trainer(cfg, run_dir, grf_provider=grf_provider)
    if resume_from is not None and resume_from.is_file():
        trainer.load(resume_from)
        print(f"resumed from {resume_from} at iteration {trainer.iteration} (stage {trainer.curriculum.stage_name})")
    if args.init and trainer.iteration == 0:
        trainer.init_from(args.init, optimizer=args.init_optimizer)
        print(f"warm start from {args.init} (its iteration {trainer.init_source['iteration']})")
    previous = trainer.reward_critic
    if previous and critic_record and previous.get("sha256") != critic_record["sha256"]:
        print(f"note: resuming with another GRF critic than the run's ({previous['models']} -> "
              f"{critic_record['models']}); the checkpoints record the new one", file=sys.stderr)  # fmt: skip
    trainer.reward_critic = critic_record
    print(f"training {cfg.task}: {cfg.env.num_envs} worlds on {cfg.env.device}, up to iteration {cfg.max_iterations}")
    bar = _progress_bar(trainer, args)
    try:
        last = trainer.train(time_budget_s=args.time_budget)
    finally:
        if bar is not None:
            bar.close()
    if args.distributed:  # after a successful run only: a failed rank must not leave the others in a barrier
        from .distributed import teardown_distributed

        teardown_distributed()
    print(json.dumps(finite_json(last)))  # NaN (no episode finished yet) is not JSON: null
    return 0


def _progress_bar(trainer, args):
    """A bar over the iterations (rate, ETA, reward, tracking, falls) in place of the every-10-iterations lines;
    None where bars are off (not a terminal, ``--no-progress``)."""
    from ..progress import progress, progress_enabled

    if getattr(args, "no_progress", False) or not progress_enabled():
        return None
    bar = progress(total=trainer.cfg.max_iterations, initial=trainer.iteration, desc="train", unit="it")

    def on_iteration(row: dict, end: int) -> None:
        bar.total = end
        bar.update(row["iteration"] - bar.n)
        bar.set_postfix(reward=row["mean_reward"], track=row["tracking"], falls=row["fall_rate"], stage=row["stage"],
                        refresh=False)  # fmt: skip

    trainer.on_iteration = on_iteration
    return bar


def _export(args) -> int:
    from .export import export_checkpoint

    paths = export_checkpoint(args.checkpoint, args.out)
    print(json.dumps({k: str(v) for k, v in paths.items()}, indent=2))
    return 0


def register(sub) -> None:
    from ..cli import add_parser

    p = add_parser(sub, "train", help="PPO training (rsl-rl) on the G1 env; resumable pieces")
    p.add_argument("--preset", default="g1-flat", help="g1-flat (D1), g1-quiet (D2), its controls g1-quiet-oracle, g1-d1-continued, "
                   "g1-contact-velocity (docs/results/d2.md), tiny (a smoke test)")
    p.add_argument("--num-envs", type=int, default=4096, help="parallel worlds")
    p.add_argument("--device", default="cuda:0", help="cpu or cuda:N")
    p.add_argument("--run-dir", default="runs/g1-flat", help="folder of checkpoint.pt, config.json and tb/")
    p.add_argument("--resume", nargs="?", const="auto", default=None,
                   help="continue from RUN_DIR/checkpoint.pt (or the given checkpoint)")  # fmt: skip
    p.add_argument("--max-iterations", type=int, default=None, help="PPO iterations in all (default: the preset's)")
    p.add_argument("--init", default=None, metavar="CHECKPOINT",
                   help="warm start: actor, critic and normalisers of another run's checkpoint (e.g. D1 for D2); "
                        "ignored when --resume continues this run")
    p.add_argument("--init-optimizer", action="store_true",
                   help="with --init: carry over its optimiser too (Adam moments, PPO's adaptive learning rate), so a "
                        "continuation refines instead of restarting at the configured rate")
    p.add_argument("--time-budget", type=float, default=None, help="stop (and checkpoint) after this many seconds")
    p.add_argument("--seed", type=int, default=None, help="seed of everything random (default: the preset's)")
    p.add_argument("--alpha", type=float, default=None, metavar="ALPHA",
                   help="final impact weight [1/N^2 per s] of g1-quiet / g1-quiet-oracle, the stages scaled with it "
                   "(the alpha sweep: rl.config.ALPHA_SWEEP); default the preset's (rl.config.D2_ALPHA)")
    p.add_argument("--contact-velocity", type=float, default=None, metavar="WEIGHT",
                   help="final weight [per s, < 0] of g1-contact-velocity's touchdown-speed term, the stages scaled "
                   "with it (the control's own trade-off curve); default the preset's (rl.config.D2_CONTACT_VELOCITY)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set ppo.learning_rate=5e-4 "
                   "--set env.rewards.weights.foot_slip=-0.5 (alpha: --alpha)")
    p.add_argument("--grf-predictor", nargs="+", default=None, metavar="MODEL",
                   help="frozen GRF PINN(s) feeding the impact reward: checkpoint paths or shipped models "
                   "(c1, c1_tau, c1_imu); several: one pessimistic critic, their mean + --grf-kappa x their std")
    p.add_argument("--grf-kappa", type=float, default=1.0,
                   help="weight of the members' std in a critic of several --grf-predictor models (default 1)")
    p.add_argument("--grf-output", choices=("auto", "mean", "peak", "overshoot"), default="auto",
                   help="the predictor's force the impact term penalises: its landing-peak head's within-step peak "
                   "(what g1-quiet-oracle penalises, from the true 500 Hz force), the step mean (the paper's), or "
                   "overshoot: the peak above the step mean, the landing transient without the stance load (a "
                   "variant); auto: peak where the model has the head")
    p.add_argument("--grf-imu-floor", action="store_true",
                   help="raise the critic's step-mean forces, where they sum to less, to the robot's mass x the pelvis "
                   "accelerometer's vertical specific force (the floating base's momentum balance; the critic's "
                   "left/right split kept): a policy cannot earn the penalty's relief by making the critic under-read "
                   "the body's weight. With the landing-peak output: each foot's peak at least its floored step "
                   "mean (a foot's maximum over the substeps is at least its mean)")
    p.add_argument("--grf-compile", action=argparse.BooleanOptionalAction, default=None,
                   help="torch.compile the GRF predictor (fewer, fused kernels; the first step compiles; a failed "
                   "compile falls back to eager with a warning). Default: on for a CUDA env, where it measured "
                   "faster (docs/bench/), off on the CPU")
    p.add_argument("--distributed", action="store_true", help="multi-GPU through torchrun (NCCL; gloo on cpu)")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the whole config (as a run does), print the resolved per-rank config and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (one line per 10 iterations instead)")
    p.set_defaults(func=_train)

    p = add_parser(sub, "export", help="export a checkpoint's policy to TorchScript and ONNX (+ observation layout)")
    p.add_argument("checkpoint", help="a training checkpoint (checkpoint.pt)")
    p.add_argument("--out", default="exported", help="folder for policy.pt, policy.onnx and policy.json")
    p.set_defaults(func=_export)
