"""``quietwalk noise ROLLOUT``: MNL / PNL per microphone, the level-vs-time plot, a WAV file, a JSON report."""

from __future__ import annotations

import argparse

__all__ = ["register", "run_noise"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``noise`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "noise",
        help="simulated A-weighted footstep noise (MNL/PNL) of a rollout",
        description="Rebuild every touchdown of a rollout at audio rate (contact pulse from footwear x surface, floor "
        "radiation to a microphone 15 cm above the floor on each leg), A-weight and fast-time-weight it, and report "
        "MNL (energy mean of L_AF) and PNL (max L_AF) in dBA per microphone, per world and averaged. A proxy for "
        "relative comparison: absolute levels are not calibrated.",
    )
    p.add_argument("rollout", metavar="ROLLOUT", help="*.rollout.npz file (docs/formats.md)")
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
    p.add_argument("--effective-mass", type=float, metavar="KG", help="leg mass arrested at touchdown (default 1.5)")
    p.add_argument("--amplitude", choices=("impulse", "speed"), default="impulse",
                   help="pulse size from the GRF impulse (default) or from the touchdown speed")  # fmt: skip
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
    """Run the subcommand. Bad inputs raise ValueError / FileNotFoundError (``quietwalk.cli.main`` prints them)."""
    from ..io import atomic_write_json
    from .measure import NoiseConfig, measure_rollout

    kwargs = dict(sample_rate_hz=args.sample_rate, amplitude=args.amplitude, method=args.method,
                  resonant=not args.forced_only, force_key=args.force_key,
                  contact_stiffness_n_per_m=args.stiffness, contact_damping_n_s_per_m=args.damping,
                  window_s=tuple(args.window) if args.window else None)  # fmt: skip
    if args.effective_mass is not None:
        kwargs["effective_mass_kg"] = args.effective_mass
    config = NoiseConfig(**kwargs)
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
    print(f"{d['touchdowns']} touchdowns, {d['pulses']} pulses ({d['bottoming_pulses']} bottoming), "
          f"tau 5/50/95% = {d['tau_ms_percentiles_5_50_95']} ms; {d['seconds']['total']:.2f} s")  # fmt: skip
    if "warning" in d:
        print("warning:", d["warning"])
    print("note: simulated proxy for relative comparison; absolute levels are not calibrated")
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
