"""``quietwalk noise ROLLOUT``: MNL / PNL per microphone, the level-vs-time plot, a WAV file, a JSON report;
``quietwalk noise calibrate``: the ISO tapping machine and the drop test against cited data;
``quietwalk noise --matrix [ROLLOUT]``: the footwear x surface matrix of one gait with its pass/fail checks."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run_noise"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``noise`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "noise",
        help="simulated A-weighted footstep noise (MNL/PNL) of a rollout",
        description="Rebuild every touchdown of a rollout at audio rate (its collision: touchdown speed x the footwear "
        "and floor contact, plus the body-weight loading; floor radiation to a microphone 15 cm above the floor on "
        "each leg), A-weight and fast-time-weight it, and report MNL (energy mean of L_AF) and PNL (max L_AF) in dBA "
        "per microphone, per world and averaged. 'quietwalk noise calibrate' checks the floors against ISO "
        "tapping-machine data; '--matrix' scores one gait under every footwear x floor. Levels are relative.",
    )
    p.add_argument("rollout", metavar="ROLLOUT", nargs="?",
                   help="*.rollout.npz file (docs/formats.md), or 'calibrate'")  # fmt: skip
    p.add_argument("--matrix", action="store_true",
                   help="score the gait under every footwear x surface and print the checks (default gait: synthetic)")
    p.add_argument("--world", type=int, default=None, help="print this world and use it for --plot/--wav (default 0)")
    p.add_argument("--plot", metavar="PNG", help="write the L_AF(t) plot of the world")
    p.add_argument("--wav", metavar="WAV", help="write the world's sound (stereo: left-leg, right-leg microphone)")
    p.add_argument("--wav-rate", type=int, default=48000, help="WAV sample rate [Hz] (default 48000)")
    p.add_argument("--json", metavar="JSON", help="write the full report (all worlds) as JSON")
    p.add_argument("--footwear", help="footwear for every world, overriding meta (barefoot, skate_shoe, sneaker, "
                   "high_heel)")  # fmt: skip
    p.add_argument("--surface", help="surface for every world, overriding meta (concrete, wood, carpet, yoga_mat)")
    p.add_argument("--stiffness", type=float, metavar="N_PER_M", help="override the effective contact stiffness")
    p.add_argument("--damping", type=float, metavar="N_S_PER_M", help="override the effective contact damping")
    p.add_argument("--effective-mass", type=float, metavar="KG",
                   help="leg mass arrested at touchdown where a rollout has no 500 Hz window of it (default 1.5)")
    p.add_argument("--impact-mass", choices=("measured", "fixed"), default="measured",
                   help="measured: each touchdown collides with the mass its 500 Hz window shows arrested; fixed: "
                        "every one with --effective-mass (default measured)")
    p.add_argument("--no-loading", action="store_true", help="leave out the body-weight loading pulses")
    p.add_argument("--force-key", default="grf_mean", choices=("grf_mean", "grf", "grf_max", "grf_pred"),
                   help="rollout array with the vertical GRF (default grf_mean)")  # fmt: skip
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), help="walking window [s] (default: all)")
    p.add_argument("--sample-rate", type=float, default=96000.0, help="audio rate [Hz] (default 96000)")
    p.add_argument("--method", choices=("fast", "exact"), default="fast",
                   help="fast: batched tables (default); exact: audio-rate synthesis of every world")  # fmt: skip
    p.add_argument("--forced-only", action="store_true", help="leave out the floor's resonant radiation")
    p.set_defaults(func=run_noise)
    return p


def run_noise(args: argparse.Namespace) -> int:
    """Run the subcommand. Bad inputs raise ValueError / FileNotFoundError (``quietwalk.cli.main`` prints them).
    ``--json -``: the JSON alone on stdout, the tables and notes on stderr."""
    if getattr(args, "json", None) != "-":
        return _run_noise(args)
    import contextlib
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:  # the report goes through a file, then alone to stdout
        args.json = str(Path(tmp) / "report.json")
        with contextlib.redirect_stdout(sys.stderr):
            rc = _run_noise(args)
        if Path(args.json).is_file():
            sys.stdout.write(Path(args.json).read_text())
    return rc


def _run_noise(args: argparse.Namespace) -> int:
    from ..io import atomic_write_json
    from .measure import LEVEL_NOTE, NoiseConfig, measure_rollout

    if args.rollout == "calibrate":
        return run_calibrate(args)
    kwargs = dict(sample_rate_hz=args.sample_rate, loading=not args.no_loading, method=args.method,
                  resonant=not args.forced_only, force_key=args.force_key,
                  contact_stiffness_n_per_m=args.stiffness, contact_damping_n_s_per_m=args.damping,
                  window_s=tuple(args.window) if args.window else None)  # fmt: skip
    if args.effective_mass is not None:
        kwargs["effective_mass_kg"] = args.effective_mass
    kwargs["impact_mass"] = args.impact_mass
    config = NoiseConfig(**kwargs)
    if args.matrix:
        return run_matrix(args, config)
    if args.rollout is None:
        raise ValueError("ROLLOUT: give a *.rollout.npz file, 'calibrate', or --matrix")
    world = 0 if args.world is None else args.world
    wants_audio = bool(args.plot or args.wav)
    report = measure_rollout(args.rollout, config, footwear=args.footwear, surface=args.surface,
                             curve_worlds=(world,) if wants_audio else (),
                             keep_pressure=bool(args.wav))  # fmt: skip
    if args.world is not None:
        print(report.format_table(args.world))
        print()
    print(report.format_table())
    d = report.diagnostics
    print(f"{d['touchdowns']} touchdowns ({d['windows_500hz']} with 500 Hz windows), collision 5/50/95% = "
          f"{d['collision_ms_percentiles_5_50_95']} ms, {d['collision_peak_n_percentiles_5_50_95']} N; "
          f"{d['seconds']['total']:.2f} s")  # fmt: skip
    if "warning" in d:
        print("warning:", d["warning"])
    print("note:", LEVEL_NOTE)
    if args.plot:
        from .plot import plot_levels

        c = report.curves[world]
        title = f"world {world}: {report.footwear[world]} on {report.surface[world]}"
        print("plot:", plot_levels(c, args.plot, title=title))
    if args.wav:
        from .synthesis import write_wav

        scale = write_wav(args.wav, report.pressure[world], config.sample_rate_hz, out_rate=args.wav_rate)
        print(f"wav: {args.wav} (full scale = {scale:.3g} Pa)")
    if args.json:
        print("json:", atomic_write_json(args.json, report.summary()))
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    """``quietwalk noise calibrate``: tapping-machine levels per floor, the cited checks, the drop test."""
    from ..io import atomic_write_json
    from .calibrate import drop_test, tapping_report
    from .measure import LEVEL_NOTE

    fs = float(args.sample_rate)
    rep = tapping_report(fs=fs)
    print(f"ISO tapping machine (5 x 500 g hammers, 40 mm drop = 0.886 m/s, 10 impacts/s); bare slab L_n,w from "
          f"EN 12354-2: {rep['slab_ln_w_en12354_db']} dB")  # fmt: skip
    print(f"{'floor':14s}{'L_n,w [dB]':>12s}{'dL_w [dB]':>11s}{'room LAeq - slab':>18s}")
    for name, f in rep["floors"].items():
        print(f"{name:14s}{f['ln_w_db']:12.1f}{f['delta_lw_db']:11.1f}{f['room_laeq_minus_slab_db']:18.1f}")
    for c in rep["checks"]:
        lo, hi = c["cited_db"]
        print(f"[{'PASS' if c['pass'] else 'FAIL'}] {c['check']}: model {c['model_db']:.1f} dB, cited {lo:g}-{hi:g} "
              f"dB (+-3): {c['source']}")  # fmt: skip
    drop = drop_test(fs=fs)
    print(f"[{'PASS' if drop['pass'] else 'FAIL'}] drop test (rigid 1.5 kg barefoot foot on the slab, 1/2/4 cm): "
          f"L_AFmax {drop['laf_max_db']} dB, {drop['db_per_speed_doubling']:+.2f} dB per doubling of speed "
          "(expected 6 +- 1)")  # fmt: skip
    print("note:", LEVEL_NOTE)
    if args.json:
        print("json:", atomic_write_json(args.json, {"tapping": rep, "drop_test": drop}))
    return 0


def run_matrix(args: argparse.Namespace, config) -> int:
    """``quietwalk noise --matrix [ROLLOUT]``: footwear x surface MNL / PNL of one gait and the checks."""
    from ..io import atomic_write_json
    from .matrix import footwear_surface_matrix, format_matrix
    from .measure import LEVEL_NOTE

    result = footwear_surface_matrix(args.rollout, config)
    print(f"gait: {args.rollout or 'synthetic walk (4 worlds, 4 s, 0.4 m/s touchdowns)'}; mean over worlds and mics")
    print(format_matrix(result))
    print("note:", LEVEL_NOTE)
    if args.json:
        out = dict(result, mnl_db=result["mnl_db"].round(2).tolist(), pnl_db=result["pnl_db"].round(2).tolist())
        print("json:", atomic_write_json(args.json, out))
    return 0
