"""Probe: how much would the joint torques (a real G1 logs tau_est) add to GRF prediction beyond the paper's inputs?

A random-feature ridge regression of the true per-foot GRF from one frame of [q, qd, qdd, base ang vel, projected
gravity], with and without tau, on a walking dataset (test = the held-out footwear x surface pairings).
Usage: python scripts/probe_torque_input.py data/grf_walk_v1.h5
"""
import sys

import h5py, numpy as np
f = h5py.File(sys.argv[1] if len(sys.argv) > 1 else 'data/grf_walk_v1.h5', 'r')
keys = sorted(f['sessions'])
import json
meta = {k: json.loads(f['sessions'][k].attrs['meta']) for k in keys}
split = {k: 'test' if (meta[k]['footwear'], meta[k]['surface']) in {('skate_shoe','yoga_mat'),('barefoot','wood')} else 'train' for k in keys}
def feats(s, with_tau):
    x = [s[n][()] for n in ("q", "qd", "qdd", "base_ang_vel", "projected_gravity")]
    if with_tau: x.append(s['tau'][()])
    return np.concatenate(x, 1)
for with_tau in (False, True):
    X = {"train": [], "test": []}; Y = {"train": [], "test": []}
    for k in keys:
        s = f['sessions'][k]; sp = "test" if split[k] == "test" else "train"
        X[sp].append(feats(s, with_tau)); Y[sp].append(s['grf'][()])
    Xtr, Ytr, Xte, Yte = (np.concatenate(v) for v in (X["train"], Y["train"], X["test"], Y["test"]))
    mu, sd = Xtr.mean(0), Xtr.std(0) + 1e-6
    # random Fourier-ish nonlinear features: quadratic of a random projection
    rng = np.random.default_rng(0); P = rng.normal(size=(Xtr.shape[1], 600)) / np.sqrt(Xtr.shape[1])
    phi = lambda X: np.concatenate([np.tanh(((X - mu) / sd) @ P), (X - mu) / sd, np.ones((len(X), 1))], 1)
    A, B = phi(Xtr), phi(Xte)
    W = np.linalg.solve(A.T @ A + 1.0 * np.eye(A.shape[1]), A.T @ Ytr)
    pred = B @ W
    rmse = np.sqrt(((pred - Yte) ** 2).mean(0)); r2 = 1 - ((pred - Yte) ** 2).sum(0) / ((Yte - Yte.mean(0)) ** 2).sum(0)
    print("with tau" if with_tau else "no tau  ", "test rmse", rmse.round(2), "r2", r2.round(4), "n", len(Yte), len(Ytr))
