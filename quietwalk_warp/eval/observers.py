"""What a rollout measures (observers of ``eval.rollout.rollout``), one value per world.

Each observer keeps device tensors per step (no host sync) and returns NumPy arrays from ``result()``, indexed by
world, so a protocol can group worlds into cells and trials. Steps before ``settle_steps`` (the start from rest) and
after a world's first fall are not scored; falls count over the whole rollout.
"""

from __future__ import annotations

import numpy as np
import torch

from .gait import gait_metrics
from .rollout import StepInfo

GRAVITY = 9.81  # [m/s^2]


def world_mass_kg(env) -> np.ndarray:
    """(N,) [kg] each world's mass (footwear and any payload included): the env's ``world_mass_kg`` on the host."""
    return env.world_mass_kg.detach().cpu().numpy().astype(float)


class _Trace:
    """Per-step device copies of some env tensors, stacked to (T, N, ...) NumPy on demand."""

    def __init__(self, fields: dict):
        self.fields, self.rows = fields, {k: [] for k in fields}
        self.alive: list[torch.Tensor] = []

    def add(self, env, info: StepInfo) -> None:
        for k, get in self.fields.items():
            self.rows[k].append(get(env).detach().clone())
        self.alive.append(info.alive.clone())

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.alive:
            raise ValueError("observer: no steps observed")
        out = {k: torch.stack(v).float().cpu().numpy() for k, v in self.rows.items()}
        out["alive"] = torch.stack(self.alive).cpu().numpy()
        return out


class LocomotionObserver:
    """Velocity tracking, falls, GRF and landing per world.

    ``result()`` (N worlds): ``lin_vel_error_m_s`` mean over scored steps of |command_xy - v_xy| (instantaneous);
    ``yaw_rate_error_rad_s`` likewise for the yaw rate; ``mean_velocity_error_m_s`` |command_xy - mean v_xy| (the
    stride-averaged walking speed's error, what a tracking target means); ``mean_yaw_rate_error_rad_s``;
    ``achieved_velocity`` (N, 3) mean (vx, vy [m/s], wz [rad/s]) pelvis frame; ``fell`` bool (whole rollout);
    ``peak_grf_n`` [N] max over feet and scored steps of the substep (500 Hz) max; ``mean_grf_n`` [N] mean over
    scored steps and feet of the substep mean; ``landing_force_n`` [N] mean substep-max GRF at scored touchdowns;
    ``touchdown_speed_m_s`` mean -v_z of a sole in the control step before its touchdown (the step of the touchdown
    has already arrested it); ``touchdowns`` count. Scored steps: from ``settle_steps`` to the world's first fall.
    """

    name = "locomotion"

    def __init__(self, settle_steps: int = 0):
        if settle_steps < 0:
            raise ValueError(f"settle_steps: expected >= 0, got {settle_steps}")
        self.settle_steps = int(settle_steps)

    def start(self, env, steps: int) -> None:
        if self.settle_steps >= steps:
            raise ValueError(f"settle_steps ({self.settle_steps}) must be below the rollout's steps ({steps})")
        n, d = env.num_envs, env.device
        z = lambda *s: torch.zeros(*s, device=d)  # noqa: E731
        self.err_v, self.err_w, self.count, self.vel, self.cmd = z(n), z(n), z(n), z(n, 3), z(n, 3)
        self.fell = torch.zeros(n, dtype=torch.bool, device=d)
        self.peak, self.grf_sum = z(n, 2), z(n, 2)
        self.land_sum, self.speed_sum, self.td = z(n), z(n), z(n)
        self.sink_prev = -env.sole_vel[:, :, 2].clone()

    def observe(self, env, info: StepInfo) -> None:
        self.fell |= info.fell
        sink, self.sink_prev = self.sink_prev, -env.sole_vel[:, :, 2].clone()
        if info.step < self.settle_steps:  # the first steps from the standing start are not the gait's landings
            return
        alive = info.alive
        a = alive.float()
        self.err_v += torch.linalg.norm(env.commands[:, :2] - env.base_lin_vel[:, :2], dim=1) * a
        self.err_w += (env.commands[:, 2] - env.base_ang_vel[:, 2]).abs() * a
        self.vel += torch.cat([env.base_lin_vel[:, :2], env.base_ang_vel[:, 2:3]], 1) * a[:, None]
        self.cmd += env.commands * a[:, None]
        self.count += a
        f = ((env.first_contact > 0) & alive[:, None]).float()
        self.land_sum += (env.grf_max * f).sum(1)
        self.speed_sum += (sink * f).sum(1)
        self.td += f.sum(1)
        self.peak = torch.maximum(self.peak, env.grf_max * a[:, None])
        self.grf_sum += env.grf_mean * a[:, None]

    def result(self) -> dict[str, np.ndarray]:
        h = lambda t: t.detach().float().cpu().numpy()  # noqa: E731
        c = np.maximum(h(self.count), 1)
        none = h(self.count) == 0
        nan = lambda a: np.where(none.reshape(-1, *([1] * (a.ndim - 1))), np.nan, a)  # noqa: E731
        vel, cmd = h(self.vel) / c[:, None], h(self.cmd) / c[:, None]
        td = h(self.td)
        with np.errstate(invalid="ignore", divide="ignore"):
            return {
                "lin_vel_error_m_s": nan(h(self.err_v) / c), "yaw_rate_error_rad_s": nan(h(self.err_w) / c),
                "mean_velocity_error_m_s": nan(np.linalg.norm(cmd[:, :2] - vel[:, :2], axis=1)),
                "mean_yaw_rate_error_rad_s": nan(np.abs(cmd[:, 2] - vel[:, 2])),
                "achieved_velocity": nan(vel), "fell": h(self.fell).astype(bool),
                "peak_grf_n": nan(h(self.peak).max(1)), "mean_grf_n": nan((h(self.grf_sum) / c[:, None]).mean(1)),
                "landing_force_n": np.where(td > 0, h(self.land_sum) / td, np.nan),
                "touchdown_speed_m_s": np.where(td > 0, h(self.speed_sum) / td, np.nan), "touchdowns": td,
            }  # fmt: skip


class GaitObserver:
    """The gait metrics of ``eval.gait`` per world, over each world's scored steps (from ``settle_steps`` to its
    first fall); ``leg_clearance_min_m`` where the env has ``leg_clearance`` (``G1Env``). ``body_weight_n`` (N,) or
    scalar [N]: default the model's total mass per world (footwear included) x g."""

    name = "gait"

    def __init__(self, settle_steps: int = 0, body_weight_n=None):
        self.settle_steps, self.body_weight_n = int(settle_steps), body_weight_n

    def start(self, env, steps: int) -> None:
        self.dt = env.dt
        if self.body_weight_n is None:
            self.body_weight_n = world_mass_kg(env) * GRAVITY
        self.trace = _Trace({"contact": lambda e: e.contact, "sole_z": lambda e: e.sole_pos[:, :, 2],
                             "sole_speed_xy": lambda e: torch.linalg.norm(e.sole_vel[:, :, :2], dim=2),
                             "grf_mean": lambda e: e.grf_mean, "grf_max": lambda e: e.grf_max,
                             "projected_gravity": lambda e: e.projected_gravity})  # fmt: skip
        if hasattr(env, "leg_clearance"):  # (a duck-typed env without body poses measures the rest)
            self.trace.fields["leg_clearance"] = lambda e: e.leg_clearance
            self.trace.rows["leg_clearance"] = []

    def observe(self, env, info: StepInfo) -> None:
        self.trace.add(env, info)

    def result(self) -> dict[str, np.ndarray]:
        a = self.trace.arrays()
        t, n = a["alive"].shape
        bw = np.broadcast_to(np.asarray(self.body_weight_n, float), (n,))
        out: dict[str, np.ndarray] = {}
        for w in range(n):
            dead = np.flatnonzero(~a["alive"][:, w])
            end = int(dead[0]) if dead.size else t  # the step of the fall is the first not scored
            seg = slice(self.settle_steps, end)
            if end - self.settle_steps < 2:
                continue
            g = lambda k: a[k][seg, w : w + 1]  # noqa: E731
            m = gait_metrics(g("contact") > 0.5, g("sole_z"), g("sole_speed_xy"), g("grf_mean"), g("grf_max"),
                             g("projected_gravity"), self.dt, bw[w : w + 1],
                             leg_clearance=g("leg_clearance") if "leg_clearance" in a else None)  # fmt: skip
            for k, v in m.items():
                out.setdefault(k, np.full(n, np.nan))[w] = v[0]
        return out


class PredictorObserver:
    """A GRF predictor against the simulator's truth on the same rollout: ``provider(env) -> (N, 2) [N]`` vs
    ``env.grf_mean`` (the mean over the step's substeps, the PINN's label). ``result()``: per world ``rmse_n``,
    ``mae_n`` over both feet and ``r2`` (NaN for a constant truth), after ``skip_steps`` (the history fills up)."""

    name = "predictor"

    def __init__(self, provider, skip_steps: int = 5):
        self.provider, self.skip_steps = provider, int(skip_steps)

    def start(self, env, steps: int) -> None:
        self.last = None  # (N, 2) [N] this step's prediction (a recorder reuses it: one predictor call per step)
        self.trace = _Trace({"pred": self._predict, "true": lambda e: e.grf_mean})

    def _predict(self, env) -> torch.Tensor:
        self.last = self.provider(env)
        return self.last

    def observe(self, env, info: StepInfo) -> None:
        self.trace.add(env, info)

    def result(self) -> dict[str, np.ndarray]:
        a = self.trace.arrays()
        pred, true = a["pred"][self.skip_steps :], a["true"][self.skip_steps :]
        ok = np.broadcast_to(a["alive"][self.skip_steps :, :, None], true.shape)
        e = np.where(ok, pred - true, 0.0)
        n = np.maximum(ok.sum((0, 2)), 1)
        mean = np.where(ok, true, 0.0).sum((0, 2)) / n
        var = (np.where(ok, true - mean[None, :, None], 0.0) ** 2).sum((0, 2))
        sse = (e**2).sum((0, 2))
        with np.errstate(invalid="ignore", divide="ignore"):
            return {"rmse_n": np.sqrt(sse / n), "mae_n": np.abs(e).sum((0, 2)) / n,
                    "r2": np.where(var > 0, 1 - sse / var, np.nan)}  # fmt: skip


class SubstepObserver:
    """The physics-rate (500 Hz) per-foot vertical GRF and sole-centre height of every world, when the env records
    them (``G1EnvConfig.record_substeps``: ``grf_substeps`` / ``sole_z_substeps`` (N, S, 2) per control step).

    ``result()``: ``{"available": False}`` without them, else ``available``, ``sim_dt`` [s], ``substep_grf`` and
    ``substep_sole_z`` (T, N, 2, S) [N, m] (the layout of ``acoustics.windows.touchdown_windows``, which cuts the
    500 Hz touchdown windows of the noise measure from them) and ``grf_500hz`` (T*S, N, 2) [N] as one time series.
    Without them the landing peaks are still 500 Hz maxima (``grf_max`` is the max over the substeps)."""

    name = "substeps"

    def start(self, env, steps: int) -> None:
        self.available = getattr(env, "grf_substeps", None) is not None
        self.sim_dt = env.sim_dt if self.available else None
        self.grf: list[torch.Tensor] = []
        self.sole_z: list[torch.Tensor] = []

    def observe(self, env, info: StepInfo) -> None:
        if self.available:
            self.grf.append(env.grf_substeps.detach().clone())
            self.sole_z.append(env.sole_z_substeps.detach().clone())

    def result(self) -> dict:
        if not self.available or not self.grf:
            return {"available": False}
        g = torch.stack(self.grf).cpu().numpy().transpose(0, 1, 3, 2)  # (T, N, S, 2) -> (T, N, 2, S)
        z = torch.stack(self.sole_z).cpu().numpy().transpose(0, 1, 3, 2)
        t, n = g.shape[:2]
        return {"available": True, "sim_dt": self.sim_dt, "substep_grf": g, "substep_sole_z": z,
                "grf_500hz": g.transpose(0, 3, 1, 2).reshape(-1, n, 2)}  # fmt: skip


def cell_stats(values: np.ndarray, worlds) -> dict:
    """{"mean", "std", "n"} over the given worlds of a per-world array (NaNs left out; booleans as 0/1, so a fall
    flag gives the fall rate; std is the population std over trials, 0 for one trial)."""
    v = np.asarray(values)[list(worlds)].astype(float)
    v = v[np.isfinite(v)] if v.ndim == 1 else v
    if v.size == 0:
        return {"mean": None, "std": None, "n": 0}
    if v.ndim > 1:
        return {"mean": v.mean(0).tolist(), "std": v.std(0).tolist(), "n": int(v.shape[0])}
    return {"mean": float(v.mean()), "std": float(v.std()), "n": int(v.size)}
