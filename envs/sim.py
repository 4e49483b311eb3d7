"""The physics side of the G1 env: Newton model -> SolverMuJoCo (mujoco_warp) -> states/control, one captured graph
per control step (explicit PD + solver step + the feet's contact forces, every substep). ``substep_mode="mujoco"``
(default) steps mujoco_warp's data directly between one state push and one pull (+ FK) per control step;
``"newton"`` calls ``SolverMuJoCo.step`` (push, step, pull + FK, contact conversion, contact sensor) every substep.

Buffers are Warp arrays; ``G1Env`` views them with ``wp.to_torch`` (same memory, no copies).

Footwear and surfaces (per world, one vectorized model):

* ``foot_collision="menagerie"``: the menagerie's 4 spheres per foot, barefoot only (the cost of the paper's
  baseline runs). ``"spheres"``: K = ``assets.footwear.NUM_SPHERES`` (8) spheres per foot, every world in its own
  footwear. ``"auto"`` (default): menagerie when every world is barefoot, else spheres.
* A world's footwear is written into the finalized model, world by world: its foot spheres' positions
  (``shape_transform``) and radii (``shape_scale``), the foot links' mass, COM and inertia (the merged foot+shoe
  link of ``assets.footwear.build_footwear``), and the sole point used for the sole kinematics (on the shoe's contact
  plane); then ``solver.notify_model_changed(SHAPE_PROPERTIES | BODY_INERTIAL_PROPERTIES)``. Only the edited worlds
  change; the captured graph stays valid (the solver's arrays are updated in place).
* Switching footwear between episodes (curriculum) is the same write at a world's reset (``G1Env.set_footwear``).
* A world's surface (``envs.surfaces``) is written on its foot spheres: friction, ``solref`` (raw MuJoCo values),
  ``solimp``. With ``sole_compliance`` the shoe's sole spring is put in series with the floor.
* ``terrain``: one seeded heightfield in place of the ground plane, a tile (a strip along x) per distinct terrain
  name (``surfaces.terrain_grid``); each world starts at its terrain's tile spawn (``spawn_origin``).
"""

from __future__ import annotations

import mujoco_warp
import numpy as np
import warp as wp

import newton

from ..kernels.observations import launch_base_frame, launch_grf_accumulate, launch_imu, launch_sole_state
from ..kernels.foot_contact import launch_foot_contact_force
from ..kernels.impact import launch_impact_reward
from ..kernels.pd import MotorRandomization, launch_pd
from ..kernels.substeps import launch_record_grf, launch_record_sole_z_mujoco, launch_record_sole_z_newton
from . import g1_model, surfaces
from .config import G1EnvConfig
from .domain_rand import latency_stages
from .sim_build import (  # noqa: F401  (FootwearSpec, footwear_spec, MENAGERIE_SPHERES: also imported from here)
    MENAGERIE_SPHERES,
    SOLREF_MODE_RAW,
    FootwearSpec,
    build_g1_builder,
    footwear_spec,
    quiet_iteration_warnings,
    resolve_foot_collision,
    solver_capacity,
    spheres_per_foot,
)


def foot_geom_map(solver, foot_body) -> np.ndarray:
    """(ngeom,) int32: for each geom of MuJoCo Warp's per-world template, the foot (0 left, 1 right) whose Newton
    body ``foot_body[f]`` carries it, else -1 (``kernels.foot_contact``'s ``geom_foot``)."""
    body_to_newton = solver.mjc_body_to_newton.numpy()[0]  # MuJoCo body -> Newton body of world 0 (-1: world)
    geom_body = solver.mjw_model.geom_bodyid.numpy()
    geom_foot = np.full(len(geom_body), -1, dtype=np.int32)
    for foot, body in enumerate(foot_body):
        geom_foot[body_to_newton[geom_body] == body] = foot
    return geom_foot


class G1Sim:
    """Newton model, solver, state (double-buffered for ``substep_mode="newton"``), the feet's contact-force readout
    (``"mujoco"``: ``geom_foot`` (ngeom,) and ``foot_fz`` (N, 2) of ``kernels.foot_contact``; ``"newton"``: contacts,
    observables and Newton's contact sensor) and the per-step buffers.

    Attributes (Warp arrays, N = num worlds):
        q_des (N, 29) [rad] PD targets, stage 0 of q_des_hist (S, N, 29) (the S - 1 control steps before kept for
        action latency); motor (``kernels.pd.MotorRandomization``) per-world latency, gain scales, encoder offsets; kp, kd, effort_limit (29,) gains [N m/rad, N m s/rad] and limits [N m];
        torque (N, 29) [N m] last substep's PD torque; grf_last/grf_max/grf_mean (N, 2) [N] per-foot vertical force;
        sole_point (N, 2) vec3 [m] sole centre in the foot frame; sole_pos/sole_vel (N, 2) vec3 [m, m/s] world;
        impact_alpha (N,) [1/N^2] and impact_reward_gt (N,) = -alpha (f_L^2 + f_R^2) from grf_max, both written in the
        captured step (the env's impact reward on ground truth costs no launch of its own);
        grf_substeps, sole_z_substeps (N, decimation, 2) [N, m]: with ``cfg.record_substeps``, each substep's per-foot
        vertical force (what grf_max/grf_mean fold) and the foot's lowest-point height (min over its spheres,
        ``foot_spheres`` (N, 2, K) vec4 centre + radius in the foot frame) at the substep's end; else None.

    Footwear and surfaces (host side, per world): ``footwear``/``surface`` (N,) names, ``sole_drop`` (N,) [m],
    ``world_mass`` (N,) [kg], ``foot_shapes`` (N, 2, K) shape indices, ``foot_collision``, ``spheres_per_foot`` K,
    ``spawn_origin`` (N, 2) float32 [m] the xy each world is reset to (its terrain tile's spawn; 0 on flat ground).
    """

    def __init__(self, cfg: G1EnvConfig):
        self.cfg = cfg
        self.device = cfg.device
        n = cfg.num_envs
        self.foot_collision = resolve_foot_collision(cfg)
        self.spheres_per_foot = spheres_per_foot(self.foot_collision)
        with wp.ScopedDevice(self.device):
            robot, foot_shapes = build_g1_builder(cfg, self.spheres_per_foot)
            self.bodies_per_world = robot.body_count
            self.body_names = [lbl.rsplit("/", 1)[-1] for lbl in robot.body_label]
            self.foot_body = [self.body_names.index(name) for name in g1_model.FOOT_BODIES]
            shapes_per_world = robot.shape_count
            scene = newton.ModelBuilder()
            scene.replicate(robot, n)
            self.spawn_origin = np.zeros((n, 2), dtype=np.float32)
            if cfg.terrain is None:
                scene.add_ground_plane()
            else:
                grid = surfaces.terrain_grid(cfg.terrain_tiles(), cfg.terrain_size, cfg.seed, cfg.terrain_width,
                                             cfg.terrain_spawn_x)  # fmt: skip
                tile = {name: k for k, name in enumerate(grid.names)}
                self.spawn_origin[:] = grid.spawns[[tile[t] for t in cfg.terrain_per_world()]]
                h = grid.heights
                scene.add_shape_heightfield(
                    xform=wp.transform((*grid.center, 0.0), wp.quat_identity()),
                    heightfield=newton.Heightfield(data=h, nrow=h.shape[0], ncol=h.shape[1], hx=grid.half_extent[0],
                                                   hy=grid.half_extent[1]))  # fmt: skip
            self.model = scene.finalize(device=self.device)
            self.foot_shapes = foot_shapes[None] + shapes_per_world * np.arange(n)[:, None, None]
            self._check_foot_shapes()
            self.world_mass = self.model.body_mass.numpy().reshape(n, -1).sum(1)
            self.footwear = ["barefoot"] * n
            self.surface = cfg.surface_per_world()
            self.sole_drop = np.zeros(n, dtype=np.float32)
            self.njmax, self.nconmax = solver_capacity(cfg, self.spheres_per_foot)
            self.solver = newton.solvers.SolverMuJoCo(
                self.model,
                solver="newton",
                integrator=cfg.solver_integrator,
                cone="pyramidal",
                jacobian=cfg.solver_jacobian,
                iterations=cfg.solver_iterations,
                ls_iterations=cfg.solver_ls_iterations,
                tolerance=cfg.solver_tolerance,
                njmax=self.njmax,
                nconmax=self.nconmax,
            )
            if not cfg.solver_warn_iterations:
                quiet_iteration_warnings(self.solver)
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()
            newton.eval_fk(self.model, self.model.joint_q, self.model.joint_qd, self.state_0)
            self.collision = newton.CollisionPipeline(
                self.model, rigid_contact_max=self.solver.get_max_contact_count(), soft_contact_max=0
            )
            self.contacts = self.collision.contacts()
            if cfg.substep_mode == "newton":
                self.sensor = newton.sensors.SensorContact(
                    self.model, sensing_bodies=[f"*/{name}" for name in g1_model.FOOT_BODIES],
                    request_contact_attributes=False,
                )  # fmt: skip
                if self.sensor.total_force.shape[0] != 2 * n:
                    raise RuntimeError(f"contact sensor found {self.sensor.total_force.shape[0]} feet, expected {2 * n}")
                self.observables = self.solver.observables(
                    contacts=self.contacts, kinds=self.sensor.solver_observable_kinds
                )
            else:
                self._setup_mujoco_substeps()
            kp, kd = g1_model.gains_per_joint(cfg.gains)
            limits = self.model.joint_effort_limit.numpy()[6 : 6 + g1_model.NUM_JOINTS].astype(np.float32)
            self.kp = wp.array(kp, dtype=float)
            self.kd = wp.array(kd, dtype=float)
            self.effort_limit = wp.array(limits, dtype=float)
            # PD targets of this control step (stage 0) and of the steps before it (action latency, kernels.pd)
            stages = latency_stages(cfg)
            self.q_des_hist = wp.array(np.tile(g1_model.DEFAULT_POSE, (stages, n, 1)), dtype=float)
            self.q_des = self.q_des_hist[0]
            self.motor = MotorRandomization.neutral(n, g1_model.NUM_JOINTS)  # latency, gain scales, encoder offsets
            self.torque = wp.zeros((n, g1_model.NUM_JOINTS), dtype=float)
            self.torque_mean = wp.zeros((n, g1_model.NUM_JOINTS), dtype=float)  # mean over the control step
            self.gravity = float(-np.asarray(self.model.gravity.numpy()).reshape(-1, 3)[0, 2])  # [m/s^2], 9.81
            self.imu_acc = wp.zeros((n, 3), dtype=float)  # pelvis accelerometer [m/s^2] (specific force, step mean)
            self.base_vel_prev = wp.zeros(n, dtype=wp.vec3)  # world-frame base velocity at the last step's end [m/s]
            self.grf_last = wp.zeros((n, 2), dtype=float)
            self.grf_max = wp.zeros((n, 2), dtype=float)
            self.impact_alpha = wp.full(n, float(cfg.rewards.impact_alpha), dtype=float)  # [1/N^2] per world
            self.impact_reward_gt = wp.zeros(n, dtype=float)  # -alpha (f_L^2 + f_R^2) from grf_max, in the graph
            self.grf_mean = wp.zeros((n, 2), dtype=float)
            self.grf_substeps = self.sole_z_substeps = None
            self.foot_spheres = wp.array(self._foot_sphere_table(), dtype=wp.vec4)
            self.strike_vz = wp.zeros((n, 2), dtype=float)  # vertical velocity of each foot's lowest point [m/s]
            if cfg.record_substeps:
                self.grf_substeps = wp.zeros((n, cfg.decimation, 2), dtype=float)
                self.sole_z_substeps = wp.zeros((n, cfg.decimation, 2), dtype=float)
            self.sole_point = wp.array(np.tile(np.asarray(g1_model.SOLE_CENTER, np.float32), (n, 2, 1)), dtype=wp.vec3)
            self.sole_pos = wp.zeros((n, 2), dtype=wp.vec3)
            self.sole_vel = wp.zeros((n, 2), dtype=wp.vec3)
            self.foot_gravity = wp.zeros((n, 2), dtype=wp.vec3)  # unit gravity in each foot link frame
            self.base_frame = wp.zeros((n, 3, 3), dtype=float)  # pelvis frame: lin vel, ang vel, projected gravity
            self.foot_body_wp = wp.array(np.asarray(self.foot_body, np.int32), dtype=int)
            self.world_mask = wp.zeros(n + 1, dtype=bool)
        self.graph = None
        self._stream = None
        self._pending: dict[int, str] = {}
        worlds = np.arange(n)
        names = cfg.footwear_per_world()
        if self.foot_collision == "spheres":
            self.write_footwear(worlds, names, notify=False)
        elif set(names) != {"barefoot"}:
            raise ValueError("foot_collision: 'menagerie' is barefoot only; use 'spheres' (or 'auto') for footwear")
        if self.foot_collision == "spheres" or set(self.surface) != {"flat"} or cfg.terrain is not None:
            self.write_surfaces(worlds, notify=False)
            self.notify()

    def _foot_sphere_table(self) -> np.ndarray:
        """(N, 2, K, 4) float32: each foot sphere's centre in its foot frame [m] and radius [m], from the model's
        shapes (what the substep recording takes the foot's lowest point from)."""
        xform, scale = self.model.shape_transform.numpy(), self.model.shape_scale.numpy()
        return np.concatenate([xform[self.foot_shapes, :3], scale[self.foot_shapes, :1]], axis=-1).astype(np.float32)

    def _check_foot_shapes(self) -> None:
        body = self.model.shape_body.numpy()[self.foot_shapes]
        want = np.asarray(self.foot_body)[None, :, None] + self.bodies_per_world * np.arange(len(body))[:, None, None]
        if not np.array_equal(body, np.broadcast_to(want, body.shape)):
            raise RuntimeError("foot sphere shapes are not laid out world by world as expected")

    # ------------------------------------------------------------------------------------------------ footwear
    def notify(self) -> None:
        """Push edited shape and body-inertial properties into MuJoCo (every world; unedited ones are unchanged)."""
        with wp.ScopedDevice(self.device):
            self.solver.notify_model_changed(
                newton.ModelFlags.SHAPE_PROPERTIES | newton.ModelFlags.BODY_INERTIAL_PROPERTIES
            )

    def write_footwear(self, worlds, names, *, notify: bool = True) -> None:
        """Put footwear ``names[i]`` on world ``worlds[i]``: foot spheres, foot-link inertial, sole point, sole drop,
        and (sole compliance, mass-dependent solref) that world's contact. Host-side writes, then ``notify``."""
        worlds = np.asarray(worlds, dtype=np.int64).reshape(-1)
        if len(names) != len(worlds):
            raise ValueError(f"write_footwear: {len(names)} names for {len(worlds)} worlds")
        if self.foot_collision == "menagerie":
            bad = sorted(set(names) - {"barefoot"})
            if bad:
                why = "(foot_collision='menagerie'); build it with foot_collision='spheres' for shoes"
                raise ValueError(f"footwear {bad}: this env has the menagerie's 4 barefoot foot spheres {why}")
            return
        cfg, m = self.cfg, self.model
        specs = [footwear_spec(name, cfg.footwear_density, cfg.mjcf) for name in names]
        xform, scale = m.shape_transform.numpy(), m.shape_scale.numpy()
        mass, com, inertia = m.body_mass.numpy(), m.body_com.numpy(), m.body_inertia.numpy()
        inv_mass, inv_inertia = m.body_inv_mass.numpy(), m.body_inv_inertia.numpy()
        sole_point = self.sole_point.numpy()
        for w, spec in zip(worlds, specs):
            shapes = self.foot_shapes[w]  # (2, K)
            xform[shapes, :3] = spec.spheres[..., :3]
            xform[shapes, 3:] = (0.0, 0.0, 0.0, 1.0)
            scale[shapes] = 0.0
            scale[shapes, 0] = spec.spheres[..., 3]
            bodies = np.asarray(self.foot_body) + w * self.bodies_per_world
            mass[bodies], com[bodies], inertia[bodies] = spec.mass, spec.com, spec.inertia
            inv_mass[bodies], inv_inertia[bodies] = 1.0 / spec.mass, np.linalg.inv(spec.inertia)
            sole_point[w] = spec.sole_point
            self.sole_drop[w] = spec.sole_drop
            self.footwear[w] = spec.name
        m.shape_transform.assign(xform)
        m.shape_scale.assign(scale)
        m.body_mass.assign(mass)
        m.body_com.assign(com)
        m.body_inertia.assign(inertia)
        m.body_inv_mass.assign(inv_mass)
        m.body_inv_inertia.assign(inv_inertia)
        self.sole_point.assign(sole_point)
        self.foot_spheres.assign(self._foot_sphere_table())
        self.world_mass = mass.reshape(self.cfg.num_envs, -1).sum(1)
        self.write_surfaces(worlds, notify=False)
        if notify:
            self.notify()

    def request_footwear(self, names) -> None:
        """Queue footwear ``names`` (N,) to be put on each world at its next reset (``apply_pending``)."""
        if len(names) != self.cfg.num_envs:
            raise ValueError(f"request_footwear: expected {self.cfg.num_envs} names, got {len(names)}")
        if self.foot_collision == "menagerie":
            self.write_footwear(np.arange(len(names)), list(names))  # raises unless all barefoot
        for name in set(names):
            footwear_spec(name, self.cfg.footwear_density, self.cfg.mjcf)  # build now: fail early, not at a reset
        self._pending = {w: name for w, name in enumerate(names) if name != self.footwear[w]}

    @property
    def footwear_pending(self) -> bool:
        """Whether some worlds still wait for a footwear switch at their next reset."""
        return bool(self._pending)

    def apply_pending(self, reset_mask: np.ndarray) -> bool:
        """Switch the footwear of the worlds in ``reset_mask`` (N,) bool that have a request; True if any changed."""
        worlds = [w for w in np.flatnonzero(reset_mask) if w in self._pending]
        if not worlds:
            return False
        self.write_footwear(worlds, [self._pending.pop(w) for w in worlds])
        return True

    # ------------------------------------------------------------------------------------------------ surfaces
    def write_surfaces(self, worlds, *, notify: bool = True) -> None:
        """Write each world's surface (``self.surface``; with ``sole_compliance`` in series with its shoe's sole)
        on its foot spheres: friction, raw solref, solimp."""
        cfg, m = self.cfg, self.model
        mu = m.shape_material_mu.numpy()
        solref, mode, solimp = m.mujoco.solref.numpy(), m.mujoco.solref_mode.numpy(), m.mujoco.geom_solimp.numpy()
        for w in np.asarray(worlds, dtype=np.int64).reshape(-1):
            preset = surfaces.get_surface(self.surface[w])
            load = 0.5 * float(self.world_mass[w])
            sole = None
            if cfg.sole_compliance and self.foot_collision == "spheres":
                sole = footwear_spec(self.footwear[w], cfg.footwear_density, cfg.mjcf).sole
            ref = surfaces.contact_solref(preset, load, sole)
            omega = surfaces.natural_frequency(ref)
            if omega * cfg.sim_dt > 1.0:
                raise ValueError(f"surface {preset.name!r} (world {w}): contact frequency {omega:.0f} rad/s is too "
                                 f"stiff for sim_dt={cfg.sim_dt} s (omega * dt must be <= 1)")  # fmt: skip
            shapes = self.foot_shapes[w].reshape(-1)
            mu[shapes] = preset.friction
            solref[shapes] = ref
            mode[shapes] = SOLREF_MODE_RAW
            solimp[shapes] = preset.solimp
        m.shape_material_mu.assign(mu)
        m.mujoco.solref.assign(solref)
        m.mujoco.solref_mode.assign(mode)
        m.mujoco.geom_solimp.assign(solimp)
        if notify:
            self.notify()

    # ------------------------------------------------------------------------------------------------ stepping
    def _setup_mujoco_substeps(self) -> None:
        """``substep_mode="mujoco"``: the flat views of MuJoCo Warp's qpos / qvel / qfrc_applied the PD reads and
        writes, the geom -> foot map of the contact-force kernel, and the substep's per-foot force buffer."""
        solver, n = self.solver, self.cfg.num_envs
        for name in ("mjw_model", "mjw_data", "_update_mjc_data", "_update_newton_state", "_mujoco_warp_step",
                     "_scoped_mujoco_warp_execution", "mjc_body_to_newton"):  # fmt: skip
            if not hasattr(solver, name):  # private SolverMuJoCo members of newton 1.8 (pinned)
                raise RuntimeError(f"substep_mode='mujoco' needs SolverMuJoCo.{name} (newton 1.8); use 'newton'")
        d = solver.mjw_data
        self.mj_nq, self.mj_nv = d.qpos.shape[1], d.qvel.shape[1]
        if (self.mj_nq, self.mj_nv) != (g1_model.COORDS_PER_WORLD, g1_model.DOFS_PER_WORLD):
            raise RuntimeError(f"MuJoCo model has nq={self.mj_nq}, nv={self.mj_nv}; expected the G1's 36, 35")
        self._mj_qpos, self._mj_qvel, self._mj_qfrc = d.qpos.flatten(), d.qvel.flatten(), d.qfrc_applied.flatten()
        geom_foot = foot_geom_map(solver, self.foot_body)
        if not all((geom_foot == foot).any() for foot in (0, 1)):
            raise RuntimeError(f"no MuJoCo collision geom on the foot bodies {g1_model.FOOT_BODIES}")
        self.geom_foot = wp.array(geom_foot, dtype=int)
        self.foot_fz = wp.zeros((n, 2), dtype=float)  # a substep's vertical force per foot [N] (zeroed after read)
        body_to_newton = solver.mjc_body_to_newton.numpy()[0]
        self.mj_foot_body = wp.array([int(np.flatnonzero(body_to_newton == b)[0]) for b in self.foot_body], dtype=int)
        solver.mjw_model.opt.timestep.fill_(self.cfg.sim_dt)

    def _substeps(self) -> None:
        if self.cfg.substep_mode == "mujoco":
            self._substeps_mujoco()
        else:
            self._substeps_newton()
        self.update_frames()
        self._launch_imu(reset_only=False)
        launch_impact_reward(self.grf_max, self.impact_alpha, self.impact_reward_gt)

    def _substeps_mujoco(self) -> None:
        """The control step's substeps on MuJoCo Warp's data: push the Newton state once, then per substep the PD
        on MuJoCo's qpos/qvel into its qfrc_applied, ``mujoco_warp.step`` and the feet's contact forces; pull the
        state back (and forward kinematics) once. ``SolverMuJoCo.step`` does push, pull and FK every substep."""
        cfg, solver = self.cfg, self.solver
        d = solver.mjw_data
        with solver._scoped_mujoco_warp_execution():
            solver._update_mjc_data(d, self.model, self.state_0)
            d.overflow.zero_()
            for k in range(cfg.decimation):
                launch_pd(
                    self._mj_qpos, self._mj_qvel, self.q_des_hist, self.kp, self.kd, self.effort_limit, self._mj_qfrc,
                    self.torque, torque_mean=self.torque_mean, substep=k, substeps=cfg.decimation, motor=self.motor,
                    coords_per_world=self.mj_nq, dofs_per_world=self.mj_nv,
                )  # fmt: skip
                solver._mujoco_warp_step()
                if self._reads_grf(k):
                    launch_foot_contact_force(solver.mjw_model, d, self.geom_foot, self.foot_fz)
                    self._record_substep(k, foot_fz=self.foot_fz)
                    self._accumulate_grf(k, foot_fz=self.foot_fz)
            solver._update_newton_state(self.model, self.state_0, d, state_prev=self.state_0)

    def _substeps_newton(self) -> None:
        cfg = self.cfg
        for k in range(cfg.decimation):
            launch_pd(
                self.state_0.joint_q, self.state_0.joint_qd, self.q_des_hist, self.kp, self.kd, self.effort_limit,
                self.control.joint_f, self.torque, torque_mean=self.torque_mean, substep=k, substeps=cfg.decimation,
                motor=self.motor,
            )  # fmt: skip
            read = self._reads_grf(k)
            self.solver.step(
                self.state_0, self.state_1, self.control, self.contacts, cfg.sim_dt,
                observables=self.observables if read else None,
            )  # fmt: skip
            self.state_0, self.state_1 = self.state_1, self.state_0
            if read:
                self.sensor.update(self.state_0, self.contacts, observables=self.observables)
                self._record_substep(k, total_force=self.sensor.total_force)
                self._accumulate_grf(k, total_force=self.sensor.total_force)

    def _reads_grf(self, k: int) -> bool:
        """Whether substep ``k`` reads the feet's contact forces (every substep, or the last with
        ``grf_every_substep=False``)."""
        return self.cfg.grf_every_substep or k == self.cfg.decimation - 1

    def _record_substep(self, k: int, *, total_force=None, foot_fz=None) -> None:
        """With ``record_substeps``: substep ``k``'s per-foot force (before ``_accumulate_grf`` zeroes ``foot_fz``)
        and the feet's lowest-point heights at its end into slot k of grf_substeps / sole_z_substeps. Newton mode
        reads ``body_q`` (the step pulled it); MuJoCo mode recomputes MuJoCo's body frames from the stepped qpos
        (``mujoco_warp.kinematics``: after a step they still hold the substep's start, and the next step recomputes
        them anyway)."""
        if self.grf_substeps is None:
            return
        launch_record_grf(total_force, foot_fz, k, self.grf_substeps)
        if total_force is None:
            d = self.solver.mjw_data
            mujoco_warp.kinematics(self.solver.mjw_model, d)
            launch_record_sole_z_mujoco(d.xpos, d.xmat, self.mj_foot_body, self.foot_spheres, k, self.sole_z_substeps)
        else:
            launch_record_sole_z_newton(self.state_0.body_q, self.foot_body_wp, self.bodies_per_world,
                                        self.foot_spheres, k, self.sole_z_substeps)  # fmt: skip

    def _accumulate_grf(self, k: int, *, total_force=None, foot_fz=None) -> None:
        """Fold substep ``k``'s per-foot forces (the sensor's ``total_force`` or ``foot_fz``) into grf_last/max/mean:
        over all substeps, or as the only reading of the step with ``grf_every_substep=False``."""
        every = self.cfg.grf_every_substep
        launch_grf_accumulate(total_force, k if every else 0, self.cfg.decimation if every else 1, self.grf_last,
                              self.grf_max, self.grf_mean, foot_fz=foot_fz)  # fmt: skip

    def _launch_imu(self, *, reset_only: bool) -> None:
        s, cfg = self.state_0, self.cfg
        launch_imu(s.joint_q, s.joint_qd, g1_model.COORDS_PER_WORLD, g1_model.DOFS_PER_WORLD,
                   cfg.sim_dt * cfg.decimation, self.gravity, self.world_mask, self.base_vel_prev, self.imu_acc,
                   reset_only=reset_only)  # fmt: skip

    def update_frames(self) -> None:
        """Sole states, foot gravity and the pelvis-frame base vectors from ``state_0`` (in the captured step; call it
        after writing the state outside the step)."""
        s = self.state_0
        launch_sole_state(
            s.body_q, s.body_qd, self.model.body_com, self.foot_body_wp, self.bodies_per_world,
            self.sole_point, self.foot_spheres, self.sole_pos, self.sole_vel, self.foot_gravity, self.strike_vz,
        )  # fmt: skip
        launch_base_frame(s.joint_q, s.joint_qd, g1_model.COORDS_PER_WORLD, g1_model.DOFS_PER_WORLD, self.base_frame)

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

    def step(self, *, eager: bool = False) -> None:
        """Advance one control step (``decimation`` physics steps): the captured graph, or with ``eager`` (or no
        graph) the launches themselves (inside an outer capture: a graph cannot be launched into one)."""
        if self.graph is not None and not eager:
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
            self.update_frames()
            self._launch_imu(reset_only=True)
