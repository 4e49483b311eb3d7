"""CLI: ``quietwalk view ROLLOUT --html OUT [--worlds 0,1] [--max-frames N]``; helpers for ``--viewer meshcat``."""

from __future__ import annotations

import json


def _view(args) -> int:
    from ..eval.rollout import load_rollout
    from .g1_scene import SceneConfig, parse_worlds, write_rollout_html

    if not args.html:
        raise ValueError("view: pass --html OUT.html (the page to write)")
    arrays, meta = load_rollout(args.rollout)
    n_worlds = int(arrays["grf"].shape[1])
    worlds = parse_worlds(args.worlds, n_worlds) if args.worlds else None
    cfg = SceneConfig(grf_scale=args.grf_scale / 1000.0, grf_key=args.grf)
    info = write_rollout_html(arrays, args.html, worlds=worlds, max_frames=args.max_frames, meta=meta, cfg=cfg)
    info["mb"] = round(info["bytes"] / 1e6, 2)
    print(json.dumps({k: v for k, v in info.items() if k not in ("offsets", "camera")}))
    return 0


def register(sub) -> None:
    p = sub.add_parser("view", help="write a rollout as one self-contained meshcat HTML page (open offline, scrub)")
    p.add_argument("rollout", help="a *.rollout.npz (quietwalk demo / play --record)")
    p.add_argument("--html", required=True, help="output .html")
    p.add_argument("--worlds", default=None, help="comma-separated rollout world indices (default: all)")
    p.add_argument("--max-frames", type=int, default=500, help="frames kept at most (default 500)")
    p.add_argument("--grf", default="grf_mean", choices=["grf_mean", "grf_max", "grf"], help="GRF drawn as arrows")
    p.add_argument("--grf-scale", type=float, default=1.0, help="arrow length per newton [mm/N] (default 1)")
    p.set_defaults(func=_view)


def add_viewer_arguments(parser) -> None:
    """``--viewer {none,meshcat}``, ``--zmq-url``, ``--viewer-worlds`` for commands that can show a live viewer."""
    parser.add_argument("--viewer", default="none", choices=["none", "meshcat"],
                        help="live viewer: meshcat starts its server on 127.0.0.1 and prints the page URL")  # fmt: skip
    parser.add_argument("--zmq-url", default=None, help="meshcat zmq URL, tcp://127.0.0.1:PORT (default: first free)")
    parser.add_argument("--viewer-worlds", default="0", help="worlds shown live, comma-separated (default 0)")


def live_viewer_from_args(args, env):
    """A :class:`~.g1_scene.G1LiveViewer` for ``env`` when ``args.viewer == "meshcat"``, else None (no cost)."""
    if getattr(args, "viewer", "none") != "meshcat":
        return None
    from .g1_scene import G1LiveViewer, parse_worlds

    live = G1LiveViewer(env, parse_worlds(args.viewer_worlds, env.num_envs), zmq_url=args.zmq_url)
    print(f"meshcat viewer: {live.url}")
    return live
