"""The trained artifacts shipped with the package (D1, D2 and its three controls, GRF PINNs), each with a JSON of its
provenance."""

from __future__ import annotations

from pathlib import Path

MODELS = Path(__file__).resolve().parent
SHIPPED_GRF_MODELS = {"c1": "grf_pinn_c1.pt", "c1_tau": "grf_pinn_c1_tau.pt", "c1_imu": "grf_pinn_c1_imu.pt"}
"""Short names of the shipped GRF PINNs: c1 (the paper's inputs; the default), c1_tau (also reads the joint torques)
and c1_imu (also reads the step-mean joint torques and the pelvis accelerometer, projects onto the 6D foot wrench)."""


def grf_model_path(name_or_path: str | None) -> Path:
    """A GRF checkpoint path from a shipped model's short name (None: ``c1``) or a file path."""
    if not name_or_path:
        return MODELS / SHIPPED_GRF_MODELS["c1"]
    if name_or_path in SHIPPED_GRF_MODELS:
        return MODELS / SHIPPED_GRF_MODELS[name_or_path]
    path = Path(name_or_path)
    if not path.exists() and path.suffix == "" and len(path.parts) == 1:  # a name, not a path: say which exist
        raise ValueError(f"GRF model {name_or_path!r}: neither a file nor a shipped model; shipped: "
                         f"{', '.join(SHIPPED_GRF_MODELS)} (or give a checkpoint path)")  # fmt: skip
    return path
