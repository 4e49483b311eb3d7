"""Simulated A-weighted footstep noise (MNL / PNL in dBA) from rollouts, driven by each touchdown's collision and
checked against standard impact-sound data (absolute levels are relative unless calibrated).

    from quietwalk_warp.acoustics import measure_rollout, NoiseConfig
    report = measure_rollout("walk.rollout.npz")
    report.mnl_db, report.pnl_db          # (N worlds, 2 mics: left leg, right leg) [dBA]

Modules: ``weighting`` (IEC 61672-1 A/Z weighting, fast time weighting), ``materials`` (layers, plates, floor
constructions), ``presets`` (footwear and floors with sources), ``contact`` (the collision force), ``loaded`` (loaded
collisions on a covering that holds, by superposition), ``impacts`` (touchdowns -> pulses), ``windows`` (500 Hz
touchdown windows), ``radiation`` (floor -> microphone), ``synthesis`` (audio-rate reference path, WAV), ``tables``
(batched fast path), ``measure`` (``measure_rollout``), ``calibrate`` (ISO tapping machine, drop test), ``matrix``
(footwear x surface checks), ``synthetic`` (test rollouts), ``benchmark`` (the speed check), ``commands``
(``quietwalk noise``).
"""

from .materials import Footwear, HeelTip, Layer, Plate, Surface
from .measure import MIC_NAMES, NoiseConfig, NoiseReport, measure_rollout
from .presets import FOOTWEAR, SURFACES, get_footwear, get_surface
from .synthetic import synthetic_rollout, write_rollout

__all__ = [
    "FOOTWEAR",
    "MIC_NAMES",
    "SURFACES",
    "Footwear",
    "HeelTip",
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
