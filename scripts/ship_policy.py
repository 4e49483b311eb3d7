"""Ship a trained policy into the package: ``<name>_policy.pt`` (TorchScript), ``.onnx`` and ``.json`` in
``quietwalk_warp/models/`` (or ``--out``). The JSON holds the observation/action layout, the training config, the git
revisions (training and shipping), the warm start, the curriculum history, the training history and the evaluations.

    python scripts/ship_policy.py CHECKPOINT --name d2 --trained-on "TEXT" --eval out/eval/paper.json \\
        [--suite SUITE_JSON] [--critic CRITIC_JSON] [--pick PICK_JSON] [--previous OLD_SUITE_JSON]

``--name`` is one of ``SHIPPED`` (d1, d2, d2_oracle, d1_continued, contact_velocity: the checkpoint's preset must be
that policy's) or any other lower-case name (its preset is then not checked). The checkpoint's light form (no env
state) is enough. Every file must stay under 10 MB. Writes atomically: the old files stay until the new ones are
complete, and the JSON comes last (a half-shipped policy is never described as complete).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import tempfile
from pathlib import Path

from quietwalk_warp.io import atomic_write_json, git_revision
from quietwalk_warp.rl.config import final_alpha
from quietwalk_warp.rl.export import export_checkpoint
from quietwalk_warp.rl.train import read_checkpoint

MODELS = Path(__file__).resolve().parents[1] / "quietwalk_warp" / "models"
MAX_BYTES = 10 * 2**20
"""Each shipped file's size limit (the package stays small enough to install anywhere)."""
SHIPPED = {
    "d1": ("g1-flat", "D1 baseline walking policy (no impact term)"),
    "d2": ("g1-quiet", "D2 QuietWalk policy: impact term -alpha (f_L^2 + f_R^2) on the frozen GRF predictor's forces"),
    "d2_oracle": ("g1-quiet-oracle", "D2-oracle control: D2's impact term on the simulator's true GRF"),
    "d1_continued": ("g1-d1-continued", "D1-continued control: D2's curriculum and iterations with alpha = 0"),
    "contact_velocity": ("g1-contact-velocity", "contact-velocity control: a touchdown-speed penalty instead of the "
                         "force critic"),
}  # fmt: skip
"""name -> (the preset its checkpoint must come from, the description its JSON opens with)."""


def suite_rows(suite: dict) -> dict:
    """The per-command lines of a ``quietwalk play --suite --json`` file, rounded for reading."""
    r3 = lambda v: None if v is None else round(v, 3)  # noqa: E731
    return {
        name: {"command": r["command"], "achieved_velocity": [r3(v) for v in r.get("achieved_velocity") or []],
               "lin_vel_tracking_error_m_s": r3(r.get("lin_vel_tracking_error_m_s")),
               "mean_velocity_error_m_s": r3(r.get("mean_velocity_error_m_s")),
               "yaw_rate_tracking_error_rad_s": r3(r.get("yaw_rate_tracking_error_rad_s")),
               "fall_rate": r.get("fall_rate"), "landing_force_mean_N": r3(r.get("landing_force_mean_N")),
               "pass": r["judged"]["pass"], "gait_failed": r["judged"].get("gait_failed") or []}
        for name, r in suite["results"].items()
    }  # fmt: skip


def curriculum_record(ckpt: dict) -> dict:
    """The curriculum's stages as configured, the stage at the end and when each was entered (the checkpoint's own
    record; older checkpoints: the first history row of each stage, iterations as logged)."""
    stages = ckpt["train_config"].get("curriculum", [])
    state = ckpt.get("curriculum", {})
    idx = int(state.get("stage_index", -1))
    entered = state.get("entered")
    if not entered:
        entered, last = [], None
        for row in ckpt.get("history", []):
            if row.get("stage") != last:
                entered.append({"stage": row.get("stage"), "first_logged_iteration": row.get("iteration")})
                last = row.get("stage")
    return {"stages": stages, "stage_at_end": stages[idx]["name"] if 0 <= idx < len(stages) else None,
            "entered": entered, "final_alpha": final_alpha(ckpt["train_config"])}  # fmt: skip


def paper_evaluation(path: str | Path, policy: str) -> dict:
    """One policy's cells of a ``quietwalk eval --protocol paper`` JSON, with that evaluation's config."""
    result = json.loads(Path(path).read_text())
    if policy not in result.get("policies", {}):
        raise SystemExit(f"--eval {path}: no policy {policy!r} in it (it has {sorted(result.get('policies', {}))}); "
                         "pass --eval-name")  # fmt: skip
    return {"protocol": result.get("protocol"), "config": result.get("config"),
            "cells": result["policies"][policy]["cells"]}  # fmt: skip


def build_meta(ckpt: dict, layout: dict, args) -> dict:
    """The shipped JSON: the export's layout and training summary, then provenance and evaluations."""
    task = ckpt["train_config"]["task"]
    meta = dict(layout)
    what = SHIPPED[args.name][1] if args.name in SHIPPED else f"policy of preset {task}"
    meta["model"] = f"{what}; PPO (rsl-rl 5.5.1), preset {task}"
    meta.update(name=args.name, trained_on=args.trained_on, train_config=ckpt["train_config"],
                git_at_training=ckpt.get("git"), git_at_shipping=git_revision(), init_source=ckpt.get("init_source"),
                reward_critic=ckpt.get("reward_critic"),
                curriculum=curriculum_record(ckpt), training_history=ckpt.get("history", []))  # fmt: skip
    if args.suite:
        suite = json.loads(Path(args.suite).read_text())
        meta["evaluation_cpu"] = {"how": args.how, "results_by_command": suite_rows(suite),
                                  "summary": suite["summary"], "targets": suite.get("targets")}  # fmt: skip
    if args.eval:
        meta["evaluation_paper"] = paper_evaluation(args.eval, args.eval_name or args.name)
    for key, path in (("critic_check", args.critic), ("alpha_sweep", args.pick)):
        if path:
            meta[key] = json.loads(Path(path).read_text())
    if args.previous:
        prev = json.loads(Path(args.previous).read_text())
        meta["previous_shipped_evaluation"] = {"policy": prev.get("policy"), "results_by_command": suite_rows(prev),
                                               "summary": prev["summary"]}  # fmt: skip
    return meta


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", help="the run's checkpoint.pt (or its light form)")
    ap.add_argument("--name", required=True, help=f"shipped as <name>_policy.*: one of {sorted(SHIPPED)} or another")
    ap.add_argument("--trained-on", required=True, help="device, minutes and pieces of the training, in words")
    ap.add_argument("--suite", default=None, help="quietwalk play CKPT --suite --json file")
    ap.add_argument("--how", default="quietwalk play CKPT --suite --num-envs 16 --seconds 20 (CPU, noise off, "
                    "errors after a 2 s settle)", help="how --suite was measured")  # fmt: skip
    ap.add_argument("--eval", default=None, help="quietwalk eval --protocol paper's paper.json holding this policy")
    ap.add_argument("--eval-name", default=None, help="the policy's name in --eval (default --name)")
    ap.add_argument("--critic", default=None, help="quietwalk d2 critic --json file (D2: the exploitation check)")
    ap.add_argument("--pick", default=None, help="quietwalk d2 pick --json file (D2: the alpha sweep it came from)")
    ap.add_argument("--previous", default=None, help="suite JSON of the policy shipped before, kept for comparison")
    ap.add_argument("--out", default=str(MODELS), help="folder to ship into")
    args = ap.parse_args(argv)
    if not re.fullmatch(r"[a-z0-9][a-z0-9_]*", args.name):
        ap.error(f"--name {args.name!r}: lower-case letters, digits and underscores")
    if not (args.suite or args.eval):
        ap.error("give an evaluation: --suite and/or --eval (a policy is not shipped unmeasured)")
    return args


def main(argv=None) -> dict[str, Path]:
    args = parse_args(argv)
    ck = read_checkpoint(args.checkpoint)
    task = ck["train_config"]["task"]
    if args.name in SHIPPED and SHIPPED[args.name][0] != task:
        raise SystemExit(f"--name {args.name}: expects a checkpoint of preset {SHIPPED[args.name][0]}, this one is {task}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{args.name}_policy"
    with tempfile.TemporaryDirectory() as tmp:
        paths = export_checkpoint(args.checkpoint, tmp)
        meta = build_meta(ck, json.loads(Path(paths["layout"]).read_text()), args)
        json_tmp = atomic_write_json(Path(tmp) / "meta.json", meta)
        files = {".pt": paths["torchscript"], ".onnx": paths["onnx"], ".json": json_tmp}
        too_big = {s: p.stat().st_size for s, p in files.items() if p.stat().st_size >= MAX_BYTES}
        if too_big:
            raise SystemExit(f"{stem}: over the {MAX_BYTES / 2**20:.0f} MB limit: {too_big} bytes; nothing shipped")
        staged = {suffix: out / f"{stem}{suffix}.new" for suffix in (".pt", ".onnx")}
        for suffix, new in staged.items():
            shutil.copyfile(files[suffix], new)
        for suffix, new in staged.items():  # both complete before either replaces the shipped file
            new.replace(out / f"{stem}{suffix}")
        atomic_write_json(out / f"{stem}.json", meta)
    shipped = {suffix: out / f"{stem}{suffix}" for suffix in (".pt", ".onnx", ".json")}
    print("shipped", args.checkpoint, "iteration", ck["iteration"], "as", stem, "->", out)
    return shipped


if __name__ == "__main__":
    main()
