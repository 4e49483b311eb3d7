"""Ship a trained GRF PINN run into the package: ``best.pt`` plus a JSON with its config, data, held-out metrics
(from ``quietwalk eval-grf ... --mass-check --json``), the metrics against the true GRF, git revision and history.

    python scripts/ship_grf.py RUN_DIR EVAL_JSON --name grf_pinn_c1_tau --trained-on "TEXT" [--truth-json F]

Writes atomically (the JSON last, so a half-shipped model is never described as complete).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

from quietwalk_warp.io import atomic_write, atomic_write_json, safe_torch_load

MODELS = Path(__file__).resolve().parents[1] / "quietwalk_warp" / "models"
DATA = {
    "files": {
        "grf_sim_v1.h5": "scripted stand-and-sway (weight shifts, squats, arm swings), 796 sessions, 82,278 steps: "
        "`quietwalk collect data/grf_sim_v1.h5 --num-envs 12 --seconds 40 --footwear barefoot sneaker high_heel "
        "--surface concrete wood carpet --test-footwear skate_shoe barefoot --test-surface yoga_mat wood "
        "--test-worlds 2 --seed 3`",
        "grf_walk_v1.h5": "the 553-iteration D1 walking policy tracking held forward / lateral / backward / turn / "
        "mixed commands, 149 sessions, 104,702 steps: `quietwalk collect data/grf_walk_v1.h5 --policy "
        "quietwalk_warp/models/d1_policy.pt --num-envs 12 --seconds 30 --footwear barefoot sneaker high_heel "
        "--surface concrete wood carpet --test-footwear skate_shoe barefoot --test-surface yoga_mat wood "
        "--test-worlds 2 --seed 3`",
        "grf_walk_v2.h5": "the 1,202-iteration D1 walking policy, the same modes, 150 sessions, 104,689 steps: "
        "`quietwalk collect data/grf_walk_v2.h5 --policy quietwalk_warp/models/d1_policy.pt --num-envs 12 "
        "--seconds 30 --footwear barefoot sneaker high_heel --surface concrete wood carpet --test-footwear "
        "skate_shoe barefoot --test-surface yoga_mat wood --test-worlds 2 --seed 4` (only in runs trained on it)",
        "grf_walk_v3.h5": "the 2,087-iteration D1 walking policy, the same modes, 156 sessions, 104,688 steps: "
        "`quietwalk collect data/grf_walk_v3.h5 --policy quietwalk_warp/models/d1_policy.pt --num-envs 12 "
        "--seconds 30 --footwear barefoot sneaker high_heel --surface concrete wood carpet --test-footwear "
        "skate_shoe barefoot --test-surface yoga_mat wood --test-worlds 2 --seed 5` (only in runs trained on it)",
        "grf_walk_v5.h5": "the 2,724-iteration D1 walking policy, the same modes, 156 sessions, 104,688 steps (also "
        "holds tau_mean and imu_acc): `quietwalk collect data/grf_walk_v5.h5 --policy quietwalk_warp/models/"
        "d1_policy.pt --num-envs 12 --seconds 30 --footwear barefoot sneaker high_heel --surface concrete wood carpet "
        "--test-footwear skate_shoe barefoot --test-surface yoga_mat wood --test-worlds 2 --seed 15` (only in runs "
        "trained on it)",
        "grf_walk_v4.h5": "the 2,087-iteration D1 walking policy, held-out footwear never seen in training: "
        "`quietwalk collect data/grf_walk_v4.h5 --policy <2,087-iteration d1_policy.pt> --num-envs 16 --seconds 20 "
        "--footwear barefoot sneaker skate_shoe --surface flat concrete carpet --test-footwear high_heel "
        "--test-surface wood --seed 11` (89,800 steps; holds tau_mean and imu_acc; test = high heels on wood; only in "
        "runs trained on it)",
        "grf_walk_v6.h5": "the 3,115-iteration D1 walking policy, the v3 protocol, 152 sessions, 104,696 steps (holds "
        "tau_mean and imu_acc): `quietwalk collect data/grf_walk_v6.h5 --policy quietwalk_warp/models/d1_policy.pt "
        "--num-envs 12 --seconds 30 --footwear barefoot sneaker high_heel --surface concrete wood carpet "
        "--test-footwear skate_shoe barefoot --test-surface yoga_mat wood --test-worlds 2 --seed 25` (only in runs "
        "trained on it)",
    },
    "committed": False,
    "rate_hz": 50,
    "labels": "grf_insole: 8-cell insole simulation of the true per-foot vertical GRF (mean over the 10 substeps)",
    "train_val": "sessions split 80/20 by whole session; training pairings (barefoot, concrete), (sneaker, wood), "
    "(high_heel, carpet)",
    "test": "held-out sessions (other seeds) with pairings absent from training: (skate_shoe, yoga_mat), "
    "(barefoot, wood)",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("eval_json")
    ap.add_argument("--name", required=True, help="file stem under quietwalk_warp/models, e.g. grf_pinn_c1_tau")
    ap.add_argument("--trained-on", required=True)
    ap.add_argument("--truth-json", default=None, help="eval-grf --target grf --json output (metrics vs truth)")
    ap.add_argument("--data-json", default=None, help="JSON describing the training data (files, commands, splits); "
                    "default: the v1-v6 collections described here")
    ap.add_argument("--extra", default=None, help="JSON file of further keys for the model's JSON (e.g. comparisons)")
    args = ap.parse_args()
    run = Path(args.run)
    ev = json.loads(Path(args.eval_json).read_text())
    metrics = ev[next(iter(ev))]
    ck = safe_torch_load(run / "best.pt")
    hist = json.loads((run / "history.json").read_text())
    weights = ck["config"]["loss"]["weights"]
    model_cfg = ck["config"]["model"]
    inputs = "proprioception + joint torques" if model_cfg.get("torque_input") else "proprioception"
    if model_cfg.get("extra_inputs"):
        inputs += " + " + " + ".join(model_cfg["extra_inputs"])
    meta = {
        "model": "GRF PINN, configuration C1 (full loss"
        + (f" + rigid-body mass prior, weight {weights['mass']}" if weights.get("mass") else "")
        + f", smoothness weight {weights.get('smooth')}), inputs: {inputs}"
        + f", contact model: {model_cfg.get('contact_model', 'vertical')}"
        + (", landing-peak head (trained on grf_max)" if model_cfg.get("peak_head") else ""),
        "file": f"{args.name}.pt",
        "git_revision_at_training": ck.get("git"),  # of the epoch that wrote best.pt
        "git_revision_at_shipping": subprocess.check_output(["git", "rev-parse", "HEAD"], text=True).strip(),
        "train_config": ck["config"],
        "trained_on": args.trained_on,
        "warm_started_from": ck.get("init_from"),  # train-grf --init, or None (trained from scratch)
        "data": json.loads(Path(args.data_json).read_text()) if args.data_json else DATA,
        "metrics_test": metrics,
        "best_epoch": ck["epoch"] + 1,
        "best_val_loss": ck["val"]["loss"],
        "history_tail": hist[-3:],
    }
    if args.truth_json:
        truth = json.loads(Path(args.truth_json).read_text())
        meta["metrics_test_vs_true_grf"] = truth[next(iter(truth))]["overall"]
    if args.extra:
        meta.update(json.loads(Path(args.extra).read_text()))
    old_meta = MODELS / f"{args.name}.json"
    if old_meta.is_file():  # keep what the model it replaces measured, for comparison
        prev = json.loads(old_meta.read_text())
        meta["previous_shipped"] = {"trained_on": prev.get("trained_on"),
                                    "metrics_test_overall": prev.get("metrics_test", {}).get("overall"),
                                    "mass_matrix": prev.get("metrics_test", {}).get("mass_matrix")}  # fmt: skip
    atomic_write(MODELS / f"{args.name}.pt", lambda tmp: shutil.copyfile(run / "best.pt", tmp))
    atomic_write_json(MODELS / f"{args.name}.json", meta)
    print("shipped", run, "->", MODELS / f"{args.name}.pt")


if __name__ == "__main__":
    main()
