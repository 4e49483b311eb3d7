"""``quietwalk collect``: roll out a controller and record a GRF dataset (docs/grf_dataset.md), a composition of the
rollout stage with the dataset pieces of ``grf.collect``.

Per control step (50 Hz) and world: q, qd, qdd (backward difference of the 50 Hz qd, as a robot logs it), base angular
velocity, projected gravity, the true per-foot vertical GRF (mean over the control step's 10 substeps, what a 50 Hz
insole integrates), its insole-like measurement (8 cells per foot, ``grf.insole``), contact, command, joint torque.
Each world's continuous stretch between resets is one session; sessions carry footwear, surface, motion mode and the
controller that produced them. The controller is a walking policy (``--policy``) or, without one, the scripted
stand-and-sway controller (``grf.collect.SwayController``), which the metadata then names.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ..grf.collect import FIELDS, MODE_COMMANDS, SCRIPTED_MODES, SwayController, _mode_commands, _sessions
from .cells import cell_foot_collision
from .rollout import StepInfo, rollout

_SOURCES = {"q": "q", "qd": "qd", "qdd": "qdd", "base_ang_vel": "base_ang_vel",
            "projected_gravity": "projected_gravity",
            "grf": "grf_mean", "grf_max": "grf_max", "contact": "contact", "command": "commands", "tau": "torque",
            "tau_mean": "torque_mean", "imu_acc": "imu_acc"}  # fmt: skip
"""Dataset field -> env view."""


class FieldRecorder:
    """The dataset's fields (``grf.collect.FIELDS``) and the done flags per step, as (T, N, ...) arrays."""

    def start(self, env, steps: int) -> None:
        self._rows = {k: [] for k in FIELDS + ("done",)}

    def observe(self, env, info: StepInfo) -> None:
        for k in FIELDS:
            self._rows[k].append(getattr(env, _SOURCES[k]).detach().clone())
        self._rows["done"].append(info.dones.clone())

    def rows(self) -> dict[str, np.ndarray]:
        return {k: torch.stack(v).cpu().numpy() for k, v in self._rows.items()}


def collect(out: str | Path, *, policy: str | None = None, modes=None,
            num_envs: int = 8, seconds: float = 20.0, device: str = "cpu", seed: int = 0, footwear=("barefoot",),
            surface=("flat",), test_footwear=None, test_surface=None, test_modes_seed_offset: int = 1000,
            test_sessions_per_mode: int = 1, action_std: float = 0.0, verbose: bool = True) -> Path:  # fmt: skip
    """Record ``num_envs`` worlds x ``seconds`` per motion mode into ``out`` (.h5), plus held-out test sessions
    (other seeds) per mode. Training worlds cycle ``footwear`` and ``surface`` in lockstep (world i gets
    footwear[i % F] and surface[i % S]); the test sessions use ``test_footwear`` x ``test_surface`` (default: the
    training lists), so a pairing never seen in training can be held out. ``action_std`` > 0 adds Gaussian noise of
    that std to every action (``exploring``): the rollouts a PPO iteration prices, where a critic trained on the
    policy's mean actions alone over-reads (``docs/results/d2_round7_2026-12-24.md``). Returns the path."""
    if not (math.isfinite(action_std) and action_std >= 0):
        raise ValueError(f"action_std: expected a finite value >= 0, got {action_std}")
    from ..envs.config import g1_flat
    from ..envs.g1 import G1Env
    from ..grf.data import DatasetWriter
    from ..grf.insole import InsoleModel, simulate_insole

    known = MODE_COMMANDS if policy else SCRIPTED_MODES
    modes = tuple(modes or known)
    unknown = set(modes) - set(known)
    if unknown:
        what = "with a policy" if policy else "for the scripted controller (no --policy)"
        raise ValueError(f"modes: unknown {sorted(unknown)} {what}; known: {sorted(known)}")
    if seconds <= 0.2 or num_envs < 1:
        raise ValueError("seconds must exceed 0.2 and num_envs be >= 1")
    if policy:
        from ..policies import load_policy

        act = load_policy(policy, device)
        env_cfg = act.env_config()
        controller = f"policy:{Path(policy).name}"
    else:
        act, env_cfg = None, g1_flat(num_envs=num_envs, device=device, action_mode="offset")
        controller = "scripted stand-and-sway (no walking policy given)"
    insole = InsoleModel()
    rng = np.random.default_rng(seed)
    meta = {"source": "simulation", "controller": controller, "insole": insole.to_dict(),
            "motion_modes": list(known), "simulator": "quietwalk_warp G1Env (Newton SolverMuJoCo)",
            "grf_label": "mean vertical force over the 10 physics substeps of each 50 Hz step",
            "grf_max": "max of the vertical force over the same substeps (the landing peak)",
            "action_std": float(action_std)}  # fmt: skip
    writer = DatasetWriter(out, meta)
    t0 = time.perf_counter()
    try:
        plan = (("auto", seed, tuple(footwear), tuple(surface)),
                ("test", seed + test_modes_seed_offset, tuple(test_footwear or footwear),
                 tuple(test_surface or surface)))
        for split, n_sessions_seed, fw, sf in plan:
            for mi, mode in enumerate(modes):
                worlds = num_envs if split == "auto" else max(1, min(num_envs, test_sessions_per_mode))
                cfg = dataclasses.replace(env_cfg, num_envs=worlds, device=device, seed=n_sessions_seed + 17 * mi,
                                          footwear=fw, surface=sf, footwear_mix=None,
                                          foot_collision=cell_foot_collision(env_cfg.foot_collision, fw))  # fmt: skip
                cfg.noise = dataclasses.replace(cfg.noise, enabled=False)
                # each session holds its command: never resampled (written after the build)
                cfg.commands = dataclasses.replace(cfg.commands, fixed=None, resample_time=(1e9, 1e9))
                env = G1Env(cfg)
                cmd = _mode_commands(mode, worlds, np.random.default_rng(n_sessions_seed + 31 * mi))
                env.commands.copy_(torch.as_tensor(cmd, device=env.device))
                ctrl = act if act is not None else SwayController(worlds, n_sessions_seed + mi, env.device, mode)
                if action_std > 0:
                    ctrl = exploring(ctrl, action_std, n_sessions_seed + 53 * mi, env.device)
                fields = FieldRecorder()
                rollout(env, ctrl, int(round(seconds / env.dt)), [fields])
                rows = fields.rows()
                for w, segment in _sessions(rows, worlds):
                    grf_insole, cells = simulate_insole(segment["grf"], rng, insole)
                    segment.update(grf_insole=grf_insole, insole_cells=cells)
                    writer.add_session(segment, {
                        "motion_mode": mode, "split": split, "footwear": env.footwear[w], "surface": env.surface[w],
                        "controller": controller, "world": int(w), "command": cmd[w].tolist(),
                        "action_std": float(action_std),
                    })  # fmt: skip
                if verbose:
                    took = time.perf_counter() - t0
                    print(f"  {split:4s} {mode:8s}: {worlds} worlds x {seconds:.0f} s ({took:.0f} s)")
        path = writer.close()
    except BaseException:
        writer.abort()
        raise
    return path


def exploring(policy: Callable[[torch.Tensor], torch.Tensor], std: float, seed: int,
              device) -> Callable[[torch.Tensor], torch.Tensor]:
    """``policy`` (obs -> actions (N, 29)) with PPO's exploration: independent Gaussian noise of ``std`` on every
    action entry (rsl-rl's GaussianDistribution samples the same way), from a generator seeded with ``seed``."""
    gen = torch.Generator(device=device).manual_seed(int(seed))

    def act(obs: torch.Tensor) -> torch.Tensor:
        a = policy(obs)
        return a + std * torch.randn(a.shape, generator=gen, device=a.device, dtype=a.dtype)

    return act


def main(args) -> int:
    path = collect(args.out, policy=args.policy, modes=args.modes, num_envs=args.num_envs, seconds=args.seconds,
                   device=args.device, seed=args.seed, footwear=tuple(args.footwear), surface=tuple(args.surface),
                   test_footwear=args.test_footwear, test_surface=args.test_surface,
                   test_sessions_per_mode=args.test_worlds, action_std=args.action_std)  # fmt: skip
    from ..grf.data import load_dataset

    ds = load_dataset(path)
    steps = sum(s.num_steps for s in ds.sessions)
    print(json.dumps({"dataset": str(path), "sessions": len(ds.sessions), "steps": steps}))
    return 0


def register(sub) -> None:
    p = sub.add_parser("collect", help="record a GRF dataset from simulator rollouts (policy or scripted controller)")
    p.add_argument("out", help="output .h5")
    p.add_argument("--policy", default=None, help="walking policy (checkpoint or TorchScript export); default scripted")
    p.add_argument("--modes", nargs="+", default=None,
                   help="with --policy: forward lateral backward turn mixed (default all); scripted: sway squat mixed")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--seconds", type=float, default=20.0, help="seconds per mode")
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--footwear", nargs="+", default=["barefoot"], help="training worlds' footwear, cycled")
    p.add_argument("--surface", nargs="+", default=["flat"], help="training worlds' surfaces, cycled with footwear")
    p.add_argument("--test-footwear", nargs="+", default=None, help="held-out sessions' footwear (default: as train)")
    p.add_argument("--test-surface", nargs="+", default=None, help="held-out sessions' surfaces (default: as train)")
    p.add_argument("--test-worlds", type=int, default=2, help="held-out worlds per mode")
    p.add_argument("--action-std", type=float, default=0.0,
                   help="Gaussian noise of this std on every action (PPO's exploration, e.g. 0.45 as D2 starts): data "
                   "from the rollouts a training iteration prices (default 0: the policy's mean actions)")
    p.set_defaults(func=main)
