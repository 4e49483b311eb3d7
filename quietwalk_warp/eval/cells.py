"""Evaluation cells as worlds of one env: every (footwear, floor, command, perturbation) cell x trial is one world,
so a whole protocol runs as one batched rollout (one device, one process, worlds in parallel).

World ``c * trials + k`` is trial ``k`` of cell ``c``; trials differ by the env's seeded reset (initial joint
offsets), so a run is reproducible under its seed. Cells on rough terrain stand on their terrain's tile of the env's
one heightfield (``G1EnvConfig.terrain`` per world; a world starts at its tile's spawn, ``env.spawn_origin``).
Perturbations are written per world after the env is built: action latency, friction and payload through the env's
domain randomization (``G1EnvConfig.domain_rand`` with ranges that draw nothing), pushes as a velocity kick
(``rollout.VelocityKick``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from .observers import GaitObserver, LocomotionObserver, PredictorObserver, SubstepObserver, cell_stats
from .rollout import RolloutRecorder, VelocityKick, rollout

PUSH_AT_S = 3.0
"""[s] when a push cell's kick comes (after the settle time, with time left to recover)."""


@dataclass(frozen=True)
class Cell:
    """One evaluation condition. ``footwear`` / ``surface`` None: the policy's own env config's first entry;
    ``terrain`` None: ``run_cells``' ``terrain`` (flat ground without one)."""

    name: str
    command: tuple[float, float, float] = (1.2, 0.0, 0.0)  # (vx [m/s], vy [m/s], yaw rate [rad/s])
    footwear: str | None = None
    surface: str | None = None
    latency_substeps: int = 0  # action latency [physics substeps of 2 ms]
    friction_scale: float = 1.0  # x the floor preset's friction
    added_mass_kg: float = 0.0  # [kg] on the pelvis
    push_ns: float = 0.0  # [N s] sideways impulse at PUSH_AT_S (100 N x 0.2 s = 20)
    terrain: str | None = None  # rough terrain (envs.surfaces.TERRAINS); its contact preset replaces ``surface``

    @property
    def perturbed(self) -> bool:
        return bool(self.latency_substeps or self.friction_scale != 1.0 or self.added_mass_kg)


@dataclass
class CellRun:
    """A finished run: per-world metrics (``worlds``: name -> (N,) or (N, k) arrays), the cells, the recording
    (``arrays``) when one was asked for, and the 500 Hz traces (``substeps``: ``SubstepObserver.result()``) when the
    env recorded them (``record_substeps``)."""

    cells: list[Cell]
    trials: int
    worlds: dict[str, np.ndarray]
    env_config: dict
    arrays: dict | None = None
    substeps: dict | None = None
    wall_s: float = 0.0

    def cell_worlds(self, i: int) -> range:
        return range(i * self.trials, (i + 1) * self.trials)

    def stats(self) -> dict[str, dict]:
        """{cell name: {metric: {"mean", "std", "n"}}} over each cell's trials; fall_rate is the share of trials that
        fell (its std the population std of the 0/1 outcomes)."""
        out = {}
        for i, c in enumerate(self.cells):
            w = self.cell_worlds(i)
            m = {k: cell_stats(v, w) for k, v in self.worlds.items() if k != "fell"}
            m["fall_rate"] = cell_stats(self.worlds["fell"], w)
            out[c.name] = m
        return out


def cell_foot_collision(trained: str, footwear) -> str:
    """The foot model of an evaluation or collection env: the 8-sphere feet (``spheres``) that every footwear is
    written into and every curriculum with shoes trains on, unless the policy was trained on the menagerie's barefoot
    spheres and every world is barefoot. Never ``auto``: that picks the menagerie for a barefoot-only env, so a
    barefoot cell would stand on other feet, and read other forces, than the same cell beside a shod one."""
    return "menagerie" if trained == "menagerie" and set(footwear) == {"barefoot"} else "spheres"


def env_config_for(policy, cells: list[Cell], *, trials: int, seconds: float, device: str, seed: int,
                   terrain: str | None = None, env_overrides: dict | None = None):  # fmt: skip
    """The env config of a cell run: the policy's env with one world per cell x trial, each world's footwear,
    floor or terrain and (held) command, no observation noise, no random heading, episodes longer than the run."""
    from ..envs.config import CommandConfig, DomainRandConfig

    base = policy.env_config()
    n = len(cells) * trials
    fw0, sf0 = base.footwear_per_world()[0], base.surface[0]
    footwear = tuple(c.footwear or fw0 for c in cells for _ in range(trials))
    terrains = tuple(c.terrain or terrain for c in cells for _ in range(trials))
    if any(terrains) and not all(terrains):
        raise ValueError("cells: give every cell a terrain or none (a terrain env has no flat ground)")
    # one terrain: its name (the layout and seed of a single-terrain env); several: one name per world
    if terrains and terrains[0]:
        terrain = terrains[0] if len(set(terrains)) == 1 else terrains
    surface = ("flat",) if terrain else tuple(c.surface or sf0 for c in cells for _ in range(trials))
    zero = (0.0, 0.0)
    # the env draws zero commands (a standing start) and never resamples: the cells' commands are written after
    commands = CommandConfig(lin_vel_x=zero, lin_vel_y=zero, ang_vel_z=zero, resample_time=(1e9, 1e9),
                             standing_fraction=0.0, single_axis_fraction=0.0)  # fmt: skip
    perturbed = any(c.perturbed for c in cells)
    latency = max([c.latency_substeps for c in cells] + [0])
    dr = DomainRandConfig(enabled=perturbed, action_latency_substeps=(0, latency), obs_latency_steps=(0, 0),
                          friction_scale=(1.0, 1.0), added_mass=(0.0, 0.0), com_shift=0.0, kp_scale=(1.0, 1.0),
                          kd_scale=(1.0, 1.0), effort_scale=(1.0, 1.0), joint_offset=0.0, push_velocity=0.0)
    overrides = dict(env_overrides or {})
    # a foot_collision given (sim2sim: the menagerie feet its MJCF has) replaces the cells' choice
    feet = overrides.pop("foot_collision", None) or cell_foot_collision(base.foot_collision, footwear)
    cfg = dataclasses.replace(
        base, num_envs=n, device=device, seed=seed, reset_yaw=False, footwear=footwear, footwear_mix=None,
        surface=surface, terrain=terrain, commands=commands, domain_rand=dr, foot_collision=feet,
        episode_length_s=max(base.episode_length_s, seconds + 1.0), **overrides,
    )  # fmt: skip
    cfg.noise = dataclasses.replace(cfg.noise, enabled=False)
    return cfg


def build_env(policy, cells: list[Cell], *, trials: int, seconds: float, device: str = "cpu", seed: int = 0,
              terrain: str | None = None, grf_provider=None, env_overrides: dict | None = None):  # fmt: skip
    """The env of a cell run, its worlds' commands and perturbations written (see the module docstring)."""
    from ..envs.g1 import G1Env

    if trials < 1:
        raise ValueError(f"trials: expected >= 1, got {trials}")
    if not cells:
        raise ValueError("cells: none given")
    cfg = env_config_for(policy, cells, trials=trials, seconds=seconds, device=device, seed=seed, terrain=terrain,
                         env_overrides=env_overrides)  # fmt: skip
    env = G1Env(cfg, grf_provider=grf_provider)
    per_world = lambda f: torch.tensor([f(c) for c in cells for _ in range(trials)], device=env.device)  # noqa: E731
    env.commands.copy_(per_world(lambda c: list(c.command)))
    dr = env.domain_rand
    if dr.enabled:
        dr.action_latency.copy_(per_world(lambda c: c.latency_substeps).to(dr.action_latency.dtype))
        dr.friction_scale.copy_(per_world(lambda c: float(c.friction_scale)))
        dr.added_mass.copy_(per_world(lambda c: float(c.added_mass_kg)))
        dr.write_model()
    return env


def run_cells(policy, cells: list[Cell], *, trials: int = 1, seconds: float = 10.0, settle_s: float = 2.0,
              device: str = "cpu", seed: int = 0, terrain: str | None = None, grf_provider=None, record: bool = False,
              record_worlds: list[int] | None = None, observers: tuple = (), on_env: Callable | None = None,
              env_overrides: dict | None = None) -> CellRun:  # fmt: skip
    """Roll ``policy`` out over every cell x trial for ``seconds`` and measure locomotion, gait, the GRF predictor
    (with ``grf_provider``: ``env -> (N, 2) [N]``, scored against the truth, not plugged into the env's reward, which
    a measurement does not use) and, with ``record``, keep the recording (all worlds or ``record_worlds``) for the
    noise measure and the figures; with ``env_overrides={"record_substeps": True}`` the 500 Hz traces too. ``observers`` are extra (e.g. a live viewer); ``on_env(env)`` sees the built env;
    ``env_overrides`` are G1EnvConfig fields (e.g. ``reset_joint_noise=0``).

    Raises:
        ValueError: seconds <= settle_s, no cells, trials < 1, an unknown footwear / floor / terrain name.
    """
    import time

    if not 0 <= settle_s < seconds:
        raise ValueError(f"settle_s: expected 0 <= settle_s < seconds ({seconds}), got {settle_s}")
    env = build_env(policy, cells, trials=trials, seconds=seconds, device=device, seed=seed, terrain=terrain,
                    env_overrides=env_overrides)  # fmt: skip
    if on_env is not None:
        on_env(env)
    steps, settle = int(round(seconds / env.dt)), int(round(settle_s / env.dt))
    loco, gait, substeps = LocomotionObserver(settle), GaitObserver(settle), SubstepObserver()
    obs = [loco, gait, substeps, *observers]
    pred = PredictorObserver(grf_provider) if grf_provider is not None else None
    if pred is not None:
        obs.append(pred)
    rec = RolloutRecorder(env, worlds=record_worlds) if record else None
    if rec is not None:
        if pred is not None:  # the predictor observer runs first and keeps this step's prediction
            rec.grf_provider = lambda e: pred.last
        obs.append(rec)
    pushed = torch.tensor([c.push_ns > 0 for c in cells for _ in range(trials)], device=env.device)
    events = []
    if bool(pushed.any()):
        impulse = max(c.push_ns for c in cells)
        events.append(VelocityKick(int(round(PUSH_AT_S / env.dt)), impulse, pushed))
    t0 = time.perf_counter()
    rollout(env, policy, steps, obs, events=events)
    wall = time.perf_counter() - t0
    worlds = {**loco.result(), **gait.result()}
    if pred is not None:
        worlds.update({f"grf_pred_{k}": v for k, v in pred.result().items()})
    sub = substeps.result()
    return CellRun(cells, trials, worlds, env.cfg.to_dict(), rec.arrays() if rec is not None else None,
                   sub if sub.get("available") else None, wall)  # fmt: skip
