"""Probe: how much would inputs beyond the paper's (joint torques, the pelvis accelerometer) add to GRF prediction?

A random-feature ridge regression of the true per-foot GRF from one frame of [q, qd, qdd, base ang vel, projected
gravity] plus optional extra fields, on a walking dataset (test = the sessions the file marks ``split="test"``, the
held-out footwear x surface pairings). Extras: ``tau`` (last-substep PD torque), ``tau_mean`` (its mean over the
step), ``imu_acc`` (pelvis specific force, step mean); variants the file lacks are skipped.
Usage: python scripts/probe_torque_input.py data/grf_walk_v1.h5 [--json out.json]
"""

import argparse
import json

import numpy as np

from quietwalk_warp.grf.data import FEATURE_FIELDS, load_dataset

VARIANTS = {
    "paper inputs": (),
    "+ tau": ("tau",),
    "+ tau_mean": ("tau_mean",),
    "+ imu_acc": ("imu_acc",),
    "+ tau + imu_acc": ("tau", "imu_acc"),
    "+ tau_mean + imu_acc": ("tau_mean", "imu_acc"),
}

parser = argparse.ArgumentParser()
parser.add_argument("dataset", nargs="?", default="data/grf_walk_v1.h5")
parser.add_argument("--json", default=None)
args = parser.parse_args()
dataset = load_dataset(args.dataset)
results = {}
for variant, extra in VARIANTS.items():
    if not all(name in s.arrays for s in dataset.sessions for name in extra):
        continue
    X = {"train": [], "test": []}
    Y = {"train": [], "test": []}
    for s in dataset.sessions:
        part = "test" if s.meta.get("split") == "test" else "train"
        X[part].append(np.concatenate([s.arrays[name] for name in FEATURE_FIELDS + extra], axis=1))
        Y[part].append(s.arrays["grf"])
    Xtr, Ytr, Xte, Yte = (np.concatenate(v) for v in (X["train"], Y["train"], X["test"], Y["test"]))
    mu, sd = Xtr.mean(0), Xtr.std(0) + 1e-6
    # 600 random tanh features of the standardised frame, plus the frame itself and a bias
    P = np.random.default_rng(0).normal(size=(Xtr.shape[1], 600)) / np.sqrt(Xtr.shape[1])
    phi = lambda X: np.concatenate([np.tanh(((X - mu) / sd) @ P), (X - mu) / sd, np.ones((len(X), 1))], 1)  # noqa: E731
    A, B = phi(Xtr), phi(Xte)
    W = np.linalg.solve(A.T @ A + 1.0 * np.eye(A.shape[1]), A.T @ Ytr)
    pred = B @ W
    rmse = np.sqrt(((pred - Yte) ** 2).mean(0))
    r2 = 1 - ((pred - Yte) ** 2).sum(0) / ((Yte - Yte.mean(0)) ** 2).sum(0)
    results[variant] = {"rmse_n": rmse.round(2).tolist(), "r2": r2.round(4).tolist(), "test": len(Yte), "train": len(Ytr)}
    print(f"{variant:22s} test RMSE L/R {rmse.round(2)} N, R^2 {r2.round(4)} (n test {len(Yte)}, train {len(Ytr)})")
if args.json:
    json.dump({"dataset": args.dataset, "results": results}, open(args.json, "w"), indent=1)
