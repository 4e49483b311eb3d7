"""Does the critic's total vertical force agree with the body's? An offline check of a GRF checkpoint on GRF
dataset files: per-foot step-mean forces as predicted, and rescaled so that their sum is the pelvis accelerometer's
vertical specific force times the robot's nominal mass (the floating base's momentum balance, read off the IMU the
critic already sees), against the simulator's true step-mean GRF.

    python tools/critic_total_check.py MODEL FILE.h5 [FILE.h5 ...] [--split all|test]

Variants: ``raw`` (the checkpoint as is); ``imu_total`` (the split of ``raw``, the total from the IMU);
``imu_floor`` (``raw`` where its total is at least the IMU's, else the split of ``raw`` times the IMU's total: a
penalty that cannot be lowered by under-reading the total). Per file: RMSE per foot [N], bias [N], and
predicted / true mean of f_L^2 + f_R^2.
"""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np
import torch

from quietwalk_warp.grf.data import load_dataset
from quietwalk_warp.grf.evaluate import RATE_HZ, checkpoint_split_sessions, predict_windows
from quietwalk_warp.grf.critic import foot_split, imu_total_force, momentum_floor
from quietwalk_warp.grf.train import load_checkpoint
from quietwalk_warp.grf.windows import WindowSet
from quietwalk_warp.models import grf_model_path
from quietwalk_warp.robot import g1_mjcf_path


def nominal_mass_kg() -> float:
    """[kg] the G1 model's total mass (every body of the MJCF; no footwear, no payload)."""
    return float(mujoco.MjModel.from_xml_path(str(g1_mjcf_path())).body_mass.sum())


def variants(raw: np.ndarray, acc: np.ndarray, grav: np.ndarray,
             mass: float) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The critic's forces (N, 2) [N] under each rule (module docstring), and the IMU's total (N,) [N]."""
    t = lambda a: torch.as_tensor(a, dtype=torch.float64)  # noqa: E731
    total = imu_total_force(t(acc), t(grav), mass)
    return {"raw": np.clip(raw, 0.0, None), "imu_total": (foot_split(t(raw)) * total.unsqueeze(-1)).numpy(),
            "imu_floor": momentum_floor(t(raw), t(acc), t(grav), mass).numpy()}, total.numpy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("files", nargs="+")
    ap.add_argument("--split", default="all")
    args = ap.parse_args()
    model, ckpt = load_checkpoint(grf_model_path(args.model), "cpu")
    mass = nominal_mass_kg()
    report = {"model": args.model, "nominal_mass_kg": mass, "files": {}}
    for path in args.files:
        ds = load_dataset(path, expected_rate_hz=RATE_HZ)
        sessions = checkpoint_split_sessions(ckpt, ds, args.split)
        w = WindowSet(sessions, history=model.config.history, label="grf", motion_modes=ds.motion_modes,
                      device="cpu", fields=model.config.feature_fields)  # fmt: skip
        raw, _ = predict_windows(model, w)
        last = w.frame_index(torch.arange(len(w)))[:, -1]
        truth = w.labels[last].numpy()
        frame = last.numpy()  # frames are the sessions' steps, concatenated in order
        acc = np.concatenate([s.arrays["imu_acc"] for s in sessions])[frame]
        grav = np.concatenate([s.arrays["projected_gravity"] for s in sessions])[frame]
        preds, total = variants(raw, acc, grav, mass)
        row = {"windows": int(len(truth)), "true_total_mean_n": float(truth.sum(-1).mean()),
               "imu_total_rmse_n": float(np.sqrt(((total - truth.sum(-1)) ** 2).mean()))}
        f2_true = (truth ** 2).sum(-1).mean()
        for name, pred in preds.items():
            err = pred - truth
            row[name] = {"rmse_n": [round(float(v), 1) for v in np.sqrt((err ** 2).mean(0))],
                         "bias_n": [round(float(v), 1) for v in err.mean(0)],
                         "f2_pred_over_true": round(float((pred ** 2).sum(-1).mean() / f2_true), 3),
                         "total_mean_n": round(float(pred.sum(-1).mean()), 1)}
        report["files"][path] = row
        print(path, json.dumps(row))
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
