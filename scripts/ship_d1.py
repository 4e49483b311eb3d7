"""Ship a D1 checkpoint into the package: export (TorchScript + ONNX + layout JSON) and merge the training history,
the device it was trained on and a ``quietwalk play --suite`` evaluation into ``models/d1_policy.json``.

    python scripts/ship_d1.py CHECKPOINT SUITE_JSON "TRAINED_ON TEXT" [--previous OLD_SUITE_JSON]

The checkpoint's light form (no env state) is enough. Writes atomically; the old files stay until the new ones are
complete.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

from quietwalk_warp.io import atomic_write_json
from quietwalk_warp.rl.export import export_checkpoint
from quietwalk_warp.rl.train import read_checkpoint

MODELS = Path(__file__).resolve().parents[1] / "quietwalk_warp" / "models"


def suite_rows(suite: dict) -> dict:
    """The per-command lines of a suite JSON, rounded for reading."""
    return {
        name: {"command": r["command"], "achieved_velocity": [round(v, 3) for v in r["achieved_velocity"]],
               "lin_vel_tracking_error_m_s": round(r["lin_vel_tracking_error_m_s"], 3),
               "yaw_rate_tracking_error_rad_s": round(r["yaw_rate_tracking_error_rad_s"], 3),
               "fall_rate": r["fall_rate"], "landing_force_mean_N": round(r["landing_force_mean_N"], 1),
               "pass": r["judged"]["pass"]}
        for name, r in suite["results"].items()
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("suite_json")
    ap.add_argument("trained_on")
    ap.add_argument("--previous", default=None, help="suite JSON of the policy shipped before, kept for comparison")
    ap.add_argument("--how", default="quietwalk play CKPT --suite --num-envs 16 --seconds 20 (CPU, noise off, "
                    "errors after a 2 s settle)")  # fmt: skip
    args = ap.parse_args()
    ck = read_checkpoint(args.checkpoint)
    suite = json.loads(Path(args.suite_json).read_text())
    with tempfile.TemporaryDirectory() as tmp:
        paths = export_checkpoint(args.checkpoint, tmp)
        meta = json.loads(Path(paths["layout"]).read_text())
        task = ck["train_config"]["task"]
        meta["model"] = f"D1 baseline walking policy (no impact term), PPO (rsl-rl 5.5.1), preset {task}"
        meta["trained_on"] = args.trained_on
        meta["training_history"] = ck["history"]
        meta["git_at_shipping"] = subprocess.check_output(["git", "rev-parse", "HEAD"], text=True).strip()
        meta["evaluation_cpu"] = {"how": args.how, "results_by_command": suite_rows(suite),
                                  "summary": suite["summary"], "targets": suite["targets"]}  # fmt: skip
        if args.previous:
            prev = json.loads(Path(args.previous).read_text())
            meta["previous_shipped_evaluation"] = {"policy": prev["policy"], "results_by_command": suite_rows(prev),
                                                   "summary": prev["summary"]}  # fmt: skip
        staged = {suffix: MODELS / f"d1_policy{suffix}.new" for suffix in (".pt", ".onnx")}
        shutil.copyfile(paths["torchscript"], staged[".pt"])
        shutil.copyfile(paths["onnx"], staged[".onnx"])
        for suffix, new in staged.items():  # both complete before either replaces the shipped file
            new.replace(MODELS / f"d1_policy{suffix}")
        atomic_write_json(MODELS / "d1_policy.json", meta)
    print("shipped", args.checkpoint, "iteration", ck["iteration"], "->", MODELS)


if __name__ == "__main__":
    main()
