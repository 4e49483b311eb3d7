"""The paper's evaluation protocols, each one batched rollout per policy (all cells x trials as worlds of one env):

* ``paper``: forward 1.2 m/s, 4 footwear x 4 floors, N trials: MNL / PNL (the noise measure, plugged in as
  ``noise``), peak and mean GRF, landing force, touchdown speed, tracking, falls, gait, GRF-predictor error;
* ``terrain``: five rough terrains x 4 footwear at 1.0 m/s, one env (a terrain strip of its heightfield each, long
  enough for the walk: :func:`terrain_strip`): falls, slip, tracking, posture;
* ``suite``: the velocity + gait + robustness suite (``eval.suite``).

``noise(arrays) -> (mnl (N,), pnl (N,) [dBA], striking speed (N,) [m/s])`` scores a recording
(``RolloutRecorder.arrays()``); the acoustics package provides it (this stage does not import it: the noise measure
sits above it in the data flow).
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from .cells import Cell, CellRun, run_cells

FOOTWEAR = ("barefoot", "skate_shoe", "sneaker", "high_heel")
FLOORS = ("concrete", "carpet", "wood", "yoga_mat")
TERRAINS = ("grass", "gravel", "cobblestone", "stone_slab", "asphalt")
PAPER_SPEED, TERRAIN_SPEED = 1.2, 1.0  # [m/s]
PROTOCOLS = ("paper", "terrain", "suite")
TERRAIN_STRIP_MARGIN_M = 2.0  # [m] strip length beyond the commanded walk: half behind the spawn, half past its end
TERRAIN_STRIP_WIDTH_M = 3.0  # [m] strip width along y: +-1.5 m of sideways drift before the next terrain's strip

#: metric (per-world key) -> (column label, unit) of the tables. The GRF is the simulator's true vertical force per
#: foot: peak = max over the 500 Hz substeps (and feet and steps), mean = mean over them; landing force = the 500 Hz
#: peak of a touchdown's control step; "GRF pred." = a given predictor against that truth on the same rollout.
PAPER_METRICS = {
    "mnl_dba": ("MNL", "dBA"), "pnl_dba": ("PNL", "dBA"), "peak_grf_n": ("peak GRF 500 Hz", "N"),
    "mean_grf_n": ("mean GRF 500 Hz", "N"), "landing_force_n": ("landing force", "N"),
    "touchdown_speed_m_s": ("touchdown speed", "m/s"), "strike_speed_m_s": ("strike speed 500 Hz", "m/s"),
    "impact_mass_kg": ("impact mass 500 Hz", "kg"),
    "mean_velocity_error_m_s": ("velocity error", "m/s"),
    "mean_yaw_rate_error_rad_s": ("yaw error", "rad/s"), "fall_rate": ("falls", "share"),
    "touchdowns_per_foot_per_s": ("cadence", "1/s per foot"), "swing_duration_s": ("swing", "s"),
    "swing_clearance_m": ("clearance", "m"), "duty_factor": ("duty factor", "-"),
    "double_support_share": ("double support", "share"), "tap_share": ("taps", "share of stances"),
    "foot_slip_m_per_step": ("slip", "m/step"), "peak_grf_bw": ("peak GRF/step", "BW"),
    "peak_grf_max_bw": ("peak GRF/step 500 Hz", "BW"),
    "torso_pitch_rms_rad": ("pitch RMS", "rad"), "torso_roll_rms_rad": ("roll RMS", "rad"),
    "grf_pred_rmse_n": ("GRF pred. RMSE", "N"), "grf_pred_mae_n": ("GRF pred. MAE", "N"),
    "grf_pred_r2": ("GRF pred. R2", "-"),
}  # fmt: skip
PREDICTOR_METRICS = ("grf_pred_rmse_n", "grf_pred_mae_n", "grf_pred_r2")
"""Columns only a run with a GRF predictor fills (left out of the Markdown table of a run without one)."""
TERRAIN_METRICS = {k: PAPER_METRICS[k] for k in ("fall_rate", "foot_slip_m_per_step", "mean_velocity_error_m_s",
                                                 "mean_yaw_rate_error_rad_s", "torso_pitch_rms_rad",
                                                 "torso_roll_rms_rad", "touchdowns_per_foot_per_s")}  # fmt: skip


def paper_cells(footwear=FOOTWEAR, floors=FLOORS, speed: float = PAPER_SPEED) -> list[Cell]:
    return [Cell(f"{fw}/{sf}", (speed, 0.0, 0.0), fw, sf) for fw in footwear for sf in floors]


def run_paper(policy, *, trials: int = 5, seconds: float = 10.0, settle_s: float = 2.0, device: str = "cpu",
              seed: int = 0, footwear=FOOTWEAR, floors=FLOORS, grf_provider=None,
              noise: Callable | None = None) -> tuple[dict, CellRun]:  # fmt: skip
    """The paper protocol for one policy: (per-cell stats, the run with its recording and 500 Hz traces). MNL/PNL
    are scored over the walking window (after ``settle_s``) when ``noise`` is given, for the trials that did not
    fall (a cell's mean is over those, its ``n`` says how many; NaN where all fell); ``noise`` returns per-world
    (MNL, PNL, striking speed[, impacting mass]) (``eval_cli.score_noise``) and gets the recording's
    arrays plus ``substep_grf`` / ``substep_sole_z`` (T, N, 2, S) [N, m], the 500 Hz traces its touchdown windows
    come from."""
    run = run_cells(policy, paper_cells(footwear, floors), trials=trials, seconds=seconds, settle_s=settle_s,
                    device=device, seed=seed, grf_provider=grf_provider, record=True,
                    env_overrides={"record_substeps": True})  # fmt: skip
    if noise is not None:
        arrays = dict(run.arrays)
        if run.substeps is not None:
            arrays.update(substep_grf=run.substeps["substep_grf"], substep_sole_z=run.substeps["substep_sole_z"])
        start = int(round(settle_s / float(run.env_config["sim_dt"] * run.env_config["decimation"])))
        walk = {k: (v[start:] if isinstance(v, np.ndarray) and v.ndim >= 2 else v) for k, v in arrays.items()}
        mnl, pnl, strike, *mass = noise(walk)
        # a trial that fell has no walk's sound: the env restarted it from rest (the fall rate reports it)
        fell = np.asarray(run.worlds["fell"], bool)
        run.worlds["mnl_dba"] = np.where(fell, np.nan, np.asarray(mnl, float))
        run.worlds["pnl_dba"] = np.where(fell, np.nan, np.asarray(pnl, float))
        # the median striking speed [m/s] the noise measure sized its collisions from (off the 500 Hz windows)
        run.worlds["strike_speed_m_s"] = np.where(fell, np.nan, np.asarray(strike, float))
        if mass:  # and the mass its collisions arrested [kg] (the measure's impacting mass)
            run.worlds["impact_mass_kg"] = np.where(fell, np.nan, np.asarray(mass[0], float))
    return run.stats(), run


TERRAIN_RESET_MARGIN_M = 0.0
"""[m] extra pelvis height at the terrain protocol's resets (``G1EnvConfig.reset_height_margin``): none, the reset
lift (``G1EnvConfig.reset_ground_clearance``) already starts every foot just above the ground."""


def terrain_strip(speed: float = TERRAIN_SPEED, seconds: float = 10.0) -> dict:
    """The terrain protocol's tile layout as G1EnvConfig fields: strips long enough that a world walking ``speed``
    [m/s] along x for ``seconds`` stays on its own terrain (a robot past a tile's x edge falls off the field, which
    would count as a fall): length = |speed| x seconds + :data:`TERRAIN_STRIP_MARGIN_M`, the spawn half the margin
    from the edge behind it (so the commanded walk ends half the margin before the far edge), width
    :data:`TERRAIN_STRIP_WIDTH_M`. 1 m/s x 10 s: 12 m x 3 m strips, spawn at x = -5 m from the tile centre."""
    length = abs(speed) * seconds + TERRAIN_STRIP_MARGIN_M
    spawn = math.copysign(0.5 * (length - TERRAIN_STRIP_MARGIN_M), -speed)
    # the trials' noisy reset poses put a foot's lowest point up to ~2 cm into the ground, which on a heightfield can
    # throw a robot off in its first step (an eval artefact, not the policy's fall): the env's reset lift takes it out
    return {"terrain_size": length, "terrain_width": TERRAIN_STRIP_WIDTH_M, "terrain_spawn_x": spawn,
            "reset_height_margin": TERRAIN_RESET_MARGIN_M}


def run_terrain(policy, *, trials: int = 5, seconds: float = 10.0, settle_s: float = 2.0, device: str = "cpu",
                seed: int = 0, terrains=TERRAINS, footwear=FOOTWEAR,
                env_overrides: dict | None = None) -> tuple[dict, list[CellRun]]:  # fmt: skip
    """The terrain protocol as one rollout: one env whose heightfield holds a strip per terrain (``envs.surfaces.
    terrain_grid``, laid out by :func:`terrain_strip` for this ``seconds``; every strip at the finest terrain's
    cell, so host memory ~0.5 GB per 1e6 cells: 0.9 GB for the five terrains over 10 s), terrain x footwear x trials
    as worlds; ``env_overrides`` are G1EnvConfig fields, over the strip's (e.g. ``terrain_width``). Returns
    ({"terrain/footwear": stats}, [the run])."""
    cells = [Cell(f"{t}/{fw}", (TERRAIN_SPEED, 0.0, 0.0), fw, None, terrain=t) for t in terrains for fw in footwear]
    overrides = {**terrain_strip(TERRAIN_SPEED, seconds), **(env_overrides or {})}
    run = run_cells(policy, cells, trials=trials, seconds=seconds, settle_s=settle_s, device=device, seed=seed,
                    env_overrides=overrides)  # fmt: skip
    return run.stats(), [run]


def evaluate(policies, protocol: str, *, trials: int = 5, seconds: float = 10.0, settle_s: float = 2.0,
             device: str = "cpu", seed: int = 0, grf_provider=None, noise: Callable | None = None,
             footwear=FOOTWEAR, floors=FLOORS, terrains=TERRAINS, suite_names=None) -> dict:  # fmt: skip
    """Run ``protocol`` for every policy (``policies.Policy``); returns {"protocol", "policies": {name: {"cells":
    stats, "run": CellRun(s), "wall_s"}}} (the runs carry recordings for the figures)."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol: expected one of {PROTOCOLS}, got {protocol!r}")
    names = [p.name for p in policies]
    if len(set(names)) != len(names):
        raise ValueError(f"policies: names must differ (tables label by file stem), got {names}")
    out = {"protocol": protocol, "policies": {}}
    for pol in policies:
        t0 = time.perf_counter()
        if protocol == "paper":
            cells, run = run_paper(pol, trials=trials, seconds=seconds, settle_s=settle_s, device=device, seed=seed,
                                   footwear=footwear, floors=floors, grf_provider=grf_provider, noise=noise)
        elif protocol == "terrain":
            cells, run = run_terrain(pol, trials=trials, seconds=seconds, settle_s=settle_s, device=device,
                                     seed=seed, terrains=terrains, footwear=footwear)  # fmt: skip
        else:
            from .suite import run_suite

            run = run_suite(pol, names=suite_names, footwear=footwear, surfaces=floors, trials=trials,
                            seconds=seconds, settle_s=settle_s, device=device, seed=seed)  # fmt: skip
            cells = {k: r["stats"] for k, r in run["results"].items()}
        out["policies"][pol.name] = {"cells": cells, "run": run, "wall_s": round(time.perf_counter() - t0, 2),
                                     "path": str(pol.path), "kind": pol.kind}  # fmt: skip
    return out
