"""The footstep-noise measure: a rollout -> MNL / PNL [dBA] per microphone and world (and LZ for reference).

    report = measure_rollout("walk.rollout.npz")                 # footwear/surface from meta
    report = measure_rollout(arrays, surface="carpet", config=NoiseConfig(loading=False))
    print(report.format_table()); report.mnl_db  # (N worlds, 2 mics: left leg, right leg)

Pipeline: touchdowns (``impacts``, with 500 Hz windows where the rollout has them) -> per touchdown the collision
(touchdown speed x the footwear x surface contact, ``contact``) and the body-weight loading -> floor radiation to two
leg-mounted microphones 15 cm above the floor (``radiation``) -> A (and Z) weighting + fast time weighting
(``weighting``). MNL is the energy mean of L_AF over the walking window (= LAeq of the window, the meter starting from
rest at its start), PNL the max of L_AF (LAFmax). Averages over worlds are arithmetic means of the dB values (the
paper averages trials this way). Level differences between floors and footwear are checked against standard
impact-sound data (``calibrate``); absolute levels are relative (not calibrated to a measured SPL).

``method="fast"`` (default) scores all worlds through ``tables``; ``method="exact"`` synthesises every world at
audio rate (one world at a time, ~0.3 s each). ``curve_worlds`` always get audio-rate L_AF(t) curves.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .contact import ContactShape
from .impacts import Pulses, Touchdowns, detect_touchdowns, impact_pulses, mass_grid
from .materials import Footwear, Surface
from .presets import get_footwear, get_surface
from .radiation import microphone_distances
from .rollout import load_rollout
from .synthesis import LevelCurve, synthesize_world, world_levels
from .tables import score_pulses
from .weighting import MIN_A_WEIGHTING_RATE_HZ, level_db

__all__ = ["MIC_NAMES", "NoiseConfig", "NoiseReport", "measure_rollout", "prepare_pulses"]

MIC_NAMES = ("left_leg", "right_leg")
LEVEL_NOTE = ("levels are relative: differences between floors, footwear and policies are checked against standard "
              "impact-sound data (quietwalk noise calibrate); absolute dBA are not calibrated to a measured SPL")


@dataclass
class NoiseConfig:
    """Settings of the noise measure (validated on construction; bad values raise ValueError naming the field)."""

    sample_rate_hz: float = 96000.0
    """Audio rate [Hz] for synthesis and weighting (>= 96 kHz keeps the A-weighting exact to 20 kHz)."""
    weighting_design: str = "matched_z"
    """'matched_z' or 'bilinear' (see ``weighting``)."""
    effective_mass_kg: float = 1.5
    """Leg mass arrested by the collision [kg]: G1 foot + ankle links 0.68 kg (MJCF) + ~40% of the 1.93 kg shank
    (est.); the footwear's mass is added. Used where a touchdown's own arrested mass is not known (see
    ``impact_mass``)."""
    impact_mass: str = "measured"
    """'measured': a touchdown with a 500 Hz window collides with the mass its window shows arrested
    (``windows.TouchdownWindows.arrested_mass_kg``: a compliant landing brings less of the leg and body, so the same
    striking speed sounds quieter); 'fixed': every collision is of ``effective_mass_kg`` + the shoe."""
    loading: bool = True
    """Add each touchdown's body-weight loading (the rest of the onset impulse as a slow pulse) to its collision."""
    loading_through_contact: bool = True
    """On a covering that can bottom out, also drive the collision's mass with the loading (``contact``)."""
    onset_s: float = 0.02
    """Stance onset [s] over which the GRF is integrated (the loading pulse carries it, less the collision's)."""
    force_key: str = "grf_mean"
    """Rollout array giving the vertical GRF ('grf_mean', 'grf', 'grf_max', 'grf_pred')."""
    mic_height_m: float = 0.15
    mic_offset_m: float = 0.05
    """Horizontal offset [m] of each leg's microphone from that foot's sole centre (est.)."""
    window_s: tuple[float, float] | None = None
    """Walking window [s] from the rollout start; None: the whole rollout."""
    method: str = "fast"
    """'fast' (tables, all worlds batched) or 'exact' (audio-rate synthesis of every world)."""
    resonant: bool = True
    """Include the floor's resonant (modal) radiation, not just the forced part."""
    modes_per_octave: int = 48
    resonant_tail_s: float = 1.0
    contact_stiffness_n_per_m: float | None = None
    """Override: contact stiffness [N/m] of the whole foot-floor contact (a flat sole on a rigid floor then)."""
    contact_damping_n_s_per_m: float | None = None
    """Override: contact damping [N s/m] (with the stiffness override; default 20 % of critical)."""

    def __post_init__(self) -> None:
        fs = float(self.sample_rate_hz)
        if not (math.isfinite(fs) and fs >= MIN_A_WEIGHTING_RATE_HZ):
            raise ValueError(f"sample_rate_hz must be >= {MIN_A_WEIGHTING_RATE_HZ:g} Hz, got {self.sample_rate_hz}")
        if fs != round(fs):
            raise ValueError(f"sample_rate_hz must be a whole number of Hz, got {fs}")
        self.sample_rate_hz = fs
        if self.weighting_design not in ("matched_z", "bilinear"):
            raise ValueError(f"weighting_design must be 'matched_z' or 'bilinear', got {self.weighting_design!r}")
        if self.method not in ("fast", "exact"):
            raise ValueError(f"method must be 'fast' or 'exact', got {self.method!r}")
        if self.impact_mass not in ("measured", "fixed"):
            raise ValueError(f"impact_mass must be 'measured' or 'fixed', got {self.impact_mass!r}")
        for name in ("effective_mass_kg", "mic_height_m", "resonant_tail_s", "onset_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.mic_offset_m) and self.mic_offset_m >= 0):
            raise ValueError(f"mic_offset_m must be >= 0, got {self.mic_offset_m!r}")
        if int(self.modes_per_octave) != self.modes_per_octave or self.modes_per_octave < 1:
            raise ValueError(f"modes_per_octave must be an integer >= 1, got {self.modes_per_octave!r}")
        if self.contact_damping_n_s_per_m is not None and self.contact_stiffness_n_per_m is None:
            raise ValueError("contact_damping_n_s_per_m needs contact_stiffness_n_per_m (the override sets both)")
        for name in ("contact_stiffness_n_per_m", "contact_damping_n_s_per_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and (v > 0 if "stiffness" in name else v >= 0)):
                raise ValueError(f"{name} must be {'> 0' if 'stiffness' in name else '>= 0'}, got {v!r}")
        if self.window_s is not None:
            t0, t1 = (float(t) for t in self.window_s)
            if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
                raise ValueError(f"window_s must be (t0, t1) with 0 <= t0 < t1, got {self.window_s!r}")
            self.window_s = (t0, t1)


@dataclass
class NoiseReport:
    """Footstep-noise levels [dB re 20 uPa]; arrays are (N worlds, 2 mics: left leg, right leg); -inf = silent."""

    mnl_db: np.ndarray
    """Mean noise level: energy mean of L_AF over the window."""
    pnl_db: np.ndarray
    """Peak noise level: max of L_AF (LAFmax)."""
    lz_mean_db: np.ndarray
    """Energy mean of L_ZF (20 Hz - 20 kHz), for reference."""
    lz_max_db: np.ndarray
    footwear: list[str]
    surface: list[str]
    touchdown_counts: np.ndarray
    """(N, 2 feet) touchdowns in the window."""
    touchdown_speed_mps: np.ndarray
    """(N,) [m/s] the median over a world's touchdowns in the window of the speed its collision pulses were sized
    from (the foot's lowest point just before the force rises, off the 500 Hz windows where the rollout has them);
    NaN for a world without one."""
    impact_mass_kg: np.ndarray
    """(N,) [kg] the median over a world's touchdowns in the window of the mass its collisions were sized with (the
    arrested mass off the 500 Hz windows with ``impact_mass="measured"``, else the fixed leg mass + shoe); NaN for a
    world without a touchdown."""
    window_s: tuple[float, float]
    config: NoiseConfig
    curves: dict[int, LevelCurve] = field(default_factory=dict)
    """Audio-rate L_AF(t) / L_ZF(t) of the requested worlds."""
    pressure: dict[int, np.ndarray] = field(default_factory=dict)
    """(2, n) unweighted pressure [Pa] of the requested worlds (``keep_pressure=True``)."""
    diagnostics: dict = field(default_factory=dict)

    @property
    def num_worlds(self) -> int:
        return int(self.mnl_db.shape[0])

    @staticmethod
    def _mean(a: np.ndarray) -> np.ndarray:
        finite = np.isfinite(a)
        with np.errstate(invalid="ignore"):
            return np.where(finite.any(0), np.where(finite, a, 0.0).sum(0) / np.maximum(finite.sum(0), 1), -np.inf)

    @property
    def mean_mnl_db(self) -> np.ndarray:
        """(2,) arithmetic mean over worlds (silent worlds left out)."""
        return self._mean(self.mnl_db)

    @property
    def mean_pnl_db(self) -> np.ndarray:
        return self._mean(self.pnl_db)

    def summary(self) -> dict:
        """JSON-ready dict (-inf written as None)."""
        clean = lambda a: [[None if not np.isfinite(v) else round(float(v), 3) for v in row] for row in a]  # noqa: E731
        cfg = asdict(self.config)
        return {
            "microphones": list(MIC_NAMES),
            "window_s": list(self.window_s),
            "footwear": self.footwear,
            "surface": self.surface,
            "mnl_dba": clean(self.mnl_db),
            "pnl_dba": clean(self.pnl_db),
            "lz_mean_db": clean(self.lz_mean_db),
            "lz_max_db": clean(self.lz_max_db),
            "mean_mnl_dba": clean(self.mean_mnl_db[None])[0],
            "mean_pnl_dba": clean(self.mean_pnl_db[None])[0],
            "touchdown_counts": self.touchdown_counts.tolist(),
            "config": cfg,
            "diagnostics": self.diagnostics,
            "note": LEVEL_NOTE,
        }

    def format_table(self, world: int | None = None) -> str:
        """Plain-text table of MNL/PNL (and LZ) per microphone, for one world or the mean over worlds."""
        if world is None:
            rows = [self.mean_mnl_db, self.mean_pnl_db, self._mean(self.lz_mean_db), self._mean(self.lz_max_db)]
            head = f"mean over {self.num_worlds} worlds"
        else:
            if not (0 <= world < self.num_worlds):
                raise ValueError(f"world {world} out of range (0..{self.num_worlds - 1})")
            rows = [self.mnl_db[world], self.pnl_db[world], self.lz_mean_db[world], self.lz_max_db[world]]
            head = f"world {world} ({self.footwear[world]} on {self.surface[world]})"
        t0, t1 = self.window_s
        lines = [f"{head}, window {t0:.2f}-{t1:.2f} s", f"{'':14s}{MIC_NAMES[0]:>12s}{MIC_NAMES[1]:>12s}"]
        for label, r in zip(("MNL [dBA]", "PNL [dBA]", "LZ mean [dB]", "LZ max [dB]"), rows):
            lines.append(f"{label:14s}" + "".join(f"{v:12.2f}" for v in r))
        return "\n".join(lines)


def _per_world(value, n: int, from_meta: list[str] | None, kind: str, get) -> list:
    if value is None:
        if from_meta is None:
            raise ValueError(f"the rollout's meta has no '{kind}' list: pass {kind}=NAME")
        value = from_meta
    if isinstance(value, (str, Footwear, Surface)):
        value = [value] * n
    value = list(value)
    if len(value) != n:
        raise ValueError(f"{kind} needs one entry per world ({n}), got {len(value)}")
    return [get(v) for v in value]


def _median_per_world(world: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n,) the median of ``values`` (M,) per world index ``world`` (M,), NaN for a world with none (one sort, no loop
    over worlds: a 4,096-world rollout holds ~100 k touchdowns)."""
    order = np.lexsort((values, world))
    w, v = world[order], values[order]
    start, stop = np.searchsorted(w, np.arange(n), "left"), np.searchsorted(w, np.arange(n), "right")
    count = stop - start
    out = np.full(n, np.nan)
    has = count > 0
    lo, hi = start + (count - 1) // 2, start + count // 2
    out[has] = 0.5 * (v[lo[has]] + v[hi[has]])
    return out


def _impact_masses(td: Touchdowns, keep: np.ndarray, config: NoiseConfig, fw: list[Footwear]) -> np.ndarray:
    """[kg] the mass each kept touchdown's collision was sized with (shoe included; measured or the fixed one)."""
    fixed = config.effective_mass_kg + np.array([f.added_mass_kg for f in fw])[td.world]
    if config.impact_mass == "measured" and td.mass_kg is not None:
        fixed = np.where(np.isfinite(td.mass_kg), mass_grid(np.nan_to_num(td.mass_kg, nan=1.0)), fixed)
    return fixed[keep]


def prepare_pulses(rollout: Mapping[str, Any], config: NoiseConfig, *, footwear=None,
                   surface=None) -> tuple[Touchdowns, Pulses, list[Footwear], list[Surface]]:  # fmt: skip
    """Touchdowns and pulses of a loaded rollout (``rollout.load_rollout``) under ``config``."""
    n = rollout["contact"].shape[1]
    fw = _per_world(footwear, n, rollout.get("footwear"), "footwear", get_footwear)
    sf = _per_world(surface, n, rollout.get("surface"), "surface", get_surface)
    td = detect_touchdowns(rollout["contact"], rollout["force"], rollout["foot_pos"], rollout["foot_vel"],
                           rollout["dt"], onset_s=config.onset_s, force_name=rollout.get("force_key", "force"),
                           windows=rollout.get("windows"))  # fmt: skip
    dist = microphone_distances(td.foot, td.foot_xy, mic_height_m=config.mic_height_m, mic_offset_m=config.mic_offset_m)
    override = None
    if config.contact_stiffness_n_per_m is not None:
        k = config.contact_stiffness_n_per_m

        def override(fw_i: Footwear, sf_i: Surface) -> ContactShape:
            m = config.effective_mass_kg + fw_i.added_mass_kg
            c = config.contact_damping_n_s_per_m
            return ContactShape(m, k, 0.4 * (k * m) ** 0.5 if c is None else c, sf_i.top.point_impedance)

    pulses = impact_pulses(td, fw, sf, leg_mass_kg=config.effective_mass_kg, mic_distance_m=dist,
                           fs=config.sample_rate_hz, onset_s=config.onset_s, loading=config.loading, loading_through_contact=config.loading_through_contact,
                           shape_override=override, touchdown_mass=config.impact_mass == "measured")  # fmt: skip
    return td, pulses, fw, sf


def measure_rollout(
    source: str | os.PathLike | Mapping[str, Any],
    config: NoiseConfig | None = None,
    *,
    footwear: str | Footwear | Sequence | None = None,
    surface: str | Surface | Sequence | None = None,
    curve_worlds: Sequence[int] = (),
    keep_pressure: bool = False,
) -> NoiseReport:
    """Score a rollout (path to ``*.rollout.npz`` or a mapping of its arrays). See the module docstring.

    ``footwear`` / ``surface``: a name, preset object or one per world, overriding ``meta``.
    """
    config = config or NoiseConfig()
    clock = time.perf_counter()
    rollout = load_rollout(source, force_key=config.force_key)
    t_steps, n = rollout["contact"].shape[:2]
    td, pulses, fw, sf = prepare_pulses(rollout, config, footwear=footwear, surface=surface)
    t_prep = time.perf_counter() - clock
    duration = t_steps * rollout["dt"]
    t0, t1 = config.window_s if config.window_s is not None else (0.0, duration)
    if t1 > duration + 1e-9:
        raise ValueError(f"window_s ends at {t1} s but the rollout lasts {duration} s")
    fs = config.sample_rate_hz
    n_samples = int(round((t1 - t0) * fs))
    curve_worlds = sorted({int(w) for w in curve_worlds})
    for w in curve_worlds:
        if not (0 <= w < n):
            raise ValueError(f"curve world {w} out of range (0..{n - 1})")
    synth = dict(resonant=config.resonant, modes_per_octave=config.modes_per_octave, tail_s=config.resonant_tail_s)

    curves: dict[int, LevelCurve] = {}
    pressures: dict[int, np.ndarray] = {}

    def audio(w: int) -> LevelCurve:
        p = synthesize_world(pulses, w, sf[w], fs, t0_s=t0, n_samples=n_samples, **synth)
        if keep_pressure and w in curve_worlds:
            pressures[w] = p
        return world_levels(p, fs, design=config.weighting_design, t0_s=t0)

    if config.method == "fast":
        common = dict(fs=fs, t0_s=t0, n_samples=n_samples, design=config.weighting_design, **synth)
        a_mean, a_max = score_pulses(pulses, sf, curve="A", **common)
        z_mean, z_max = score_pulses(pulses, sf, curve="Z", **common)
        levels = [level_db(a) for a in (a_mean, a_max, z_mean, z_max)]
        for w in curve_worlds:
            curves[w] = audio(w)
    else:
        levels = [np.full((n, 2), -np.inf) for _ in range(4)]
        for w in range(n):
            c = audio(w)
            for arr, v in zip(levels, (c.mnl_db, c.pnl_db, c.lz_mean_db, c.lz_max_db)):
                arr[w] = v
            if w in curve_worlds:
                curves[w] = c
    in_window = (td.time_s >= t0) & (td.time_s < t1)
    counts = np.zeros((n, 2), dtype=np.int64)
    np.add.at(counts, (td.world[in_window], td.foot[in_window]), 1)
    speeds = _median_per_world(td.world[in_window], td.speed_mps[in_window], n)
    masses = _impact_masses(td, in_window, config, fw)
    col = pulses.collision
    pct = lambda a: [round(float(v), 3) for v in np.percentile(a, [5, 50, 95])] if a.size else []  # noqa: E731
    diag = {
        "touchdowns": int(in_window.sum()),
        "pulses": len(pulses),
        "collision_ms_percentiles_5_50_95": pct(pulses.duration_s(fs)[col] * 1e3),
        "collision_peak_n_percentiles_5_50_95": pct(pulses.peak_n(fs)[col]),
        "touchdown_speed_mps_percentiles_5_50_95": pct(td.speed_mps[in_window]),
        "impact_mass_kg_percentiles_5_50_95": pct(masses),
        "windows_500hz": int(np.isfinite(td.rise_s).sum()),
        "force_key": rollout["force_key"],
        "seconds": {"prepare": round(t_prep, 3), "total": round(time.perf_counter() - clock, 3)},
    }
    if diag["touchdowns"] == 0:
        diag["warning"] = "no touchdowns in the window: every level is -inf (silent)"
    return NoiseReport(mnl_db=levels[0], pnl_db=levels[1], lz_mean_db=levels[2], lz_max_db=levels[3],
                       footwear=[f.name for f in fw], surface=[s.name for s in sf], touchdown_counts=counts,
                       touchdown_speed_mps=speeds, impact_mass_kg=_median_per_world(td.world[in_window], masses, n),
                       window_s=(t0, t1), config=config, curves=curves, pressure=pressures,
                       diagnostics=diag)  # fmt: skip
