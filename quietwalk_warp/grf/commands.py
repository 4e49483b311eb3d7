"""CLI subcommands of the GRF PINN: ``train-grf``, ``eval-grf``, ``import-log``, ``grf-synth``.

``register(subparsers)`` adds them to the ``quietwalk`` argparse parser; each sets ``func(args) -> int``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _load_config(args: argparse.Namespace):
    """GRFTrainConfig from the flags, then ``--config`` (a JSON file or a recipe name, ``recipes.RECIPES``) on top;
    ``--lr-decay-epochs``, ``--device`` and ``--peak-head`` win over the file."""
    from dataclasses import replace

    from .recipes import RECIPES, recipe
    from .train import GRFTrainConfig

    config = GRFTrainConfig(
        epochs=args.epochs, batch_size=args.batch_size, seed=args.seed, device=args.device, label=args.label,
        steps_per_epoch=args.steps_per_epoch, lr=args.lr, lr_decay_epochs=args.lr_decay_epochs,
    )  # fmt: skip
    if args.config:
        path = Path(args.config)
        if path.is_file():
            try:
                overrides = json.loads(path.read_text())
            except json.JSONDecodeError as e:
                raise ValueError(f"--config: {path} is not valid JSON ({e})") from e
        elif args.config in RECIPES:
            overrides = recipe(args.config)
        else:
            recipe(args.config)  # raises: names the recipes
        if args.lr_decay_epochs:
            overrides["lr_decay_epochs"] = args.lr_decay_epochs  # the flag wins over the file
        merged = config.to_dict()
        for key, value in overrides.items():  # nested sections merge field by field
            merged[key] = {**merged[key], **value} if isinstance(merged.get(key), dict) else value
        if isinstance(overrides.get("loss", {}).get("weights"), dict):
            merged["loss"]["weights"] = {**config.to_dict()["loss"]["weights"], **overrides["loss"]["weights"]}
        config = replace(GRFTrainConfig.from_dict(merged), device=args.device)
    if args.peak_head:
        config = replace(config, model=replace(config.model, peak_head=True))
    return config


def _train(args: argparse.Namespace) -> int:
    from .evaluate import evaluate_checkpoint, format_seed_table, format_table, summarise_seeds

    config = _load_config(args)
    dataset = _load_data(args.data)
    out = Path(args.out)
    if args.variants and not args.ablation:
        raise ValueError("--variants chooses among the ablation configs: use it with --ablation")
    if (args.seeds or args.jobs != 1) and not args.ablation:
        raise ValueError("--seeds / --jobs run the seeded ablation (Table I): use them with --ablation")
    if args.ablation and args.init:
        raise ValueError("--init warm-starts one model; not with --ablation")
    if args.ablation and args.seeds:
        from .table1 import train_seeded_ablation

        if args.seeds < 1:
            raise ValueError(f"--seeds: must be >= 1, got {args.seeds}")
        seeds = tuple(range(args.seed, args.seed + args.seeds))
        checkpoints = train_seeded_ablation(args.data, out, config, names=_ablation_names(args.variants), seeds=seeds,
                                            jobs=args.jobs, resume=not args.no_resume, dataset=dataset)  # fmt: skip
    else:
        checkpoints = _train_runs(args, config, dataset, out)
    if any(s.meta.get("split") == "test" for s in dataset.sessions):
        evals = {name: evaluate_checkpoint(ckpt, dataset, device=args.device) for name, ckpt in checkpoints.items()}
        print(format_table(evals, breakdowns=() if args.seeds else ("mode",)))
        if args.seeds:
            print(format_seed_table(summarise_seeds(evals)))
    return 0


def _train_runs(args, config, dataset, out: Path) -> dict:
    """C1 (or the ablation's configs) in this process, with TensorBoard scalars, progress and loss-curve PNGs
    (``train_report``); {name: best checkpoint}."""
    from .train import train_ablation, train_grf
    from .train_report import TrainReport, plot_loss_curves

    names = _ablation_names(args.variants) if args.ablation else ("C1",)
    report = TrainReport(out, epochs=config.epochs, runs=len(names), tensorboard=not args.no_tensorboard)
    try:
        if args.ablation:
            results = train_ablation(dataset, out, config, names=names, resume=not args.no_resume, log=report.log,
                                     on_epoch=report.on_epoch)  # fmt: skip
            runs = {name: (out / name, r) for name, r in results.items()}
        else:
            init = None
            if args.init:
                from quietwalk_warp.models import grf_model_path

                init = grf_model_path(args.init)
                if not (init.is_file() or (init / "best.pt").is_file()):
                    raise FileNotFoundError(f"--init: no GRF checkpoint at {init}")
            result = train_grf(dataset, out, config, resume=not args.no_resume, init=init, log=report.log,
                               on_epoch=report.on_epoch)  # fmt: skip
            runs = {"C1": (out, result)}
    finally:
        report.close()
    for name, (folder, result) in runs.items():
        if result.history:
            png = plot_loss_curves(result.history, folder / "loss_curves.png", title=f"GRF PINN {name}")
            print(f"{name}: best epoch {result.best_epoch + 1}: val {config.select_by} {result.best_val:.4f} "
                  f"-> {result.best_checkpoint}; loss curves {png}")  # fmt: skip
    return {name: r.best_checkpoint for name, (_, r) in runs.items()}


def _load_data(paths):
    """``load_datasets`` with one-line errors naming the file: a missing, truncated or non-HDF5 file is a ValueError
    (h5py raises a bare OSError that names neither)."""
    import h5py

    from .data import load_datasets

    for path in paths:
        if not Path(path).is_file():
            raise FileNotFoundError(f"dataset not found: {path}")
        if not h5py.is_hdf5(path):
            raise ValueError(f"{path}: not a readable HDF5 dataset (not an HDF5 file; expected a GRF dataset .h5, "
                             "docs/grf_dataset.md)")
        try:
            with h5py.File(path, "r"):
                pass
        except OSError as e:
            raise ValueError(f"{path}: not a readable HDF5 dataset (truncated or damaged: {_first_line(e)})") from None
    try:
        return load_datasets(paths)
    except (OSError, KeyError, RuntimeError) as e:  # a file that opens but whose datasets cannot be read
        raise ValueError(f"{', '.join(map(str, paths))}: unreadable GRF dataset ({_first_line(e)})") from None


def _first_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text[:200] if text else type(e).__name__


def _ablation_names(text: str | None) -> tuple[str, ...]:
    """``"C2,C3"`` -> ("C2", "C3") (None: all five), validated against ``losses.ABLATIONS``."""
    from .losses import ABLATIONS

    if not text:
        return ABLATIONS
    names = tuple(v.strip().upper() for v in text.split(",") if v.strip())
    unknown = [v for v in names if v not in ABLATIONS]
    if unknown or not names:
        raise ValueError(f"--variants: expected a comma-separated subset of {', '.join(ABLATIONS)}, got {text!r}")
    return names


def _eval(args: argparse.Namespace) -> int:
    from quietwalk_warp.io import atomic_write_json

    from .evaluate import checkpoints_in, evaluate_checkpoint, plot_predictions
    from .report import format_label_floor, format_peak_table, format_seed_table, format_table, summarise_seeds

    from quietwalk_warp.models import grf_model_path

    dataset = _load_data(args.data)
    breakdowns = tuple(args.breakdown) if args.breakdown is not None else ("mode", "pairing", "file")
    if args.no_per_mode:
        breakdowns = ()
    # a shipped name (c1, c1_tau, c1_imu) as every command takes it
    checkpoints = checkpoints_in(grf_model_path(args.checkpoint))
    to_stdout = args.json == "-"  # the JSON is then the only thing on stdout
    print_ = (lambda text: print(text, file=sys.stderr)) if to_stdout else print
    results = {
        name: evaluate_checkpoint(path, dataset, split=args.split, target=args.target, device=args.device,
                                  breakdowns=tuple(b for b in breakdowns if b != "mode") + ("mode",))
        for name, path in checkpoints.items()
    }  # fmt: skip
    print_(format_table(results, breakdowns=breakdowns))
    peak = format_peak_table(results)
    if peak:
        print_(peak)
    if floor := format_label_floor(results):
        print_(floor)
    summary = summarise_seeds(results)
    if summary:
        print_(format_seed_table(summary))
    if args.plots:
        paths = plot_predictions(results, args.plots)
        print_(f"wrote {len(paths)} plot(s) to {args.plots}")
    report = {name: r.to_dict() for name, r in results.items()}
    if summary:
        report["seed_summary"] = summary
    if args.mass_check:
        from .mass_check import format_mass_check

        for name, path in checkpoints.items():
            report[name]["mass_matrix"] = check = _mass_check(path, dataset, args)
            print_(f"{name}: " + format_mass_check(check, args.split))
    if to_stdout:
        from quietwalk_warp.io import finite_json

        print(json.dumps(finite_json(report), indent=2, default=str))
    elif args.json:
        atomic_write_json(args.json, report)
    return 0


def _mass_check(path, dataset, args, poses: int = 256) -> dict:
    """The learned M(q)'s error at the default pose, at ``poses`` joint configurations drawn (seeded) from the
    evaluated split, and between the default pose and those (``mass_check.mass_check_report``)."""
    import numpy as np

    from .evaluate import checkpoint_split_sessions
    from .mass_check import mass_check_report
    from .train import load_checkpoint

    model, ckpt = load_checkpoint(path, args.device)
    q = np.concatenate([s.arrays["q"] for s in checkpoint_split_sessions(ckpt, dataset, args.split)])
    q = q[np.random.default_rng(0).permutation(len(q))[:poses]]
    return mass_check_report(model, q)


def _import_log(args: argparse.Namespace) -> int:
    from .csv_log import import_log

    meta = {k: v for k, v in {
        "session": args.session, "footwear": args.footwear, "surface": args.surface, "motion_mode": args.motion_mode,
        "controller": args.controller, "split": args.split,
    }.items() if v is not None}  # fmt: skip
    sid = import_log(
        args.csv, args.out, rate_hz=args.rate, session_meta=meta, append=args.append,
        allow_extra_columns=args.allow_extra_columns,
    )  # fmt: skip
    print(f"{args.csv} -> {args.out} (session {sid!r})")
    return 0


def _synth(args: argparse.Namespace) -> int:
    from .synthetic import write_synthetic_dataset

    write_synthetic_dataset(
        args.out, num_sessions=args.sessions, num_test_sessions=args.test_sessions, steps=args.steps, seed=args.seed
    )
    print(f"wrote synthetic GRF dataset {args.out}")
    return 0


def register(subparsers) -> None:
    """Add the GRF subcommands to an argparse ``subparsers`` object."""
    from quietwalk_warp.cli import add_parser

    p = add_parser(subparsers,
        "train-grf", help="train the inverse-dynamics GRF PINN (Adam 1e-3, 200 epochs, H=6, best-val checkpoint)",
        description="Train the GRF PINN on a dataset (docs/grf_dataset.md). Writes best.pt, last.pt (resumable), "
        "config.json and history.json to --out; with --ablation trains C1..C5 into --out/C1..C5 with the same seed "
        "and data. Prints Table I on the held-out (split='test') sessions if there are any.",
    )  # fmt: skip
    p.add_argument("data", nargs="+", help="dataset file(s) (.h5); several are read as one")
    p.add_argument("--out", default="runs/grf", help="output folder (default runs/grf)")
    p.add_argument("--epochs", type=int, default=200, help="training epochs (default 200)")
    p.add_argument("--batch-size", type=int, default=256, help="windows per batch (default 256)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    p.add_argument("--steps-per-epoch", type=int, default=None, help="batches per epoch (default: one pass)")
    p.add_argument("--lr-decay-epochs", type=int, default=0,
                   help="anneal the rate (half cosine to 1e-5) over the last N epochs; also on resume (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of init and batch order (default 0)")
    p.add_argument(
        "--label", choices=("grf_insole", "grf"), default="grf_insole", help="target field (default grf_insole)"
    )
    p.add_argument("--config", default=None,
                   help="JSON file overriding GRFTrainConfig fields (e.g. model, loss), or a recipe: c1, c1_imu, "
                        "c1_peak, c1_imu_peak (quietwalk_warp/grf/recipes.py)")
    p.add_argument("--peak-head", action="store_true",
                   help="add the landing-peak head, trained on grf_max (the datasets must hold it)")
    p.add_argument("--ablation", action="store_true", help="train C1 full, C2 -grf, C3 -dyn, C4 -swing, C5 -smooth")
    p.add_argument("--variants", default=None,
                   help="with --ablation: only these configs, e.g. C2,C3 (several processes can share one --out)")
    p.add_argument("--seeds", type=int, default=None,
                   help="with --ablation: train each config with this many seeds (--seed, --seed + 1, ...) into "
                        "--out/<config>/seed<k>; eval-grf of --out reports mean +- std (Table I with seeds)")
    p.add_argument("--jobs", type=int, default=1, help="with --seeds: runs at once, as worker processes (default 1)")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N (default cpu)")
    p.add_argument("--no-resume", action="store_true", help="ignore an existing last.pt in --out")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard scalars in --out/tb")
    p.add_argument("--init", help="warm start from a trained checkpoint (path, run folder, or shipped c1 / c1_tau / "
                                  "c1_imu; "
                                  "same model config), e.g. to refresh it on a new policy's data; not with --ablation")
    p.set_defaults(func=_train)

    p = add_parser(subparsers,
        "eval-grf", help="Table I (per-foot RMSE, MAE, R2) of GRF checkpoints on the held-out set, and plots",
        description="Evaluate a checkpoint (file, run folder, or ablation folder with C1..C5) on the dataset's "
        "test sessions: overall and per motion mode; --plots writes predicted-vs-measured GRF plots.",
    )  # fmt: skip
    p.add_argument("checkpoint",
                   help="best.pt, a run folder, an ablation folder, or a shipped model: c1, c1_tau, c1_imu")
    p.add_argument("data", nargs="+", help="dataset file(s) (.h5); several are read as one")
    p.add_argument("--plots", default=None, help="folder for predicted-vs-measured PNGs")
    p.add_argument("--split", default="test", choices=("test", "val", "train", "all"),
                   help="sessions to evaluate: test (held out), the checkpoint's val / train sessions, or all (the "
                        "whole file, whatever its split metadata; default test)")
    p.add_argument("--breakdown", nargs="*", default=None, choices=("mode", "pairing", "file"),
                   help="rows per motion mode, footwear x floor pairing (* = not in training), dataset file "
                        "(default all three; none: overall rows only)")
    p.add_argument(
        "--target", default=None, choices=("grf_insole", "grf"), help="compare against (default: training label)"
    )
    p.add_argument("--json", default=None, help="also write the metrics to this JSON file ('-': stdout, the table to "
                   "stderr)")
    p.add_argument("--no-per-mode", action="store_true", help="only the overall rows (as --breakdown with no names)")
    p.add_argument("--mass-check", action="store_true",
                   help="also compare the learned M(q) with newton.eval_mass_matrix at the default pose, 256 poses "
                        "of the split and 256 between the two (the constant nominal M beside it)")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N (default cpu)")
    p.set_defaults(func=_eval)

    p = add_parser(subparsers,
        "import-log", help="convert a robot CSV log (named columns) into a GRF dataset session",
        description="Columns: q_<joint>, qd_<joint>, [qdd_<joint>], base_ang_vel_x/y/z, projected_gravity_x/y/z, "
        "grf_insole_left/right or insole_left_0..7/insole_right_0..7, [grf_left/right], [contact_left/right], "
        "[command_vx/vy/yaw_rate], [time]; see docs/grf_dataset.md. Schema errors name the field and row.",
    )  # fmt: skip
    p.add_argument("csv", help="CSV log with a header row")
    p.add_argument("out", help="dataset file to write (.h5)")
    p.add_argument("--rate", type=float, default=50.0, help="log rate [Hz] (default 50)")
    p.add_argument("--session", default=None, help="session id (default: CSV file stem)")
    p.add_argument("--motion-mode", default=None, help="forward, lateral, backward, turn, ... (required)")
    p.add_argument("--footwear", default=None, help="e.g. barefoot, sneaker")
    p.add_argument("--surface", default=None, help="e.g. concrete, carpet")
    p.add_argument("--controller", default=None, help="policy or controller name")
    p.add_argument("--split", default=None, choices=("train", "val", "test", "auto"), help="split (default auto)")
    p.add_argument("--append", action="store_true", help="add the session to an existing file")
    p.add_argument("--allow-extra-columns", action="store_true", help="ignore unknown columns (listed in metadata)")
    p.set_defaults(func=_import_log)

    p = add_parser(subparsers,
        "grf-synth", help="write a small synthetic GRF dataset (gait-like trajectories, centroidal GRF labels)",
        description="For smoke tests without a simulator: see quietwalk_warp/grf/synthetic.py for what it models.",
    )  # fmt: skip
    p.add_argument("out", help="dataset file to write (.h5)")
    p.add_argument("--sessions", type=int, default=8, help="train/val sessions (default 8)")
    p.add_argument("--test-sessions", type=int, default=4, help="held-out test sessions (default 4)")
    p.add_argument("--steps", type=int, default=300, help="50 Hz steps per session (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.set_defaults(func=_synth)
