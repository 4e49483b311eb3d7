"""Configuration of the vectorized G1 environment: typed dataclasses, validated eagerly, built by named factories.

Every field documents its unit. ``validate()`` raises ``ValueError`` naming the offending field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from .world_assignment import assign_per_world, validate_mix, validate_names

ACTION_MODES = ("delta", "offset")
FOOT_COLLISIONS = ("auto", "menagerie", "spheres")
SOLVER_INTEGRATORS = ("implicitfast", "euler")
SOLVER_JACOBIANS = ("auto", "dense", "sparse")
SUBSTEP_MODES = ("mujoco", "newton")
"""How a physics substep drives the solver (``G1EnvConfig.substep_mode``)."""


@dataclass
class CommandConfig:
    """Velocity commands, resampled during an episode."""

    lin_vel_x: tuple[float, float] = (-0.8, 1.5)  # [m/s] forward
    lin_vel_y: tuple[float, float] = (-0.5, 0.5)  # [m/s] lateral
    ang_vel_z: tuple[float, float] = (-1.0, 1.0)  # [rad/s] yaw rate
    resample_time: tuple[float, float] = (4.0, 8.0)  # [s] time between resamples (uniform)
    standing_fraction: float = 0.1  # share of commands that are exactly zero
    # share of the other commands that keep one axis only (pure forward/backward, sideways or turning, each a third):
    # without them a policy meets side-stepping and turning in place only as rare corners of the uniform box.
    # 0.2 in D1's iterations 1,202-2,087 (side steps learnt; turning in place not: 6 % of commands were pure turns)
    single_axis_fraction: float = 0.3
    fixed: tuple[float, float, float] | None = None  # (vx, vy, wz): every world gets this command (evaluation)


@dataclass
class RewardConfig:
    """Reward-term weights (per second: the env multiplies each term by weight * dt, as mjlab does).

    A term with weight 0 is not computed. ``impact_alpha`` is the per-world alpha of the QuietWalk impact term
    r_impact = -alpha (f_L^2 + f_R^2) [1/N^2 per second]; 0 for the baseline policy (D1).
    """

    weights: dict[str, float] = field(
        default_factory=lambda: {
            "track_lin_vel_xy": 2.0,
            "track_ang_vel_z": 2.0,  # mjlab G1: 2.0 (1.0 in the first D1 pieces: it did not learn to turn)
            "upright": 1.0,
            "lin_vel_z": -2.0,
            "ang_vel_xy": -0.05,
            "joint_deviation": -0.5,  # waist and arms
            # hip roll/yaw (Isaac Lab G1: -0.1); -0.5 within joint_deviation in D1's first 1,200 iterations
            "hip_deviation": -0.1,
            "energy": -2e-4,
            "action_rate": -0.01,
            "joint_acc": -1e-7,
            "joint_limits": -5.0,
            # the gait clock's terms (unitree_rl_gym G1/H1: contact schedule, swing height, 0.8 s period). The
            # touchdown-paid air-time bonus and the speed-weighted clearance of swing feet are off: both are escaped
            # by feet that never leave the ground (a shuffle pays neither)
            "gait_contact": 1.0,
            "swing_height": -200.0,  # (0.08 m)^2 * 200 = 1.28 per second for a foot that drags through its swing
            "stand_still": -1.0,
            "foot_slip": -0.25,
            "feet_orientation": -1.0,
            # foot spheres against the other leg's shank capsule (off in D1/D2; e.g. -2000: 0.8 per second for a
            # foot touching the other shank, with the 2 cm margin)
            "leg_clearance": 0.0,
            "alive": 2.0,
            "termination": -100.0,
            "impact": 1.0,
        }
    )
    # [m/s] and [rad/s]: std of the exp tracking kernels. 0.5 (mjlab / Isaac Lab G1) for D1's first 1,202 iterations,
    # which then stayed ~0.2 m/s under forward commands (1.02 at 1.2 m/s); 0.35 from there on (1.14 at iteration 2,087).
    # The gait-clock D1 preset (rl.config.preset_g1_flat) is back at 0.5: 0.35 left it no gradient to start walking
    tracking_sigma: float = 0.35
    upright_sigma: float = 0.3  # projected-gravity xy norm scale
    air_time_target: float = 0.4  # [s] swing time the air-time term rewards beyond
    foot_clearance_target: float = 0.1  # [m] swing sole height the foot_clearance term asks for
    impact_alpha: float = 0.0  # [1/N^2 per s]
    # which steps the impact term prices: "all" (the paper's r_impact, every step: priced by step forces it is mostly a
    # stance-load term) or "touchdown" (per foot, only its touchdown step and the step after, where a landing's
    # collision falls; a variant, reported as one)
    impact_scope: str = "all"
    soft_joint_limit: float = 0.9  # fraction of the joint range outside which joint_limits penalises
    leg_clearance_margin: float = 0.02  # [m] foot-to-other-shank distance below which leg_clearance penalises


@dataclass
class NoiseConfig:
    """Uniform observation noise half-widths (0 disables a channel)."""

    enabled: bool = True
    joint_pos: float = 0.01  # [rad]
    joint_vel: float = 1.5  # [rad/s]
    ang_vel: float = 0.2  # [rad/s]
    gravity: float = 0.05  # [-]


@dataclass
class GaitConfig:
    """A periodic gait clock (unitree_rl_gym G1/H1): the phase phi in [0, 1) advances by dt / period every step;
    the left foot's schedule is phi, the right foot's phi + 0.5; a foot is scheduled in stance while its phase is
    below ``stance_fraction``. sin/cos(2 pi phi) enter every policy frame. Under a (near) zero command both feet are
    scheduled in stance (stand still, no stepping in place)."""

    enabled: bool = True
    period: float = 0.8  # [s] one stride (unitree_rl_gym G1: 0.8 s; 1.25 touchdowns per foot per second)
    stance_fraction: float = 0.55  # [-] share of the period a foot is scheduled on the ground (double support 10 %)
    swing_height: float = 0.08  # [m] peak sole clearance of the swing reference h(s) = height * sin(pi s)
    stand_command: float = 0.1  # command norm [m/s or rad/s] below which the schedule is "both feet down"
    period_fast: float = 0.0  # [s] the stride at planar command speeds >= speeds[1] (0: ``period`` at every speed)
    speeds: tuple[float, float] = (1.0, 1.5)  # [m/s] ``period`` up to the first, ``period_fast`` from the second,
    # linear between: a longer step alone cannot reach 1.5 m/s at a 0.8 s stride (0.6 m steps for the G1's legs)


@dataclass
class DomainRandConfig:
    """Domain randomization and latency, per world, resampled at each reset (pushes on a per-world timer). All on the
    device inside the step (no host round trip); ``enabled=False`` turns every knob off at once. A range (lo, hi) is
    sampled uniformly; (0, 0) (or (1, 1) for a scale) turns that knob off."""

    enabled: bool = False
    action_latency_substeps: tuple[int, int] = (0, 20)  # physics substeps (2 ms each) from policy output to the PD
    obs_latency_steps: tuple[int, int] = (0, 1)  # control steps (20 ms each) the policy's newest frame lags
    friction_scale: tuple[float, float] = (0.5, 1.5)  # x the floor preset's foot friction (0.6-1.0): mu 0.3-1.5
    added_mass: tuple[float, float] = (-2.0, 5.0)  # [kg] on the pelvis (torso payload)
    com_shift: float = 0.025  # [m] half-width of the pelvis COM offset, each axis
    kp_scale: tuple[float, float] = (0.8, 1.2)  # motor strength: x Kp
    kd_scale: tuple[float, float] = (0.8, 1.2)  # x Kd
    effort_scale: tuple[float, float] = (0.9, 1.1)  # x effort limit
    joint_offset: float = 0.02  # [rad] half-width of the encoder calibration error (the PD and the policy see q + e)
    push_interval: tuple[float, float] = (3.0, 6.0)  # [s] between velocity kicks of a world
    push_velocity: float = 0.5  # [m/s] max horizontal speed change of a kick (0: no pushes)

    def validate(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"domain_rand.enabled: expected a bool, got {self.enabled!r}")
        for name in ("action_latency_substeps", "obs_latency_steps"):
            lo, hi = _pair(getattr(self, name), f"domain_rand.{name}")
            if lo < 0 or lo != int(lo) or hi != int(hi):
                raise ValueError(f"domain_rand.{name}: expected (low, high) ints >= 0, got {getattr(self, name)!r}")
        if self.obs_latency_steps[1] > 1:
            raise ValueError(f"domain_rand.obs_latency_steps: at most 1 control step, got {self.obs_latency_steps!r}")
        for name in ("friction_scale", "kp_scale", "kd_scale", "effort_scale"):
            lo, _ = _pair(getattr(self, name), f"domain_rand.{name}")
            if lo <= 0:
                raise ValueError(f"domain_rand.{name}: scales must be > 0, got {getattr(self, name)!r}")
        _pair(self.added_mass, "domain_rand.added_mass")
        lo, _ = _pair(self.push_interval, "domain_rand.push_interval")
        if lo <= 0:
            raise ValueError(f"domain_rand.push_interval: must be > 0, got {self.push_interval!r}")
        for name in ("com_shift", "joint_offset", "push_velocity"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"domain_rand.{name}: expected a finite number >= 0, got {v!r}")


@dataclass
class G1EnvConfig:
    """The G1 velocity-tracking environment (paper: 500 Hz physics, 50 Hz policy, 6-frame history, Delta-q actions).

    Terrains: ``terrain`` is one name or a tuple of names cycled over the worlds (world i on ``terrain[i % len]``).
    Each distinct name is one tile of one shared heightfield (``envs.surfaces.terrain_grid``), ``terrain_size`` long
    along x (the walking direction) and ``terrain_width`` wide along y (None: square), tile k centred at
    (0, k * terrain_width), every tile at the finest ``cell`` of the named presets; a world spawns at its tile's
    centre + (``terrain_spawn_x``, 0) (``G1Env.spawn_origin``), where its tile is at z = 0, with its terrain's contact
    preset. Memory: Newton meshes the field at ``finalize``, about 0.5 GB of host memory per 1e6 cells, cells =
    tiles x (terrain_size / cell) x (terrain_width / cell): one 10 m gravel square (1 cm) = 1 M cells; the five
    terrains as 10 m squares at 1 cm = 5 M cells (2.5 GB), as the terrain protocol's 12 m x 3 m strips 1.8 M (0.9 GB).
    """

    num_envs: int = 4
    device: str = "cpu"
    seed: int = 0
    mjcf: str | None = None  # G1 MJCF path; None: $QUIETWALK_G1_MJCF or the data wheel's menagerie g1.xml
    sim_dt: float = 0.002  # [s] physics step (500 Hz)
    decimation: int = 10  # physics steps per policy step (policy at 50 Hz)
    episode_length_s: float = 20.0  # [s]
    history_length: int = 6  # control frames of proprioception in the policy observation
    action_mode: str = "delta"  # "delta": q_des = q_cur + scale*clip(a) (paper); "offset": q_des = q0 + scale*clip(a)
    action_scale: float = 1.0  # per-joint scale = action_scale * effort_limit / Kp [rad per unit action]: 0.29 rad hip, 0.46 knee, 0.25 ankle
    action_clip: float = 5.0  # actions clipped to [-clip, clip] before scaling
    gains: str = "quietwalk"  # PD gain preset (envs.g1_model.GAIN_PRESETS)
    footwear: tuple[str, ...] = ("barefoot",)  # per-world footwear names (assets.footwear presets), cycled
    footwear_mix: dict[str, float] | None = None  # {name: share}: worlds split in proportion (overrides footwear)
    footwear_density: str = "unified"  # foot+shoe mass model: "unified" (paper) or "per_material" (assets.footwear)
    foot_collision: str = "auto"  # "menagerie" (4 spheres, barefoot only), "spheres" (8 per foot, any footwear), "auto"
    sole_compliance: bool = False  # shoe sole spring in series with the floor (beyond the paper; off by default)
    surface: tuple[str, ...] = ("flat",)  # per-world surface presets (envs.surfaces.SURFACES), cycled over the worlds
    # rough terrain(s) replacing the ground plane (envs.surfaces.TERRAINS): a name for every world, or names cycled
    terrain: str | tuple[str, ...] | None = None
    terrain_size: float = 10.0  # [m] each terrain tile's length along x, the walk (~0.5 GB per 1e6 cells: docstring)
    terrain_width: float | None = None  # [m] each terrain tile's width along y; None: terrain_size (square tiles)
    terrain_spawn_x: float = 0.0  # [m] spawn x from a tile's centre (its spawn disc, SPAWN_RADIUS, inside the tile)
    reset_joint_noise: float = 0.1  # [rad] uniform half-width around the default pose at reset
    # [m] at reset each world's pelvis rises until its lowest foot collision point is this far above the ground
    # (never lowered; 0: off): a noisy reset pose can put a foot's lowest point ~2 cm into the ground (0.1 rad), which
    # a plane pushes out gently but a heightfield's prism contacts can throw the robot off (envs.reset_lift)
    reset_ground_clearance: float = 0.001
    reset_height_margin: float = 0.0  # [m] extra pelvis height at reset, on top of the ground-clearance lift
    reset_yaw: bool = True  # random initial heading
    termination_height: float = 0.45  # [m] pelvis below this ends the episode (fall)
    termination_tilt: float = 1.22  # [rad] pelvis tilt beyond this ends the episode (70 deg)
    contact_threshold: float = 1.0  # [N] per-foot vertical force above which the foot counts as in contact
    grf_every_substep: bool = True  # read contact forces every substep (max/mean over substeps; brief contacts)
    # keep each substep's per-foot vertical force and sole height, (N, decimation, 2) (the noise measure's 500 Hz
    # touchdown windows, acoustics.windows); opt-in: a few small launches per substep
    record_substeps: bool = False
    use_graph: bool = True  # capture the physics substeps in a graph (CUDA graph, or Warp's CPU graph)
    # CUDA: capture the whole env step (physics, rewards, terminations, resets, observations) in one CUDA graph,
    # replayed per step: no Python dispatch of the torch side's ~250 small ops; their kernels remain (`bench env`'s
    # env_torch_side_ms; measurements in docs/bench/)
    capture_step: bool = True
    compile_rewards: bool = False  # torch.compile the reward terms (fused kernels; the first step compiles, ~10 s)
    # torch.compile the whole torch side of the step (rewards, terminations, resets, commands, observations; the Warp
    # physics, reset kernels and a GRF provider stay eager, as graph breaks): fewer, fused kernels for the step graph
    # (opt-in: it roughly halves the torch side on a GPU but is slower on the CPU, where its CPU-only host-sync
    # shortcuts break the graphs; docs/bench/h100_substep_modes_compile_2026-12-13.json)
    compile_step: bool = False
    solver_iterations: int = 10
    solver_ls_iterations: int = 20
    solver_tolerance: float | None = None  # Newton-solver early-exit tolerance; None: MuJoCo's default (1e-8)
    solver_integrator: str = "implicitfast"  # MuJoCo integrator: "implicitfast" (joint damping implicit) or "euler"
    solver_warn_iterations: bool = False  # let mujoco_warp print each "iterations limit reached" (routine in RL)
    # how a physics substep drives the solver: "mujoco" (mujoco_warp's data stepped directly: the Newton state pushed
    # into it once per control step and pulled back, with forward kinematics, once at its end; PD torques and the
    # feet's contact forces read and written in MuJoCo's arrays) or "newton" (SolverMuJoCo.step every substep: push,
    # step, pull + FK, contact conversion and the contact sensor each time). Same physics (tested equal)
    substep_mode: str = "mujoco"
    # constraint Jacobian layout: "auto" (mujoco_warp picks sparse above 32 DOF, so sparse for the G1's 35), "dense",
    # "sparse"
    solver_jacobian: str = "auto"
    njmax: int | None = None  # constraint rows per world; None: sized for the foot spheres (80 for the menagerie's)
    nconmax: int | None = None  # contacts per world; None: sized for the foot spheres (24 for the menagerie's)
    commands: CommandConfig = field(default_factory=CommandConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    domain_rand: DomainRandConfig = field(default_factory=DomainRandConfig)

    @property
    def control_dt(self) -> float:
        """[s] policy period."""
        return self.sim_dt * self.decimation

    @property
    def max_episode_length(self) -> int:
        """Policy steps per episode."""
        return int(math.ceil(self.episode_length_s / self.control_dt))

    def validate(self) -> G1EnvConfig:
        """Check every field; raise ValueError naming the first bad one. Returns self."""
        _positive_int(self.num_envs, "num_envs")
        _positive_int(self.decimation, "decimation")
        _positive_int(self.history_length, "history_length")
        _positive_int(self.solver_iterations, "solver_iterations")
        _positive_int(self.solver_ls_iterations, "solver_ls_iterations")
        if self.solver_tolerance is not None and not (
            isinstance(self.solver_tolerance, (int, float)) and 0 < self.solver_tolerance < 1
        ):
            raise ValueError(f"solver_tolerance: expected a number in (0, 1) or None, got {self.solver_tolerance!r}")
        for name, options in (("solver_integrator", SOLVER_INTEGRATORS), ("solver_jacobian", SOLVER_JACOBIANS),
                              ("substep_mode", SUBSTEP_MODES)):
            if getattr(self, name) not in options:
                raise ValueError(f"{name}: expected one of {options}, got {getattr(self, name)!r}")
        for name in ("njmax", "nconmax"):
            if getattr(self, name) is not None:
                _positive_int(getattr(self, name), name)
        if not isinstance(self.seed, int):
            raise ValueError(f"seed: expected an int, got {self.seed!r}")
        for name in ("sim_dt", "episode_length_s", "action_scale", "action_clip", "termination_height",
                     "termination_tilt", "contact_threshold"):  # fmt: skip
            _positive_float(getattr(self, name), name)
        if self.sim_dt > 0.01:
            raise ValueError(f"sim_dt: {self.sim_dt} s is too coarse for stable G1 contact (use <= 0.01)")
        if self.decimation % 2 and self.use_graph:
            raise ValueError("decimation: must be even when use_graph=True (state buffers swap each substep)")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode: expected one of {ACTION_MODES}, got {self.action_mode!r}")
        from .g1_model import GAIN_PRESETS

        if self.gains not in GAIN_PRESETS:
            raise ValueError(f"gains: unknown preset {self.gains!r}; known: {sorted(GAIN_PRESETS)}")
        if self.reset_joint_noise < 0:
            raise ValueError(f"reset_joint_noise: must be >= 0, got {self.reset_joint_noise}")
        if not (math.isfinite(self.reset_height_margin) and 0.0 <= self.reset_height_margin <= 0.2):
            raise ValueError(f"reset_height_margin: must lie in [0, 0.2] m, got {self.reset_height_margin}")
        v = self.reset_ground_clearance
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0.0 <= v <= 0.05):
            raise ValueError(f"reset_ground_clearance: must lie in [0, 0.05] m, got {v!r}")
        self._validate_footwear_and_surfaces()
        c = self.commands
        for name in ("lin_vel_x", "lin_vel_y", "ang_vel_z", "resample_time"):
            lo, hi = _pair(getattr(c, name), f"commands.{name}")
            if name == "resample_time" and lo <= 0:
                raise ValueError(f"commands.resample_time: must be > 0, got {(lo, hi)}")
        for name in ("standing_fraction", "single_axis_fraction"):
            if not 0.0 <= getattr(c, name) <= 1.0:
                raise ValueError(f"commands.{name}: must lie in [0, 1], got {getattr(c, name)}")
        if c.fixed is not None and (len(c.fixed) != 3 or not all(math.isfinite(v) for v in c.fixed)):
            raise ValueError(f"commands.fixed: expected (vx, vy, wz) finite, got {c.fixed!r}")
        r = self.rewards
        from .rewards import REWARD_TERMS

        unknown = set(r.weights) - set(REWARD_TERMS)
        if unknown:
            raise ValueError(f"rewards.weights: unknown terms {sorted(unknown)}; known: {sorted(REWARD_TERMS)}")
        for k, v in r.weights.items():
            if not math.isfinite(v):
                raise ValueError(f"rewards.weights[{k!r}]: must be finite, got {v}")
        for name in ("tracking_sigma", "upright_sigma", "air_time_target", "foot_clearance_target"):
            _positive_float(getattr(r, name), f"rewards.{name}")
        margin = r.leg_clearance_margin
        if not (isinstance(margin, (int, float)) and 0.0 <= margin < math.inf):
            raise ValueError(f"rewards.leg_clearance_margin: expected a finite number >= 0 [m], got {margin!r}")
        if r.impact_alpha < 0 or not math.isfinite(r.impact_alpha):
            raise ValueError(f"rewards.impact_alpha: must be finite and >= 0, got {r.impact_alpha}")
        if r.impact_scope not in ("all", "touchdown"):
            raise ValueError(f"rewards.impact_scope: expected 'all' or 'touchdown', got {r.impact_scope!r}")
        n = self.noise
        for name in ("joint_pos", "joint_vel", "ang_vel", "gravity"):
            if getattr(n, name) < 0:
                raise ValueError(f"noise.{name}: must be >= 0, got {getattr(n, name)}")
        g = self.gait
        if not isinstance(g.enabled, bool):
            raise ValueError(f"gait.enabled: expected a bool, got {g.enabled!r}")
        for name in ("period", "swing_height", "stand_command"):
            _positive_float(getattr(g, name), f"gait.{name}")
        if not 0.0 < g.stance_fraction < 1.0:
            raise ValueError(f"gait.stance_fraction: must lie in (0, 1), got {g.stance_fraction}")
        if not (isinstance(g.period_fast, (int, float)) and math.isfinite(g.period_fast) and g.period_fast >= 0):
            raise ValueError(f"gait.period_fast: expected a finite number >= 0 (0: off), got {g.period_fast!r}")
        lo, hi = _pair(g.speeds, "gait.speeds")
        if g.period_fast > 0 and not 0 <= lo < hi:
            raise ValueError(f"gait.speeds: expected (low, high) with 0 <= low < high [m/s], got {g.speeds!r}")
        self.domain_rand.validate()
        return self

    def _validate_footwear_and_surfaces(self) -> None:
        from ..assets.footwear import DENSITY_MODES, FOOTWEAR_PRESETS
        from .surfaces import SURFACES, TERRAINS, check_strip

        validate_names(self.footwear, "footwear", FOOTWEAR_PRESETS)
        if self.footwear_mix is not None:
            validate_mix(self.footwear_mix, "footwear_mix", FOOTWEAR_PRESETS)
        if self.footwear_density not in DENSITY_MODES:
            raise ValueError(f"footwear_density: expected one of {DENSITY_MODES}, got {self.footwear_density!r}")
        if self.foot_collision not in FOOT_COLLISIONS:
            raise ValueError(f"foot_collision: expected one of {FOOT_COLLISIONS}, got {self.foot_collision!r}")
        if self.foot_collision == "menagerie" and set(self.footwear_per_world()) != {"barefoot"}:
            raise ValueError("foot_collision: 'menagerie' (the 4 menagerie foot spheres) is barefoot only; "
                             "use 'spheres' or 'auto' for footwear")  # fmt: skip
        for name in ("sole_compliance", "capture_step", "use_graph", "compile_rewards", "compile_step",
                     "record_substeps"):  # fmt: skip
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected a bool, got {getattr(self, name)!r}")
        if self.record_substeps and not self.grf_every_substep:
            raise ValueError("record_substeps: needs grf_every_substep=True (the forces of every substep)")
        validate_names(self.surface, "surface", SURFACES)
        if isinstance(self.terrain, str):
            if self.terrain not in TERRAINS:
                raise ValueError(f"terrain: unknown terrain {self.terrain!r}; known: {sorted(TERRAINS)}")
        elif isinstance(self.terrain, (tuple, list)):
            validate_names(self.terrain, "terrain", TERRAINS)
        elif self.terrain is not None:
            raise ValueError(f"terrain: expected a name, a non-empty tuple of names or None, got {self.terrain!r}")
        if self.terrain is not None and tuple(self.surface) != ("flat",):
            presets = sorted({TERRAINS[t].surface for t in self.terrain_tiles()})
            raise ValueError(f"surface: leave it at ('flat',) with a terrain (terrain {self.terrain!r} sets the "
                             f"contact preset(s) {presets}); got {self.surface!r}")  # fmt: skip
        check_strip(self.terrain_size, self.terrain_width, self.terrain_spawn_x)

    def footwear_per_world(self) -> list[str]:
        """Footwear name of each world: ``footwear_mix`` split in proportion (``world_assignment.assign_mix``), else
        ``footwear`` cycled."""
        spec = self.footwear_mix if self.footwear_mix is not None else self.footwear
        return assign_per_world(spec, self.num_envs)

    def surface_per_world(self) -> list[str]:
        """Surface preset of each world: its terrain's contact preset, else ``surface`` cycled over the worlds."""
        if self.terrain is not None:
            from .surfaces import TERRAINS

            return [TERRAINS[t].surface for t in self.terrain_per_world()]
        return assign_per_world(self.surface, self.num_envs)

    def terrain_tiles(self) -> tuple[str, ...]:
        """The heightfield's tiles: ``terrain``'s distinct names in first-appearance order (() without a terrain)."""
        from .surfaces import tile_names

        return () if self.terrain is None else tile_names(self.terrain)

    def terrain_per_world(self) -> list[str] | None:
        """Terrain name of each world (``terrain`` cycled over the worlds), or None without a terrain."""
        if self.terrain is None:
            return None
        names = (self.terrain,) if isinstance(self.terrain, str) else tuple(self.terrain)
        return assign_per_world(names, self.num_envs)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> G1EnvConfig:
        """Inverse of to_dict (nested dataclasses rebuilt, tuples restored); unknown keys raise ValueError."""
        d = dict(d)
        sub = {"commands": CommandConfig, "rewards": RewardConfig, "noise": NoiseConfig, "gait": GaitConfig,
               "domain_rand": DomainRandConfig}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"env config: unknown fields {sorted(unknown)}")
        for k, typ in sub.items():
            if k in d and isinstance(d[k], dict):
                d[k] = _dataclass_from_dict(typ, d[k], k)
        for k in ("footwear", "surface", "terrain"):
            if k in d and isinstance(d[k], list):
                d[k] = tuple(d[k])
        return cls(**d)


def _dataclass_from_dict(typ, d: dict, prefix: str):
    known = {f.name for f in dataclasses.fields(typ)}
    unknown = set(d) - known
    if unknown:
        raise ValueError(f"{prefix}: unknown fields {sorted(unknown)}")
    d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return typ(**d)


def _positive_int(v, name: str) -> None:
    if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
        raise ValueError(f"{name}: expected a positive int, got {v!r}")


def _positive_float(v, name: str) -> None:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: expected a positive finite number, got {v!r}")


def _pair(v, name: str) -> tuple[float, float]:
    if not isinstance(v, (tuple, list)) or len(v) != 2 or not all(math.isfinite(x) for x in v) or v[0] > v[1]:
        raise ValueError(f"{name}: expected (low, high) with low <= high, got {v!r}")
    return float(v[0]), float(v[1])


# ----------------------------------------------------------------------------------------------- task factories
def g1_flat(num_envs: int = 4096, device: str = "cuda:0", **overrides) -> G1EnvConfig:
    """Flat ground, barefoot: the D1 baseline task."""
    return dataclasses.replace(G1EnvConfig(num_envs=num_envs, device=device), **overrides)


def g1_stand(num_envs: int = 4, device: str = "cpu", **overrides) -> G1EnvConfig:
    """Zero commands, no observation noise, offset actions: a zero action holds the default pose (tests, demo)."""
    cfg = G1EnvConfig(num_envs=num_envs, device=device, action_mode="offset", reset_joint_noise=0.0, reset_yaw=False)
    cfg.commands.fixed = (0.0, 0.0, 0.0)
    cfg.noise.enabled = False
    return dataclasses.replace(cfg, **overrides)


TASKS = {"g1-flat": g1_flat, "g1-stand": g1_stand}
