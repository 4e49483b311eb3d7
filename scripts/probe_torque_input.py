"""Probe: how much would the joint torques (a real G1 logs tau_est) add to GRF prediction beyond the paper's inputs?

A random-feature ridge regression of the true per-foot GRF from one frame of [q, qd, qdd, base ang vel, projected
gravity], with and without tau, on a walking dataset (test = the sessions the file marks ``split="test"``, the
held-out footwear x surface pairings).
Usage: python scripts/probe_torque_input.py data/grf_walk_v1.h5
"""

import sys

import numpy as np

from quietwalk_warp.grf.data import FEATURE_FIELDS, load_dataset

dataset = load_dataset(sys.argv[1] if len(sys.argv) > 1 else "data/grf_walk_v1.h5")
for with_tau in (False, True):
    fields = FEATURE_FIELDS + (("tau",) if with_tau else ())
    X = {"train": [], "test": []}
    Y = {"train": [], "test": []}
    for s in dataset.sessions:
        part = "test" if s.meta.get("split") == "test" else "train"
        X[part].append(np.concatenate([s.arrays[name] for name in fields], axis=1))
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
    print("with tau" if with_tau else "no tau  ", "test rmse", rmse.round(2), "r2", r2.round(4),
          "n", len(Yte), len(Ytr))
