"""Insole-like measurement of the vertical GRF: 8 sensing cells per foot (noise, bias, gain, saturation, quantisation).

Model, per foot and control step t (all forces in N):

1. Load sharing. The centre of pressure (COP) rolls from heel to toe over each stance: in a contact segment
   (true force > ``contact_threshold_n``) of S steps, step k has progress p = k / (S - 1) and COP position
   x = heel_x + (toe_x - heel_x) p along the foot (0 = heel, 1 = toe). Cell c at ``cell_x[c]`` takes the share
   w_c = exp(-(cell_x[c] - x)^2 / (2 spread^2)) / sum_c(...); outside contact the shares are uniform.
2. Per-cell reading r_c = gain_c * w_c * F + bias_c + n_c with gain_c ~ N(1, gain_std) and bias_c ~ N(0, bias_std)
   drawn once per call (one recording session) and white noise n_c ~ N(0, noise_std).
3. Saturation to the cell's range [0, saturation_n] (cells cannot read negative loads), then quantisation to
   ``quant_step_n`` (round to nearest), as an ADC of the insole electronics does.
4. The foot's measurement is the sum of its 8 cells.

Defaults describe a plausible commercial plantar insole for a 35 kg robot (not a calibrated sensor model):
heel-strike peaks of 1.5-2x body weight on the two heel cells reach the 300 N cell range, so the largest impacts clip.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .data import CELLS_PER_FOOT


@dataclass(frozen=True)
class InsoleModel:
    """Parameters of :func:`simulate_insole` (forces in N; positions along the foot, 0 heel .. 1 toe)."""

    cell_x: tuple[float, ...] = (0.08, 0.08, 0.35, 0.35, 0.65, 0.70, 0.70, 0.92)
    """Cell positions along the foot: 2 heel, 2 midfoot, 3 metatarsal, 1 toe cell."""
    heel_x: float = 0.1
    toe_x: float = 0.85
    spread: float = 0.2
    noise_std_n: float = 1.0
    bias_std_n: float = 1.5
    gain_std: float = 0.05
    saturation_n: float = 300.0
    quant_step_n: float = 0.5
    contact_threshold_n: float = 5.0

    def __post_init__(self):
        if len(self.cell_x) != CELLS_PER_FOOT:
            raise ValueError(f"InsoleModel.cell_x: expected {CELLS_PER_FOOT} cells, got {len(self.cell_x)}")
        for name in ("spread", "saturation_n"):
            if not getattr(self, name) > 0:
                raise ValueError(f"InsoleModel.{name}: must be > 0, got {getattr(self, name)}")
        for name in ("noise_std_n", "bias_std_n", "gain_std", "quant_step_n", "contact_threshold_n"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"InsoleModel.{name}: must be >= 0, got {getattr(self, name)}")

    def to_dict(self) -> dict:
        return asdict(self)


def _stance_progress(force: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-step stance progress in [0, 1] and the contact flag of one foot's force series (T,)."""
    contact = force > threshold
    progress = np.zeros(force.shape[0])
    t = 0
    while t < force.shape[0]:
        if not contact[t]:
            t += 1
            continue
        end = t
        while end < force.shape[0] and contact[end]:
            end += 1
        length = end - t
        progress[t:end] = np.arange(length) / max(length - 1, 1)
        t = end
    return progress, contact


def simulate_insole(
    grf: np.ndarray, rng: np.random.Generator, model: InsoleModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the insoles of one recording session.

    Args:
        grf: (T, 2) true vertical GRF per foot [N].
        rng: randomness for gains, biases (once per call) and noise.
        model: sensor parameters (default ``InsoleModel()``).

    Returns:
        (grf_insole (T, 2), cells (T, 2, 8)), float32 [N].
    """
    model = model or InsoleModel()
    grf = np.asarray(grf, dtype=np.float64)
    if grf.ndim != 2 or grf.shape[1] != 2:
        raise ValueError(f"simulate_insole: grf must have shape (T, 2), got {grf.shape}")
    if not np.all(np.isfinite(grf)):
        raise ValueError(
            f"simulate_insole: grf has non-finite values at row {int(np.flatnonzero(~np.isfinite(grf).all(1))[0])}"
        )
    cell_x = np.asarray(model.cell_x)
    T = grf.shape[0]
    cells = np.zeros((T, 2, CELLS_PER_FOOT))
    for foot in range(2):
        force = np.maximum(grf[:, foot], 0.0)
        progress, contact = _stance_progress(force, model.contact_threshold_n)
        cop = model.heel_x + (model.toe_x - model.heel_x) * progress
        share = np.exp(-((cell_x[None, :] - cop[:, None]) ** 2) / (2.0 * model.spread**2))
        share[~contact] = 1.0
        share /= share.sum(axis=1, keepdims=True)
        gain = 1.0 + model.gain_std * rng.standard_normal(CELLS_PER_FOOT)
        bias = model.bias_std_n * rng.standard_normal(CELLS_PER_FOOT)
        noise = model.noise_std_n * rng.standard_normal((T, CELLS_PER_FOOT))
        reading = np.clip(gain * share * force[:, None] + bias + noise, 0.0, model.saturation_n)
        if model.quant_step_n > 0:
            reading = np.round(reading / model.quant_step_n) * model.quant_step_n
        cells[:, foot] = reading
    return cells.sum(axis=2).astype(np.float32), cells.astype(np.float32)


def insole_label_floor(
    grf: np.ndarray, rng: np.random.Generator, model: InsoleModel | None = None, draws: int = 32
) -> np.ndarray:
    """The part of an insole label no predictor can know: its variance over insole draws at a fixed true force.

    A predictor that knows the true force exactly and the sensor model, but not the session's drawn gains, biases and
    noise, is best off predicting the mean reading; its squared error against one label is then this variance. So the
    RMSE of any predictor against insole labels is at least ``sqrt(mean(floor))`` (per foot), and a target below that
    cannot be met by learning the force.

    Args:
        grf: (T, 2) true vertical GRF per foot [N] (one recording session, as for :func:`simulate_insole`).
        draws: insole sessions drawn (>= 2).

    Returns:
        (T, 2) variance of the label [N^2].
    """
    if not (isinstance(draws, int) and draws >= 2):
        raise ValueError(f"insole_label_floor: draws must be an int >= 2, got {draws!r}")
    readings = np.stack([simulate_insole(grf, rng, model)[0] for _ in range(draws)]).astype(np.float64)
    return readings.var(axis=0, ddof=1)
