"""Sim-to-sim: an exported policy in plain MuJoCo C (the ``mujoco`` package; none of our env code) on the menagerie
G1, against the env, as robotics teams check before deploying (unitree_rl_gym's MuJoCo deploy script convention).

The MuJoCo side rebuilds everything from the robot facts and the policy's layout JSON: the explicit PD law of
``kernels/pd.py`` (tau = clip(Kp (q_des - q) - Kd qd, +-effort limit), the MJCF's own position actuators zeroed),
the gains of ``robot.gains_per_joint``, 500 Hz physics under a 50 Hz policy, and the observation frame
[q - q0, qd, pelvis angular velocity, projected gravity, command, last action (, gait clock)] with its history,
oldest frame first. Both start from the default pose at rest, the command held, no noise, no latency.

Collisions (``collisions``): ``"feet"`` (default) is the env's set: the feet's collision spheres against the floor
and nothing else (the env imports the MJCF without its ``collision`` class meshes and filters self-collisions,
``envs.sim_build.build_g1_builder``). ``"mjcf"`` keeps the MJCF's own set, every link's collision geom, colliding
with the floor and with each other (non-adjacent bodies), which the env does not model: with it the shipped D1's
swing foot strikes the other leg's shank mid-swing (``self_contact_n``). The feet's force (``grf_max`` /
``grf_mean``) is their contact with the floor only, in both.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from .. import robot
from .gait import gait_metrics
from .observers import GRAVITY

CONTACT_THRESHOLD = 1.0  # [N] per-foot vertical force above which a foot is in contact (the env's default)
COLLISIONS = ("feet", "mjcf")
"""``MujocoG1(collisions=...)``: the env's set (the feet's spheres against the floor) or the MJCF's (every geom)."""
ENV_SIDE = {"reset_joint_noise": 0.0, "foot_collision": "menagerie"}
"""The env side's overrides: the reset pose exactly, and the menagerie's 4 foot spheres, the feet the MJCF MuJoCo C
runs has (an evaluation cell otherwise stands on the 8-sphere feet the policies train on)."""


class MujocoG1:
    """The G1 in MuJoCo C with a ground plane, stepped under a policy exactly as the layout JSON says."""

    def __init__(self, layout: dict, *, mjcf: str | None = None, ground_clearance: float = 0.0,
                 collisions: str = "feet"):  # fmt: skip
        """``ground_clearance`` [m]: lift the reset pose until the lowest foot sphere is this far above the plane,
        as the env's ``reset_ground_clearance`` does (0: the plain default pelvis height). ``collisions``: one of
        ``COLLISIONS`` (the module docstring)."""
        import mujoco

        if collisions not in COLLISIONS:
            raise ValueError(f"collisions: expected one of {COLLISIONS}, got {collisions!r}")
        self.mj, self.collisions = mujoco, collisions
        spec = mujoco.MjSpec.from_file(str(robot.g1_mjcf_path(mjcf)))
        floor = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[50, 50, 0.1],
                                        friction=[0.6, 0.005, 1e-4])  # fmt: skip
        floor.name = "sim2sim_floor"
        m = spec.compile()
        self.floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "sim2sim_floor")
        m.opt.timestep = float(layout.get("sim_dt", 0.002))
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # the env's solver_integrator default
        m.opt.iterations, m.opt.ls_iterations = 10, 20  # the env's solver_iterations / solver_ls_iterations
        m.actuator_gainprm[:] = 0.0  # the PD below drives the joints (qfrc_applied), not the MJCF's servos
        m.actuator_biasprm[:] = 0.0
        self.m, self.d = m, mujoco.MjData(m)
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.JOINT_NAMES]
        if min(jid) < 0:
            raise ValueError("sim2sim: the MJCF lacks some of the G1's 29 joints")
        self.qadr, self.vadr = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
        self.effort = m.jnt_actfrcrange[jid, 1].astype(np.float64)
        self.kp, self.kd = (g.astype(np.float64) for g in robot.gains_per_joint(layout.get("gains", "quietwalk")))
        action = layout.get("action", {})
        scale = float(str(action.get("scale", "1.0")).split("*")[0])
        self.scale = scale * self.effort / self.kp
        self.clip = float(action.get("clip", 5.0))
        self.mode = layout.get("action_mode", "offset")
        self.decimation = int(round(float(layout.get("control_dt", 0.02)) / m.opt.timestep))
        self.dt = self.decimation * m.opt.timestep
        obs = layout.get("obs", {})
        self.history = int(obs.get("history_length", 6))
        names = [e["name"] for e in obs.get("frame", [])]
        self.clock = "gait_clock" in names or int(obs.get("frame_size", 96)) == 98
        gait = layout.get("gait") or {}
        self.period, self.period_fast = float(gait.get("period", 0.8)), float(gait.get("period_fast", 0.0))
        self.speeds = tuple(float(v) for v in gait.get("speeds", (1.0, 1.5)))
        self.feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in robot.FOOT_BODIES]
        self.foot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in self.feet
                           and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
                           and (m.geom_contype[g] or m.geom_conaffinity[g])]  # fmt: skip
        if not self.foot_geoms:
            raise ValueError(f"sim2sim: the MJCF has no colliding spheres on {robot.FOOT_BODIES}")
        if collisions == "feet":  # the env's set: foot spheres (contype 1) hit the floor (conaffinity 1), no other pair
            m.geom_contype[:] = m.geom_conaffinity[:] = 0
            m.geom_contype[self.foot_geoms] = 1
            m.geom_conaffinity[self.floor] = 1
        self.q0 = robot.DEFAULT_POSE.astype(np.float64)
        self.ground_clearance = float(ground_clearance)
        self.reset()

    def lowest_foot_point(self) -> float:
        """[m] the lowest point of the feet's collision spheres (centre z - radius) at the current pose."""
        m, d = self.m, self.d
        return float(min(d.geom_xpos[g, 2] - m.geom_size[g, 0] for g in self.foot_geoms))

    def reset(self) -> None:
        m, d = self.m, self.d
        self.mj.mj_resetData(m, d)
        d.qpos[:3] = [0.0, 0.0, robot.DEFAULT_PELVIS_HEIGHT]
        d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        d.qpos[self.qadr] = self.q0
        self.mj.mj_forward(m, d)
        if self.ground_clearance > 0:  # the env's reset lift, so both start from the same height
            d.qpos[2] += max(0.0, self.ground_clearance - self.lowest_foot_point())
            self.mj.mj_forward(m, d)
        self.steps, self.phase, self.action = 0, 0.0, np.zeros(robot.NUM_JOINTS)
        self.command = np.zeros(3)
        frame = self.frame()
        self.frames = [frame] * self.history  # a reset fills the history with the reset frame
        self.command = None

    def _rot(self) -> np.ndarray:
        r = np.zeros(9)
        self.mj.mju_quat2Mat(r, self.d.qpos[3:7])
        return r.reshape(3, 3)  # pelvis -> world

    def frame(self) -> np.ndarray:
        d, rot = self.d, self._rot()
        parts = [d.qpos[self.qadr] - self.q0, d.qvel[self.vadr], d.qvel[3:6], rot.T @ np.array([0.0, 0.0, -1.0]),
                 self.command, self.action]  # fmt: skip
        if self.clock:
            parts.append([math.sin(2 * math.pi * self.phase), math.cos(2 * math.pi * self.phase)])
        return np.concatenate(parts).astype(np.float32)

    def observation(self) -> np.ndarray:
        return np.concatenate(self.frames)

    def foot_forces(self) -> tuple[np.ndarray, float]:
        """((2,) [N] vertical force of the floor on each foot's body, [N] the total normal force of the contacts
        between two of the robot's own geoms (0 unless ``collisions="mjcf"``))."""
        f, out, own = np.zeros(6), np.zeros(2), 0.0
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            if c.efc_address < 0:  # detected but not in the solver (no force)
                continue
            self.mj.mj_contactForce(self.m, self.d, i, f)
            if self.floor not in (c.geom1, c.geom2):
                own += f[0]
                continue
            b = self.m.geom_bodyid[c.geom2 if c.geom1 == self.floor else c.geom1]
            for k, foot in enumerate(self.feet):
                if b == foot:
                    out[k] += abs(c.frame[2] * f[0])  # normal force's vertical part (frame row 0 is the normal)
        return out, float(own)

    def clock_phase(self) -> float:
        """The gait clock's phase after this step, written from the export's layout (not the env's code): frac(t /
        period) at one period; with ``period_fast`` the phase integrates dt / period at the planar command speed
        (``period`` up to speeds[0], ``period_fast`` from speeds[1], linear between)."""
        if not self.period_fast > 0:
            return (self.steps * self.dt / self.period) % 1.0
        lo, hi = self.speeds
        s = min(max((float(np.hypot(*self.command[:2])) - lo) / (hi - lo), 0.0), 1.0)
        return (self.phase + self.dt / (self.period + s * (self.period_fast - self.period))) % 1.0

    def sole(self) -> tuple[np.ndarray, np.ndarray]:
        """((2, 3) world position [m], (2, 3) world velocity [m/s]) of each sole centre."""
        pos, vel, v6 = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(6)
        for k, b in enumerate(self.feet):
            r = self.d.xmat[b].reshape(3, 3)
            pos[k] = self.d.xpos[b] + r @ np.asarray(robot.SOLE_CENTER)
            self.mj.mj_objectVelocity(self.m, self.d, self.mj.mjtObj.mjOBJ_BODY, b, v6, 0)
            vel[k] = v6[3:] + np.cross(v6[:3], pos[k] - self.d.xpos[b])
        return pos, vel

    def step(self, action: np.ndarray, command) -> dict:
        """One control step: PD targets from ``action`` (29,), ``decimation`` physics steps with the PD each substep.
        Returns this step's record (the max / mean over substeps of the floor's force on each foot, the max of the
        robot's self-contact force ``self_contact_n``, the state after it)."""
        m, d = self.m, self.d
        self.command = np.asarray(command, float)
        a = np.clip(np.nan_to_num(np.asarray(action, float)), -self.clip, self.clip)
        base = d.qpos[self.qadr].copy() if self.mode == "delta" else self.q0
        q_des = base + self.scale * a
        fmax, fsum, own = np.zeros(2), np.zeros(2), 0.0
        for _ in range(self.decimation):
            q, qd = d.qpos[self.qadr], d.qvel[self.vadr]
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[self.vadr] = np.clip(self.kp * (q_des - q) - self.kd * qd, -self.effort, self.effort)
            self.mj.mj_step(m, d)
            f, o = self.foot_forces()
            fmax, fsum, own = np.maximum(fmax, f), fsum + f, max(own, o)
        self.action, self.steps = a, self.steps + 1
        self.phase = self.clock_phase()
        self.frames = self.frames[1:] + [self.frame()]
        rot = self._rot()
        pos, vel = self.sole()
        quat = d.qpos[3:7]
        return {"grf_max": fmax, "grf_mean": fsum / self.decimation, "self_contact_n": own,
                "sole_pos": pos, "sole_vel": vel, "base_lin_vel": rot.T @ d.qvel[:3],
                "base_ang_vel": d.qvel[3:6].copy(),
                "base_quat": np.array([quat[1], quat[2], quat[3], quat[0]]), "height": float(d.qpos[2]),
                "projected_gravity": rot.T @ np.array([0.0, 0.0, -1.0]),
                "tilt": math.acos(float(np.clip(-(rot.T @ [0, 0, -1.0])[2], -1, 1)))}  # fmt: skip


def mujoco_rollout(policy, command, steps: int, *, mjcf: str | None = None, collisions: str = "feet") -> dict:
    """Run ``policy`` (``policies.Policy``) in MuJoCo C for ``steps`` control steps; returns stacked records (T, ...)
    with a world axis of 1 (T, 1, ...), the observations ``obs`` (T + 1, size) from the reset on, and ``fell``."""
    sim = MujocoG1(policy.layout, mjcf=mjcf, ground_clearance=policy.env_config().reset_ground_clearance,
                   collisions=collisions)  # fmt: skip
    obs, rows, fell = [sim.observation()], [], False
    for _ in range(steps):
        a = policy(torch.as_tensor(obs[-1][None]))[0].numpy()
        r = sim.step(a, command)
        rows.append(r)
        obs.append(sim.observation())
        fell = fell or r["height"] < 0.45 or r["tilt"] > 1.22  # the env's termination_height / termination_tilt
    out = {k: np.stack([r[k] for r in rows])[:, None] for k in rows[0] if k not in ("height", "tilt")}
    out["obs"], out["fell"], out["dt"] = np.stack(obs), fell, sim.dt
    out["mass_kg"] = float(sim.m.body_mass.sum())
    return out


def _metrics(rec: dict, command, dt: float, settle: int, mass_kg: float) -> dict:
    contact = rec["grf_max"] > CONTACT_THRESHOLD
    s = slice(settle, None)
    g = gait_metrics(contact[s], rec["sole_pos"][s, ..., 2], np.linalg.norm(rec["sole_vel"][s, ..., :2], axis=-1),
                     rec["grf_mean"][s], rec["grf_max"][s], rec["projected_gravity"][s], dt,
                     np.array([mass_kg * GRAVITY]))  # fmt: skip
    v = np.concatenate([rec["base_lin_vel"][settle:, 0, :2], rec["base_ang_vel"][settle:, 0, 2:3]], 1).mean(0)
    first = np.zeros_like(contact)
    first[1:] = contact[1:] & ~contact[:-1]
    land = rec["grf_max"][s][first[s]]  # touchdowns after the settle time, as the env's LocomotionObserver scores
    return {"achieved_velocity": v.tolist(), "mean_velocity_error_m_s": float(np.linalg.norm(v[:2] - command[:2])),
            "mean_yaw_rate_error_rad_s": float(abs(v[2] - command[2])),
            "landing_force_n": float(land.mean()) if land.size else float("nan"),
            **{k: float(x[0]) for k, x in g.items()}}  # fmt: skip


def compare(path: str | Path, *, command=(1.2, 0.0, 0.0), seconds: float = 10.0, settle_s: float = 2.0,
            trials: int = 1, surface: str = "flat", seed: int = 0, mjcf: str | None = None,
            collisions: str = "feet") -> dict:  # fmt: skip
    """The suite metrics of the exported policy at ``path`` in the env (world 0 of ``trials``) and in MuJoCo C, side
    by side, with their differences and the issue's agreement targets (0.02 m/s, 5 % landing force). ``collisions``:
    MuJoCo C's collision set (``COLLISIONS``); ``self_contact_steps`` counts MuJoCo C's scored steps with a contact
    between two robot geoms (0 with the env's set)."""
    from ..policies import load_policy
    from .cells import Cell, run_cells
    from .observers import world_mass_kg

    pol = load_policy(path)
    if pol.kind == "checkpoint":
        raise ValueError(f"sim2sim: {path} is a training checkpoint; export it first (quietwalk export)")
    cmd = np.asarray(command, float)
    steps, settle = int(round(seconds / 0.02)), int(round(settle_s / 0.02))
    masses = []
    run = run_cells(pol, [Cell("sim2sim", tuple(cmd), "barefoot", surface)], trials=trials, seconds=seconds,
                    settle_s=settle_s, seed=seed, env_overrides=ENV_SIDE,
                    on_env=lambda env: masses.append(float(world_mass_kg(env)[0])))  # fmt: skip
    env_m = {k: (float(v[0]) if np.ndim(v) == 1 else np.asarray(v[0]).tolist()) for k, v in run.worlds.items()}
    mj = mujoco_rollout(pol, cmd, steps, mjcf=mjcf, collisions=collisions)
    mj_m = _metrics(mj, cmd, mj["dt"], settle, mj["mass_kg"])
    mj_m["fell"] = bool(mj["fell"])
    keys = ["mean_velocity_error_m_s", "mean_yaw_rate_error_rad_s", "landing_force_n", "touchdowns_per_foot_per_s",
            "swing_duration_s", "swing_clearance_m", "duty_factor", "double_support_share", "foot_slip_m_per_step",
            "peak_grf_bw", "peak_grf_max_bw", "torso_pitch_rms_rad", "torso_roll_rms_rad"]  # fmt: skip
    rows = {k: {"env": env_m.get(k), "mujoco": mj_m.get(k)} for k in keys}
    for r in rows.values():
        e, m = r["env"], r["mujoco"]
        r["diff"] = None if e is None or m is None else m - e
    vel_env, vel_mj = np.asarray(env_m["achieved_velocity"]), np.asarray(mj_m["achieved_velocity"])
    land_rel = abs(mj_m["landing_force_n"] - env_m["landing_force_n"]) / max(env_m["landing_force_n"], 1e-9)
    return {
        "policy": str(path), "command": cmd.tolist(), "seconds": seconds, "settle_s": settle_s, "surface": surface,
        "collisions": collisions, "self_contact_steps": int((mj["self_contact_n"][settle:] > CONTACT_THRESHOLD).sum()),
        "achieved_velocity": {"env": vel_env.tolist(), "mujoco": vel_mj.tolist(),
                              "diff_m_s": float(np.linalg.norm(vel_mj[:2] - vel_env[:2]))},
        "landing_force_rel_diff": float(land_rel), "fell": {"env": bool(env_m["fell"]), "mujoco": mj_m["fell"]},
        "mass_kg": {"env": masses[0] if masses else None, "mujoco": mj["mass_kg"]}, "metrics": rows,
        "targets": {"velocity_m_s": 0.02, "landing_force_rel": 0.05},
        "agree": bool(np.linalg.norm(vel_mj[:2] - vel_env[:2]) <= 0.02 and land_rel <= 0.05),
    }  # fmt: skip
