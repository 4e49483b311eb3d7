"""The physics side of the G1 env: Newton model -> SolverMuJoCo (mujoco_warp) -> states/control, one captured graph
per control step (explicit PD + solver step + contact-force readout, every substep).

Buffers are Warp arrays; ``G1Env`` views them with ``wp.to_torch`` (same memory, no copies).
"""

from __future__ import annotations

import numpy as np
import warp as wp

import newton

from ..kernels.observations import launch_grf_accumulate, launch_sole_state
from ..kernels.pd import launch_pd
from . import g1_model
from .config import G1EnvConfig


def build_g1_builder(cfg: G1EnvConfig) -> newton.ModelBuilder:
    """One G1 articulation (joints in EFFORT mode, feet-only collision) in its default pose."""
    b = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(b)
    b.add_mjcf(str(g1_model.g1_mjcf_path(cfg.mjcf)), ignore_classes=["collision"], enable_self_collisions=False)
    if b.joint_dof_count != g1_model.DOFS_PER_WORLD or b.joint_coord_count != g1_model.COORDS_PER_WORLD:
        raise ValueError(
            f"mjcf: expected a floating-base G1 with 29 joints ({g1_model.DOFS_PER_WORLD} DOFs), "
            f"got {b.joint_dof_count} DOFs / {b.joint_coord_count} coordinates"
        )
    names = [lbl.rsplit("/", 1)[-1] for lbl in b.joint_label[1:]]
    if tuple(names) != g1_model.JOINT_NAMES:
        raise ValueError(f"mjcf: joint order differs from the G1's: {names}")
    for i in range(g1_model.NUM_JOINTS):
        b.joint_q[7 + i] = float(g1_model.DEFAULT_POSE[i])
        b.joint_target_mode[6 + i] = int(newton.JointTargetMode.EFFORT)
        b.joint_target_ke[6 + i] = 0.0
        b.joint_target_kd[6 + i] = 0.0
    b.joint_q[2] = g1_model.DEFAULT_PELVIS_HEIGHT
    return b


class G1Sim:
    """Newton model, solver, double-buffered state, contacts, foot contact sensor and the per-step buffers.

    Attributes (Warp arrays, N = num worlds):
        q_des (N, 29) [rad] PD targets; kp, kd, effort_limit (29,) gains [N m/rad, N m s/rad] and limits [N m];
        torque (N, 29) [N m] last substep's PD torque; grf_last/grf_max/grf_mean (N, 2) [N] per-foot vertical force;
        sole_point (N, 2) vec3 [m] sole centre in the foot frame; sole_pos/sole_vel (N, 2) vec3 [m, m/s] world.
    """

    def __init__(self, cfg: G1EnvConfig):
        self.cfg = cfg
        self.device = cfg.device
        n = cfg.num_envs
        with wp.ScopedDevice(self.device):
            robot = build_g1_builder(cfg)
            self.bodies_per_world = robot.body_count
            self.body_names = [lbl.rsplit("/", 1)[-1] for lbl in robot.body_label]
            self.foot_body = [self.body_names.index(name) for name in g1_model.FOOT_BODIES]
            scene = newton.ModelBuilder()
            scene.replicate(robot, n)
            scene.add_ground_plane()
            self.model = scene.finalize(device=self.device)
            self.solver = newton.solvers.SolverMuJoCo(
                self.model,
                solver="newton",
                integrator="implicitfast",
                cone="pyramidal",
                iterations=cfg.solver_iterations,
                ls_iterations=cfg.solver_ls_iterations,
                njmax=cfg.njmax,
                nconmax=cfg.nconmax,
            )
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()
            newton.eval_fk(self.model, self.model.joint_q, self.model.joint_qd, self.state_0)
            self.collision = newton.CollisionPipeline(
                self.model, rigid_contact_max=self.solver.get_max_contact_count(), soft_contact_max=0
            )
            self.contacts = self.collision.contacts()
            self.sensor = newton.sensors.SensorContact(
                self.model, sensing_bodies=[f"*/{name}" for name in g1_model.FOOT_BODIES],
                request_contact_attributes=False,
            )  # fmt: skip
            if self.sensor.total_force.shape[0] != 2 * n:
                raise RuntimeError(f"contact sensor found {self.sensor.total_force.shape[0]} feet, expected {2 * n}")
            self.observables = self.solver.observables(
                contacts=self.contacts, kinds=self.sensor.solver_observable_kinds
            )
            kp, kd = g1_model.gains_per_joint(cfg.gains)
            limits = self.model.joint_effort_limit.numpy()[6 : 6 + g1_model.NUM_JOINTS].astype(np.float32)
            self.kp = wp.array(kp, dtype=float)
            self.kd = wp.array(kd, dtype=float)
            self.effort_limit = wp.array(limits, dtype=float)
            self.q_des = wp.array(np.tile(g1_model.DEFAULT_POSE, (n, 1)), dtype=float)
            self.torque = wp.zeros((n, g1_model.NUM_JOINTS), dtype=float)
            self.grf_last = wp.zeros((n, 2), dtype=float)
            self.grf_max = wp.zeros((n, 2), dtype=float)
            self.grf_mean = wp.zeros((n, 2), dtype=float)
            self.sole_point = wp.array(np.tile(np.asarray(g1_model.SOLE_CENTER, np.float32), (n, 2, 1)), dtype=wp.vec3)
            self.sole_pos = wp.zeros((n, 2), dtype=wp.vec3)
            self.sole_vel = wp.zeros((n, 2), dtype=wp.vec3)
            self.foot_body_wp = wp.array(np.asarray(self.foot_body, np.int32), dtype=int)
            self.world_mask = wp.zeros(n + 1, dtype=bool)
        self.graph = None
        self._stream = None

    # ------------------------------------------------------------------------------------------------ stepping
    def _substeps(self) -> None:
        cfg = self.cfg
        for k in range(cfg.decimation):
            launch_pd(
                self.state_0.joint_q, self.state_0.joint_qd, self.q_des, self.kp, self.kd, self.effort_limit,
                self.control.joint_f, self.torque,
            )  # fmt: skip
            read = cfg.grf_every_substep or k == cfg.decimation - 1
            self.solver.step(
                self.state_0, self.state_1, self.control, self.contacts, cfg.sim_dt,
                observables=self.observables if read else None,
            )  # fmt: skip
            self.state_0, self.state_1 = self.state_1, self.state_0
            if read:
                self.sensor.update(self.state_0, self.contacts, observables=self.observables)
                launch_grf_accumulate(
                    self.sensor.total_force, 0 if not cfg.grf_every_substep else k,
                    cfg.decimation if cfg.grf_every_substep else 1, self.grf_last, self.grf_max, self.grf_mean,
                )  # fmt: skip
        launch_sole_state(
            self.state_0.body_q, self.state_0.body_qd, self.model.body_com, self.foot_body_wp, self.bodies_per_world,
            self.sole_point, self.sole_pos, self.sole_vel,
        )  # fmt: skip

    def capture(self, stream=None) -> None:
        """Run one control step eagerly (compiles kernels, warms buffers), then capture the next as a graph.

        An even number of substeps leaves state_0 where it started, so the graph can be replayed.
        """
        self._stream = stream
        with wp.ScopedDevice(self.device):
            self._substeps()
            if not self.cfg.use_graph:
                return
            if self.cfg.decimation % 2:
                raise ValueError("decimation must be even to capture the control step")
            with wp.ScopedCapture(device=self.device, stream=stream) as cap:
                self._substeps()
            self.graph = cap.graph

    def step(self) -> None:
        """Advance one control step (``decimation`` physics steps)."""
        if self.graph is not None:
            wp.capture_launch(self.graph, stream=self._stream)
        else:
            with wp.ScopedDevice(self.device):
                self._substeps()

    def reset_worlds(self) -> None:
        """Clear MuJoCo's per-world solver buffers (warm start, applied forces) of the worlds flagged in
        ``world_mask`` (N + 1,) and refresh their body poses and sole states from ``state_0.joint_q/qd`` (which the
        caller has written). Runs on the device, no host sync."""
        with wp.ScopedDevice(self.device):
            self.solver.reset(self.state_0, self.world_mask, flags=0)
            newton.eval_fk(self.model, self.state_0.joint_q, self.state_0.joint_qd, self.state_0, mask=self.world_mask)
            launch_sole_state(
                self.state_0.body_q, self.state_0.body_qd, self.model.body_com, self.foot_body_wp,
                self.bodies_per_world, self.sole_point, self.sole_pos, self.sole_vel,
            )  # fmt: skip
