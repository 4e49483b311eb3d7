"""Simulated A-weighted footstep noise (MNL / PNL in dBA) from rollouts: a physically grounded proxy for relative
comparison (absolute levels are not calibrated).

    from quietwalk_warp.acoustics import measure_rollout, NoiseConfig
    report = measure_rollout("walk.rollout.npz")
    report.mnl_db, report.pnl_db          # (N worlds, 2 mics: left leg, right leg) [dBA]

Modules: ``weighting`` (IEC 61672-1 A/Z weighting, fast time weighting), ``materials`` (footwear and surface
presets), ``impacts`` (touchdowns, contact pulses), ``radiation`` (floor -> microphone), ``synthesis`` (audio-rate
reference path, WAV), ``tables`` (batched fast path), ``measure`` (``measure_rollout``), ``synthetic`` (test
rollouts), ``commands`` (``quietwalk noise``).
"""

from .materials import FOOTWEAR, SURFACES, Footwear, Layer, Plate, Surface, get_footwear, get_surface
from .measure import MIC_NAMES, NoiseConfig, NoiseReport, measure_rollout
from .synthetic import synthetic_rollout, write_rollout

__all__ = [
    "FOOTWEAR",
    "MIC_NAMES",
    "SURFACES",
    "Footwear",
    "Layer",
    "NoiseConfig",
    "NoiseReport",
    "Plate",
    "Surface",
    "get_footwear",
    "get_surface",
    "measure_rollout",
    "synthetic_rollout",
    "write_rollout",
]
