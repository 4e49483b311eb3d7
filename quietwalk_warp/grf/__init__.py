"""Inverse-dynamics GRF PINN (paper Sec. III-A): dataset format, KAN layers, learned dynamics, training, evaluation,
and the frozen batched predictor used by the env's impact reward.

Heavy modules (torch, h5py, mujoco) load on first use of a name below.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "KAN": "kan", "KANLayer": "kan",
    "DynamicsKAN": "dynamics", "PotentialKAN": "dynamics", "inertial_forces": "dynamics",
    "nominal_mass_matrix": "dynamics", "effort_limits": "dynamics",
    "GRFPINN": "model", "GRFModelConfig": "model", "GRFOutput": "model",
    "LossConfig": "losses", "LossWeights": "losses", "ablation_weights": "losses", "grf_pinn_loss": "losses",
    "DatasetWriter": "data", "DatasetSchemaError": "data", "GRFDataset": "data", "load_dataset": "data",
    "split_sessions": "data", "validate_session": "data",
    "WindowSet": "windows",
    "InsoleModel": "insole", "simulate_insole": "insole",
    "import_log": "csv_log",
    "GRFTrainConfig": "train", "train_grf": "train", "train_ablation": "train", "load_checkpoint": "train",
    "evaluate_checkpoint": "evaluate", "format_table": "evaluate", "grf_metrics": "evaluate",
    "GRFPredictor": "predictor",
    "write_synthetic_dataset": "synthetic",
}  # fmt: skip
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
