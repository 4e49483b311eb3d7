"""The ``quietwalk`` command line: thin; parses flags, builds configs, calls the modules.

Every command's errors are one line on stderr and exit code 2; machine-readable output (``--json -``) is the only
thing on stdout. Heavy modules are imported by the command that needs them, so ``--version`` and ``--help`` stay quick.
"""

from __future__ import annotations

import argparse
import sys

PROG = "quietwalk"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default (unless its help already names it, or there is none to show)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text.lower() or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return super()._get_help_string(action)


def add_parser(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    """``sub.add_parser`` with the house formatter (defaults shown): for every command module."""
    kwargs.setdefault("formatter_class", HelpFormatter)
    return sub.add_parser(name, **kwargs)


def _add_demo(sub) -> None:
    p = add_parser(sub, "demo", help="short CPU rollout with the shipped models: GRF stats, a PNG, a rollout file")
    p.add_argument("--num-envs", type=int, default=4, help="worlds (default 4)")
    p.add_argument("--seconds", type=float, default=4.0, help="simulated seconds (default 4)")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N (default cpu)")
    p.add_argument("--seed", type=int, default=0, help="seed of the worlds' reset noise")
    p.add_argument("--policy", default=None, help="exported policy (default: the shipped D1 policy, if present)")
    p.add_argument("--command", type=float, nargs=3, default=(1.0, 0.0, 0.0), metavar=("VX", "VY", "WZ"),
                   help="velocity command for the policy (default 1.0 0 0)")  # fmt: skip
    p.add_argument("--grf-model", default=None,
                   help="GRF PINN checkpoint, or a shipped one: c1 (default; the paper's inputs), c1_tau "
                   "(torque-aware) or c1_imu (step-mean torques + accelerometer, foot-wrench contact)")
    p.add_argument("--no-html", action="store_true", help="skip the meshcat HTML recording")
    from .viz.commands import add_viewer_arguments

    add_viewer_arguments(p)
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")

    def run(args):
        from . import demo

        if args.policy:
            from .io import refuse_unsafe

            refuse_unsafe(args.policy)  # no loader ever unpickles an unchecked file
        return demo.main(args)

    p.set_defaults(func=run)


def _add_bench(sub) -> None:
    p = add_parser(sub, "bench",
                   help="benchmarks (JSON): raw Newton vs env step; 'kernels'; 'grf' (GRF predictor); 'all'")
    p.add_argument("what", nargs="?", default="env", choices=["env", "kernels", "grf", "all", "profile"],
                   help="env: raw Newton vs env step; kernels: ours vs torch; grf: the GRF predictor; all: every one "
                   "but profile; profile: the env step's torch ops and their times (where the overhead over raw goes)")
    p.add_argument("--profile-steps", type=int, default=20, help="bench profile: env steps under the profiler")
    p.add_argument("--device", default="cpu", help="cpu or cuda:N")
    p.add_argument("--num-envs", default="4", help="comma-separated world counts, e.g. 1024,4096,8192")
    p.add_argument("--seconds", type=float, default=3.0, help="timing window per measurement")
    p.add_argument("--json", default=None, help="also write the JSON here ('-': stdout only)")
    p.add_argument("--solver-iterations", type=int, default=None, help="env config override (default 10)")
    p.add_argument("--ls-iterations", type=int, default=None, help="env config override (default 20)")
    p.add_argument("--env-set", action="append", default=[], metavar="FIELD=VALUE",
                   help="any G1EnvConfig field for the env and raw stepping, e.g. solver_tolerance=1e-6 or "
                   "grf_every_substep=false (repeatable; VALUE is read as JSON, else as a string)")
    p.add_argument("--grf-compile", action="store_true",
                   help="bench grf: torch.compile the predictor's forward before the CUDA-graph capture")
    p.add_argument("--grf-model", default=None,
                   help="bench grf: checkpoint(s), or shipped c1 (default) / c1_tau / c1_imu; comma-separated for "
                   "several, e.g. c1,c1_imu")

    def run(args):
        from . import bench

        return bench.main(args)

    p.set_defaults(func=run)


def _global_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description="QuietWalk-Warp: quiet G1 walking on Warp + Newton",
                                     formatter_class=HelpFormatter)  # fmt: skip
    parser.add_argument("--version", action="store_true", help="print versions and exit")
    parser.add_argument("--g1-mjcf", default=None, metavar="PATH",
                        help="G1 MJCF to use for every command (default: $QUIETWALK_G1_MJCF, else the data wheel's "
                        "menagerie g1.xml)")  # fmt: skip
    return parser


def build_parser() -> argparse.ArgumentParser:
    parser = _global_parser()
    # not "command": demo and play have a --command flag (the velocity command) that would overwrite it
    sub = parser.add_subparsers(dest="subcommand", metavar="COMMAND")
    _add_demo(sub)
    _add_bench(sub)
    for module in _COMMAND_MODULES:
        __import__(module, fromlist=["register"]).register(sub)
    for p in sub.choices.values():  # the modules' parsers too: every option shows its default
        if p.formatter_class is argparse.HelpFormatter:
            p.formatter_class = HelpFormatter
    return parser


_COMMAND_MODULES: list[str] = ["quietwalk_warp.rl.commands", "quietwalk_warp.assets.commands", "quietwalk_warp.eval_cli",
                                "quietwalk_warp.acoustics.commands",
                                "quietwalk_warp.eval.collect", "quietwalk_warp.eval.d2_commands",
                                "quietwalk_warp.grf.commands",
                                "quietwalk_warp.viz.commands"]


def versions() -> dict[str, str]:
    """The package's and its main dependencies' versions, read from the installed metadata (imports none of them)."""
    import platform
    from importlib import metadata

    out = {}
    for name, dist in (("quietwalk_warp", "quietwalk-warp"), ("warp", "warp-lang"), ("newton", "newton"),
                       ("mujoco", "mujoco"), ("mujoco_warp", "mujoco-warp"), ("torch", "torch")):  # fmt: skip
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    return out


def check_mjcf(path: str) -> str | None:
    """Why ``path`` cannot be the G1 MJCF (one line), or None if it is a readable MuJoCo XML file."""
    import xml.etree.ElementTree as ET
    from pathlib import Path

    if not Path(path).is_file():
        return f"file not found: {path}"
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return f"{path}: not well-formed XML ({e})"
    except OSError as e:
        return f"{path}: unreadable ({e.strerror or e})"
    if root.tag != "mujoco":
        return f"{path}: not a MuJoCo MJCF file (root element <{root.tag}>, expected <mujoco>)"
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--version" in argv[: _first_command_index(argv)]:  # before a subcommand: answer without building the parser
        args = _global_parser().parse_known_args(argv)[0]
    else:
        parser = build_parser()
        args = parser.parse_args(argv)
    if args.g1_mjcf:
        problem = check_mjcf(args.g1_mjcf)
        if problem:
            print(f"{PROG}: error: --g1-mjcf: {problem}", file=sys.stderr)
            return 2
        import os
        from pathlib import Path

        os.environ["QUIETWALK_G1_MJCF"] = str(Path(args.g1_mjcf).resolve())
    if args.version:
        for k, v in versions().items():
            print(f"{k} {v}")
        return 0
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    from .devices import init_warp_quietly

    init_warp_quietly()
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"{PROG} {args.subcommand}: error: {_one_line(e)}", file=sys.stderr)
        return 2


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__


def _first_command_index(argv: list[str]) -> int:
    """Index of the first subcommand word in ``argv`` (global flags come before it), or len(argv)."""
    i = 0
    while i < len(argv):
        if argv[i] == "--g1-mjcf":
            i += 2
        elif argv[i].startswith("-"):
            i += 1
        else:
            return i
    return len(argv)


if __name__ == "__main__":
    sys.exit(main())
