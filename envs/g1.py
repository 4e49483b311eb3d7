"""The vectorized G1 velocity-tracking environment: N worlds on Newton, an rsl-rl ``VecEnv``.

Per policy step (50 Hz): actions -> PD targets (torch, in place on Warp memory) -> one captured graph of 10 physics
substeps (explicit PD kernel, SolverMuJoCo step, per-foot contact force max/mean/last) -> torch views of the new state
-> rewards, terminations, per-world resets (NaN worlds alone), observations. No host round trip inside a step.
"""

from __future__ import annotations

import contextlib
import math
from typing import Callable

import torch
import warp as wp
from tensordict import TensorDict

from rsl_rl.env import VecEnv

from ..devices import resolve_device
from ..kernels.impact import impact_reward
from . import g1_model
from .config import G1EnvConfig
from .domain_rand import DomainRandomizer
from .gait import FOOT_PHASE_OFFSET, advance_phase, clock_observation
from .rewards import REWARD_TERMS
from .sim import G1Sim
from .step_graph import StepGraph
from .episode_log import EpisodeLog
from .reset_lift import ResetLift
from .views import EnvViews

POSTURE_JOINTS = (12, 13, 14) + tuple(range(15, 29))
"""Joints the joint_deviation term keeps near the default pose: waist, arms."""
HIP_POSTURE_JOINTS = (1, 2, 7, 8)
"""Joints of the (lighter) hip_deviation term: hip roll and yaw, which side-stepping and turning must use."""


class G1Env(EnvViews, EpisodeLog, VecEnv):
    """N G1 worlds tracking velocity commands. See ``G1EnvConfig`` for every knob.

    Torch views (N = num_envs; all on ``self.device``; updated every step):
        q, qd, qdd (N, 29) [rad, rad/s, rad/s^2] joints (qdd by finite differences at the policy rate);
        base_pos (N, 3) [m]; base_quat (N, 4) xyzw; base_lin_vel, base_ang_vel (N, 3) [m/s, rad/s] pelvis frame;
        projected_gravity (N, 3) unit gravity in the pelvis frame; commands (N, 3) (vx, vy [m/s], wz [rad/s]);
        grf, grf_max, grf_mean (N, 2) [N] per-foot vertical GRF (last substep, max and mean over substeps);
        grf_substeps, sole_z_substeps (N, decimation, 2) [N, m] every substep's per-foot vertical GRF and the foot's
        lowest-point height (its lowest sphere bottom) at the substep's end, with ``cfg.record_substeps`` (else None);
        contact (N, 2) bool; sole_pos, sole_vel (N, 2, 3) [m, m/s] world; torque (N, 29) [N m] (last substep),
        torque_mean (N, 29) [N m] mean over the step's substeps; imu_acc (N, 3) [m/s^2] pelvis accelerometer
        (specific force, pelvis frame, mean over the step);
        torque_history (N, H, 29) [N m] the applied PD torques of the same frames (a torque-aware GRF predictor);
        input_history (N, H, 61) [tau, tau_mean, imu_acc] of the same frames (``grf.data.EXTRA_INPUT_FIELDS``);
        proprio_history (N, H, 93) [q, qd, qdd, base_ang_vel, projected_gravity] for the GRF predictor (a fixed
            buffer updated in place every step, oldest frame first).

    Read-only properties (``envs.views.EnvViews``): body_poses (N, B, 7) [m, quat xyzw], body_positions (N, B, 3)
    [m], body_names, foot_body_index, sim_dt [s], world_mass_kg (N,) [kg], touchdown_speed (N, 2) [m/s], sole_drop
    (N,) [m], spawn_origin (N, 2) [m]; ``add_base_velocity(dv)`` pushes. Code outside ``envs/`` reads the env
    through these and the views above, not through ``sim`` or underscored attributes.
    """

    def __init__(self, cfg: G1EnvConfig, *, grf_provider: Callable[[G1Env], torch.Tensor] | None = None):
        cfg.validate()
        cfg.device = resolve_device(cfg.device)
        self.cfg = cfg
        self.num_envs = cfg.num_envs
        self.num_actions = g1_model.NUM_JOINTS
        self.max_episode_length = cfg.max_episode_length
        self.device = torch.device(cfg.device)
        self.dt = cfg.control_dt
        self.grf_provider = grf_provider
        self._stream = None  # Warp's own (blocking) stream: ordered against torch's legacy default stream
        self._capturing = False  # True while StepGraph captures a step (the physics then runs its substeps eagerly)
        if self.device.type == "cuda" and torch.cuda.current_stream(self.device).cuda_stream != 0:
            # torch runs on a side stream: put Warp on it too (a graph cannot be captured on the legacy stream 0)
            self._stream = wp.stream_from_torch(torch.cuda.current_stream(self.device))
        with self._warp_scope():
            self.sim = G1Sim(cfg)
        self._make_views()
        self._make_buffers()
        self._reward_values = (
            torch.compile(self._weighted_terms, dynamic=False) if cfg.compile_rewards else self._weighted_terms
        )
        self._step_fn = torch.compile(self._step_tensors, dynamic=False) if cfg.compile_step else self._step_tensors
        self.reset()
        with self._warp_scope():
            self.sim.capture(self._stream)
        self.reset()
        self._step_graph = StepGraph(self) if cfg.capture_step and self.device.type == "cuda" else None

    # ------------------------------------------------------------------------------------------------ setup
    def _warp_scope(self):
        if self._stream is None or self._capturing:  # (a step capture has set the capture stream already)
            return contextlib.nullcontext()
        return wp.ScopedStream(self._stream)

    def _make_views(self) -> None:
        n, s = self.num_envs, self.sim
        self._joint_q = wp.to_torch(s.state_0.joint_q).view(n, g1_model.COORDS_PER_WORLD)
        self._joint_qd = wp.to_torch(s.state_0.joint_qd).view(n, g1_model.DOFS_PER_WORLD)
        self._body_q = wp.to_torch(s.state_0.body_q).view(n, s.bodies_per_world, 7)
        self._q_des_hist = wp.to_torch(s.q_des_hist)  # (S, N, 29): this step's targets, then the steps before
        self.q_des = self._q_des_hist[0]
        self.torque = wp.to_torch(s.torque)
        self.torque_mean = wp.to_torch(s.torque_mean)
        self.imu_acc = wp.to_torch(s.imu_acc)  # a Warp kernel in the captured step (and at resets) writes it
        self._base_vel_world_prev = wp.to_torch(s.base_vel_prev)
        self.grf = wp.to_torch(s.grf_last)
        self.grf_max = wp.to_torch(s.grf_max)
        self.grf_mean = wp.to_torch(s.grf_mean)
        # (N, decimation, 2) [N, m] each substep's per-foot vertical force and sole height (cfg.record_substeps)
        self.grf_substeps = None if s.grf_substeps is None else wp.to_torch(s.grf_substeps)
        self.sole_z_substeps = None if s.sole_z_substeps is None else wp.to_torch(s.sole_z_substeps)
        self.sole_pos = wp.to_torch(s.sole_pos)
        self.sole_vel = wp.to_torch(s.sole_vel)
        self._strike_vz = wp.to_torch(s.strike_vz)  # (N, 2) [m/s] vertical velocity of each foot's lowest point
        self._world_mask = wp.to_torch(s.world_mask)
        jq, jqd = self._joint_q, self._joint_qd
        self.q, self.qd = jq[:, 7:], jqd[:, 6:]
        self.base_pos, self.base_quat = jq[:, :3], jq[:, 3:7]
        # pelvis-frame vectors and foot gravity: computed by a Warp kernel at the end of the captured step
        self.base_lin_vel, self.base_ang_vel, self.projected_gravity = wp.to_torch(s.base_frame).unbind(1)
        self.foot_gravity = wp.to_torch(s.foot_gravity)  # (N, 2, 3) unit gravity in each foot frame

    def _make_buffers(self) -> None:
        n, d, j, cfg = self.num_envs, self.device, g1_model.NUM_JOINTS, self.cfg
        z = lambda *shape, dtype=torch.float32: torch.zeros(*shape, dtype=dtype, device=d)  # noqa: E731
        self.generator = torch.Generator(device=d)
        self.generator.manual_seed(cfg.seed)
        self.default_q = torch.as_tensor(g1_model.DEFAULT_POSE, device=d)
        kp = wp.to_torch(self.sim.kp)
        limits = wp.to_torch(self.sim.effort_limit)
        self.action_scale = cfg.action_scale * limits / kp
        lower = torch.as_tensor(self.sim.model.joint_limit_lower.numpy()[6 : 6 + j], device=d)
        upper = torch.as_tensor(self.sim.model.joint_limit_upper.numpy()[6 : 6 + j], device=d)
        mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower) * cfg.rewards.soft_joint_limit
        self.soft_q_lower, self.soft_q_upper = mid - half, mid + half
        nz = cfg.noise
        widths = ((g1_model.NUM_JOINTS, nz.joint_pos), (g1_model.NUM_JOINTS, nz.joint_vel), (3, nz.ang_vel), (3, nz.gravity))
        scale = torch.cat([torch.full((k,), float(s), device=d) for k, s in widths])
        # half-widths of [q - q0, qd, base ang vel, projected gravity]: x + (2u - 1) s = x + u (2s) - s
        self._noise_scale = scale if nz.enabled and bool(scale.any()) else None
        self._noise_scale2 = 2.0 * scale
        self.posture_joints = torch.as_tensor(POSTURE_JOINTS, device=d)
        self.hip_posture_joints = torch.as_tensor(HIP_POSTURE_JOINTS, device=d)
        self.actions, self.last_actions = z(n, j), z(n, j)
        self.qdd, self._qd_prev = z(n, j), z(n, j)
        self.commands, self._command_timer = z(n, 3), z(n)
        self.contact = z(n, 2, dtype=torch.bool)
        self.first_contact, self.feet_air_time, self.last_air_time = z(n, 2), z(n, 2), z(n, 2)
        self.landing_force, self._touchdown_speed, self._sole_vz_prev = z(n, 2), z(n, 2), z(n, 2)
        # 1 where a foot touched down this step or the last (the steps rewards.impact_scope="touchdown" prices)
        self.touchdown_window = z(n, 2)
        self.terminated = z(n, dtype=torch.bool)
        self.episode_length_buf = z(n, dtype=torch.long)
        self.gait_phase = z(n)  # (N,) the gait clock's phase in [0, 1) (envs.gait)
        self.impact_alpha = wp.to_torch(self.sim.impact_alpha)  # (N,) [1/N^2], read by the graph (write in place)
        self._impact_reward_gt = wp.to_torch(self.sim.impact_reward_gt)
        self._policy_hist = z(n, cfg.history_length, self._policy_frame_dim())
        self.proprio_history = z(n, cfg.history_length, 3 * j + 6)
        # inputs beyond the paper's, same frames (GRF predictors that read them): [tau, tau_mean, imu_acc] (29 + 29 + 3)
        self.input_history = z(n, cfg.history_length, 2 * j + 3)
        self.torque_history = self.input_history[..., :j]  # a view: the applied PD torques [N m] (last substep)
        self._reward_terms = {k: (REWARD_TERMS[k], w) for k, w in cfg.rewards.weights.items() if w != 0.0}
        self._reward_scale = torch.tensor([w * self.dt for _, w in self._reward_terms.values()], device=d)
        self.episode_sums = z(n, len(self._reward_terms))  # (N, terms): weighted sums over the current episode
        self._make_log()
        self.non_finite_resets = z((), dtype=torch.long)
        self.non_finite_actions = z(n, dtype=torch.long)  # per world: steps whose action held NaN/inf (zeroed)
        # the logged fall and time_out values are shares of the worlds, non_finite a count
        self._termination_log_scale = torch.tensor([1.0 / n, 1.0 / n, 1.0], device=d)
        self.footwear = list(self.sim.footwear)  # per-world names (set_footwear switches them at reset)
        self.surface = list(self.sim.surface)
        self._sole_drop = torch.as_tensor(self.sim.sole_drop, device=d)
        self._spawn_origin = torch.as_tensor(self.sim.spawn_origin, device=d)
        self.domain_rand = DomainRandomizer(self, cfg)
        self._reset_lift = ResetLift(self.sim, cfg, d)
        self._sensed_prev = None  # the previous step's sensed frame (observation latency)
        self._impact_forces_used = None  # (N, 2) [N] the forces the impact term penalised in the last step
        # (N, 2) [N] the true forces they stand for (same scope): the predictor's ``estimates``, the oracle's grf_max
        self._impact_truth_used = None
        # each foot's phase offset (gait clock), made once: no host-to-device copy inside a captured step
        self.gait_phase_offset = torch.tensor(FOOT_PHASE_OFFSET, device=d)
        self._read_state()

    def _policy_frame_dim(self) -> int:
        return 2 * g1_model.NUM_JOINTS + 9 + g1_model.NUM_JOINTS + (2 if self.cfg.gait.enabled else 0)

    # ------------------------------------------------------------------------------------------------ state
    def _read_state(self) -> None:
        """Refresh the derived Warp buffers (sole states, foot gravity, pelvis-frame vectors) after the state was
        written outside the captured step (init, snapshots); the step's graph and ``sim.reset_worlds`` do it
        themselves. The torch views of them were made once (``_make_views``)."""
        with self._warp_scope():
            self.sim.update_frames()

    @property
    def grf_overshoot(self) -> torch.Tensor:
        """(N, 2) [N] each foot's within-step peak above its step mean (``grf_max - grf_mean``, >= 0): the landing
        transient, the truth an overshoot critic stands for (``grf.critic.overshoot_provider``)."""
        return (self.grf_max - self.grf_mean).clamp_min(0.0)

    def impact_forces(self) -> torch.Tensor:
        """Per-foot vertical forces [N] (N, 2) the impact term penalises: the plugged-in GRF predictor's, else the
        ground-truth max over the control step's substeps."""
        return self.grf_provider(self) if self.grf_provider is not None else self.grf_max

    @torch.compiler.disable  # a GRF provider (its own CUDA graph or compile) and the Warp impact kernel
    def impact_reward(self) -> torch.Tensor:
        """-alpha (f_L^2 + f_R^2) (N,): the ground-truth one was computed in the physics graph; with a GRF predictor
        plugged in, the Warp impact kernel runs on its forces."""
        touchdown_only = self.cfg.rewards.impact_scope == "touchdown"
        if self.grf_provider is None and not touchdown_only:
            self._impact_forces_used = self._impact_truth_used = self.grf_max
            return self._impact_reward_gt
        forces = self.impact_forces().to(torch.float32)
        forces = (forces * self.touchdown_window if touchdown_only else forces).contiguous()
        self._impact_forces_used = forces  # logged by _log_contacts: the predictor runs once per step
        # the truth they stand for; a provider that does not say what it estimates (a user's own callable) gets none
        truth_name = "grf_max" if self.grf_provider is None else getattr(self.grf_provider, "estimates", None)
        truth = getattr(self, truth_name) if truth_name is not None else None
        self._impact_truth_used = truth * self.touchdown_window if touchdown_only and truth is not None else truth
        return impact_reward(forces, self.impact_alpha)

    # ------------------------------------------------------------------------------------------------ VecEnv
    def get_observations(self) -> TensorDict:
        """The observations of the last step or reset (groups ``policy`` (N, H*96) and ``privileged`` (N, 9))."""
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if actions.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions: expected shape {(self.num_envs, self.num_actions)}, got {tuple(actions.shape)}")
        outputs = self._step_graph.step(actions) if self._step_graph is not None else None
        if outputs is None:  # eager: the CPU, the warm-up step before a capture, or a step with host work
            outputs = self._step_fn(actions.to(self.device, torch.float32))
        return self._package(*outputs)

    def _step_tensors(self, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """One policy step on the device, no host sync: (policy obs, privileged obs, reward, dones, time_outs, log
        values), new tensors. Every persistent buffer is written in place, so a CUDA graph of this replays it."""
        cfg = self.cfg
        bad_action = ~torch.isfinite(actions).all(1)  # zeroed below, but counted: a policy emitting NaN shows
        self.non_finite_actions += bad_action
        self._log["Metrics/non_finite_actions"].copy_(bad_action.sum())  # worlds this step
        a = torch.nan_to_num(actions, 0.0, 0.0, 0.0).clamp(-cfg.action_clip, cfg.action_clip)
        self.last_actions.copy_(self.actions)
        self.actions.copy_(a)
        base = self.q if cfg.action_mode == "delta" else self.default_q
        for k in range(self._q_des_hist.shape[0] - 1, 0, -1):  # the earlier targets move back one stage (latency)
            self._q_des_hist[k].copy_(self._q_des_hist[k - 1])
        self.q_des.copy_(base + self.action_scale * a)
        self.domain_rand.push(self._joint_qd)
        self._physics_step()
        self.qdd.copy_((self.qd - self._qd_prev) / self.dt)
        self._qd_prev.copy_(self.qd)
        self.episode_length_buf += 1
        advance_phase(self)
        self._update_contacts()

        # NaN / inf anywhere in a world's q make its sum non-finite; in qd they fail the speed check (NaN < x is False)
        finite = torch.isfinite(self._joint_q.sum(1)) & (self._joint_qd.abs().amax(1) < 1e3)
        tilt = torch.acos((-self.projected_gravity[:, 2]).clamp(-1.0, 1.0))
        fell = (self.base_pos[:, 2] < cfg.termination_height) | (tilt > cfg.termination_tilt)
        self.terminated.copy_(fell | ~finite)
        time_out = self.episode_length_buf >= self.max_episode_length
        # the GRF predictor's histories take this step's frame before the rewards: the impact term judges the force
        # of this step (the predictor is trained on windows ending at the labelled step), not the last one's
        self._push_predictor_frames()
        values = self._reward_values()
        values = values.masked_fill(~finite[:, None], 0.0)  # non-finite worlds score 0
        self.episode_sums += values
        reward = values.sum(dim=1)
        dones = self.terminated | time_out
        time_out = time_out & ~self.terminated
        self._log_episodes(dones, fell & finite, time_out, ~finite)
        self._reset_worlds(dones)
        self._resample_commands()
        self._update_histories(predictor=False)  # a reset world's predictor histories were refilled by the reset
        return (*self._observation_tensors(), reward, dones.long(), time_out.float(), self._log_buf.clone())

    def _package(self, policy, privileged, reward, dones, time_outs, log) -> tuple:
        """The rsl-rl step result (obs TensorDict, reward, dones, extras) of ``_step_tensors``' tensors."""
        extras = {"time_outs": time_outs, "log": dict(zip(self._log, log.unbind(0)))}
        return self._wrap_observations(policy, privileged), reward, dones, extras

    def _weighted_terms(self) -> torch.Tensor:
        """(N, terms) every reward term times weight * dt (one tensor; ``cfg.compile_rewards`` compiles this)."""
        return torch.stack([term(self) for term, _ in self._reward_terms.values()], dim=1) * self._reward_scale

    def reset(self) -> tuple[TensorDict, dict]:
        """Reset every world (randomised pose and command under the seed)."""
        self._reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self._resample_commands()
        self._update_histories()
        return self._wrap_observations(*self._observation_tensors()), {}

    def reset_worlds(self, mask: torch.Tensor) -> None:
        """Reset the worlds where ``mask`` (N,) bool is True; the others are untouched."""
        if mask.shape != (self.num_envs,) or mask.dtype != torch.bool:
            raise ValueError(f"mask: expected a bool tensor of shape ({self.num_envs},), got {mask.dtype} {tuple(mask.shape)}")
        self._reset_worlds(mask.to(self.device))

    # ------------------------------------------------------------------------------------------------ internals
    def _rand(self, *shape) -> torch.Tensor:
        return torch.rand(*shape, device=self.device, generator=self.generator)

    def _update_contacts(self) -> None:
        """Contact flags, touchdowns, air times. Persistent buffers are updated in place (valid in and outside
        torch.inference_mode)."""
        contact = self.grf_max > self.cfg.contact_threshold
        first = contact & ~self.contact
        torch.maximum(first.float(), self.first_contact, out=self.touchdown_window)  # this step's or the last's
        self.first_contact.copy_(first.float())
        self.feet_air_time += self.dt
        torch.where(first, self.feet_air_time, self.last_air_time, out=self.last_air_time)
        self.feet_air_time.masked_fill_(contact, 0.0)
        torch.where(first, self.grf_max, self.landing_force, out=self.landing_force)
        # the approach speed: -v_z of the foot's lowest point (the striking point, not the sole centre, which a tilted
        # landing can hold still) at the end of the step before the touchdown (at the end of the touchdown step
        # itself the collision has already stopped the foot)
        torch.neg(self._sole_vz_prev, out=self._touchdown_speed).masked_fill_(~first, 0.0)
        self._sole_vz_prev.copy_(self._strike_vz)
        self.contact.copy_(contact)

    @torch.compiler.disable  # Warp launches (and their stream scope) stay out of torch.compile (cfg.compile_step)
    def _physics_step(self) -> None:
        with self._warp_scope():
            self.sim.step(eager=self._capturing)

    @torch.compiler.disable
    def _sim_reset_worlds(self) -> None:
        with self._warp_scope():
            self.sim.reset_worlds()

    def _reset_worlds(self, mask: torch.Tensor) -> None:
        if self.device.type == "cpu" and not bool(mask.any()):
            return  # free to test on the CPU; on CUDA the masked path runs unconditionally (no host sync)
        n, cfg, m = self.num_envs, self.cfg, mask[:, None]
        if self.sim.footwear_pending:  # a footwear switch waits for these worlds' reset (host sync until done)
            self._switch_footwear(mask)
        q = self.default_q + (2.0 * self._rand(n, g1_model.NUM_JOINTS) - 1.0) * cfg.reset_joint_noise
        yaw = (2.0 * self._rand(n) - 1.0) * math.pi if cfg.reset_yaw else torch.zeros(n, device=self.device)
        root = torch.zeros(n, 7, device=self.device)
        root[:, :2] = self._spawn_origin
        root[:, 2] = g1_model.DEFAULT_PELVIS_HEIGHT + cfg.reset_height_margin + self.sole_drop
        root[:, 5], root[:, 6] = torch.sin(0.5 * yaw), torch.cos(0.5 * yaw)
        new_q = torch.cat([root, q], dim=1)
        torch.where(m, new_q, torch.nan_to_num(self._joint_q), out=self._joint_q)
        torch.nan_to_num(self._joint_qd, out=self._joint_qd).masked_fill_(m, 0.0)
        self._world_mask[:n].copy_(mask)
        self._sim_reset_worlds()  # also refreshes the sole states and pelvis-frame vectors of the reset worlds
        if cfg.reset_ground_clearance > 0:  # no foot sphere may start in the ground (a heightfield throws it off)
            self._reset_lift.raise_pelvis(self._joint_q, self._body_q, mask)
            self._sim_reset_worlds()  # the bodies and soles at the raised pelvis
        zero = lambda t: t.masked_fill_(m if t.dim() > 1 else mask, 0)  # noqa: E731
        for t in (self.actions, self.last_actions, self.qdd, self.feet_air_time, self.last_air_time, self._sole_vz_prev,
                  self.touchdown_window, self.first_contact):
            zero(t)
        torch.where(m, self.qd, self._qd_prev, out=self._qd_prev)
        target = self.q if cfg.action_mode == "delta" else self.default_q
        self._q_des_hist.copy_(torch.where(m[None], target[None], self._q_des_hist))
        self.domain_rand.sample(mask)
        for t in (self.contact, self.episode_length_buf, self.gait_phase, self._command_timer, self.episode_sums):
            zero(t)
        frame, proprio = self._frames()
        self._policy_hist.copy_(
            torch.where(mask[:, None, None], frame[:, None, :].expand_as(self._policy_hist), self._policy_hist)
        )
        if self._sensed_prev is not None:  # a reset world's lagging observation starts from its new state
            k = self._sensed_prev.shape[1]
            torch.where(m, frame[:, :k], self._sensed_prev, out=self._sensed_prev)
        self.proprio_history.copy_(
            torch.where(mask[:, None, None], proprio[:, None, :].expand_as(self.proprio_history), self.proprio_history)
        )
        self.input_history.masked_fill_(mask[:, None, None], 0.0)

    def set_footwear(self, footwear: tuple[str, ...] | dict[str, float], *, immediately: bool = False) -> None:
        """Change the worlds' footwear: a tuple of names cycled over the worlds, or a {name: share} mix
        (``world_assignment.assign_mix``). Each world switches at its next reset (episode boundary), so running
        episodes are not disturbed; with ``immediately`` every world switches now and is reset. A switch rewrites that world's
        foot spheres, foot inertial, sole point and contact in the one model (no rebuild, graph kept). Needs
        ``foot_collision='spheres'`` (or ``'auto'`` with a shod world) unless every name is barefoot.

        Raises:
            ValueError: unknown names (lists the known ones), bad shares, or shoes on a menagerie-foot env.
        """
        from ..assets.footwear import FOOTWEAR_PRESETS
        from .world_assignment import assign_per_world, validate_mix, validate_names

        if isinstance(footwear, dict):
            validate_mix(footwear, "footwear", FOOTWEAR_PRESETS)
        else:
            validate_names(footwear, "footwear", FOOTWEAR_PRESETS)
            footwear = tuple(footwear)
        self.sim.request_footwear(assign_per_world(footwear, self.num_envs))
        if immediately:
            self._reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))

    @torch.compiler.disable  # host sync and model writes
    def _switch_footwear(self, mask: torch.Tensor) -> None:
        mask_host = mask.cpu().numpy()  # waits for the queued steps (host sync; only while a switch is pending)
        with self._warp_scope():  # model writes and solver updates ordered on the env's stream
            changed = self.sim.apply_pending(mask_host)
        if changed:
            self.domain_rand.reapply()  # Newton's notify rewrote MuJoCo's friction and masses
            self.footwear = list(self.sim.footwear)
            self._sole_drop.copy_(torch.as_tensor(self.sim.sole_drop, device=self.device))

    def _resample_commands(self) -> None:
        c, n = self.cfg.commands, self.num_envs
        self._command_timer -= self.dt
        due = self._command_timer <= 0.0
        if self.device.type == "cpu" and not bool(due.any()):
            return  # none due (free to test on the CPU; on CUDA the masked update runs, no host sync)
        ranges = (c.fixed, c.lin_vel_x, c.lin_vel_y, c.ang_vel_z)
        if getattr(self, "_command_ranges_key", None) != ranges:  # host->device only when the ranges change
            self._command_ranges_key = ranges
            self._command_lo = torch.tensor([c.lin_vel_x[0], c.lin_vel_y[0], c.ang_vel_z[0]], device=self.device)
            self._command_hi = torch.tensor([c.lin_vel_x[1], c.lin_vel_y[1], c.ang_vel_z[1]], device=self.device)
            self._command_fixed = None if c.fixed is None else torch.tensor(c.fixed, device=self.device)
        if c.fixed is not None:
            new = self._command_fixed.expand(n, 3)
        else:
            lo, hi = self._command_lo, self._command_hi
            new = lo + (hi - lo) * self._rand(n, 3)
            if c.single_axis_fraction > 0:  # keep one axis (uniform among x, y, yaw) in this share of commands
                axis = torch.floor(3.0 * self._rand(n, 1)).clamp_(max=2)
                keep = torch.arange(3, device=self.device)[None, :] == axis
                new = new.masked_fill((self._rand(n, 1) < c.single_axis_fraction) & ~keep, 0.0)
            new = new.masked_fill(self._rand(n, 1) < c.standing_fraction, 0.0)
        torch.where(due[:, None], new, self.commands, out=self.commands)
        period = c.resample_time[0] + (c.resample_time[1] - c.resample_time[0]) * self._rand(n)
        torch.where(due, period, self._command_timer, out=self._command_timer)

    def _frames(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The newest policy frame (N, 96) and GRF-predictor frame (N, 93)."""
        q_seen = self.q + self.domain_rand.q_offset if self.domain_rand.enabled else self.q  # encoder offsets
        sensed = torch.cat([q_seen - self.default_q, self.qd, self.base_ang_vel, self.projected_gravity], dim=1)
        if self._noise_scale is not None:  # uniform noise, one draw for all channels (few ops: launch-bound on GPUs)
            sensed = torch.addcmul(sensed, self._rand(*sensed.shape), self._noise_scale2) - self._noise_scale
        parts = [sensed, self.commands, self.actions]
        if self.cfg.gait.enabled:
            parts.append(clock_observation(self))
        policy = torch.cat(parts, dim=1)
        proprio = torch.cat([self.q, self.qd, self.qdd, self.base_ang_vel, self.projected_gravity], dim=1)
        return policy, proprio

    def _update_histories(self, predictor: bool = True) -> None:
        """Shift the newest frames into the policy history and, with ``predictor``, the GRF-predictor and input
        histories (in place)."""
        frame, _ = self._frames()
        if self.domain_rand.enabled:  # observation latency: a lagging world sees the last step's sensed part
            k = 2 * g1_model.NUM_JOINTS + 6
            sensed = frame[:, :k]
            prev = sensed if self._sensed_prev is None else self._sensed_prev
            lagged = torch.where(self.domain_rand.obs_latency[:, None] > 0, prev, sensed)
            self._sensed_prev = sensed.clone() if self._sensed_prev is None else self._sensed_prev.copy_(sensed)
            frame = torch.cat([lagged, frame[:, k:]], dim=1)
        self._policy_hist.copy_(torch.cat([self._policy_hist[:, 1:], frame[:, None, :]], dim=1))
        if predictor:
            self._push_predictor_frames()

    def _push_predictor_frames(self) -> None:
        """Shift the newest GRF-predictor frame (N, 93) and input frame (N, 61) into their histories (in place)."""
        proprio = torch.cat([self.q, self.qd, self.qdd, self.base_ang_vel, self.projected_gravity], dim=1)
        self.proprio_history.copy_(torch.cat([self.proprio_history[:, 1:], proprio[:, None, :]], dim=1))
        inputs = torch.cat([self.torque, self.torque_mean, self.imu_acc], dim=1)
        self.input_history.copy_(torch.cat([self.input_history[:, 1:], inputs[:, None, :]], dim=1))

    def _observation_tensors(self) -> tuple[torch.Tensor, torch.Tensor]:
        """New tensors (observations handed out earlier stay as they were): ``policy`` = the flattened history
        (N, H*96); ``privileged`` = base lin vel (3), true per-foot GRF (mean over substeps, 2), contact flags (2),
        sole heights (2)."""
        privileged = torch.cat([self.base_lin_vel, self.grf_mean, self.contact.float(), self.sole_pos[:, :, 2]], dim=1)
        return self._policy_hist.reshape(self.num_envs, -1).clone(), privileged

    def _wrap_observations(self, policy: torch.Tensor, privileged: torch.Tensor) -> TensorDict:
        self._obs = TensorDict({"policy": policy, "privileged": privileged}, batch_size=[self.num_envs],
                               device=self.device)  # fmt: skip
        return self._obs

    # ------------------------------------------------------------------------------------------------ snapshots
    def state_dict(self) -> dict:
        """Everything needed to continue exactly: physics state, MuJoCo warm start, buffers, RNG, observations,
        domain randomization (``envs.snapshot``)."""
        from .snapshot import env_state_dict

        return env_state_dict(self)

    def load_state_dict(self, d: dict) -> None:
        """Continue from ``state_dict()``'s snapshot (same number of worlds; older snapshots load what they hold)."""
        from .snapshot import load_env_state

        load_env_state(self, d)

    def set_reward_weight(self, name: str, weight: float) -> None:
        """Change (or add, or with 0 remove) a reward term's weight at run time (curriculum)."""
        if name not in REWARD_TERMS:
            raise ValueError(f"reward term {name!r} unknown; known: {sorted(REWARD_TERMS)}")
        self.cfg.rewards.weights[name] = float(weight)
        old = dict(zip(self._reward_terms, self.episode_sums.unbind(1)))
        if weight == 0.0:
            self._reward_terms.pop(name, None)
        else:
            self._reward_terms[name] = (REWARD_TERMS[name], float(weight))
        self._make_log()  # (a captured step graph sees the changed weights and is captured again)
        self._reward_scale = torch.tensor([w * self.dt for _, w in self._reward_terms.values()], device=self.device)
        zeros = torch.zeros(self.num_envs, device=self.device)
        self.episode_sums = torch.stack([old.get(k, zeros) for k in self._reward_terms], dim=1)

    # ------------------------------------------------------------------------------------------------ misc
    def close(self) -> None:
        self.sim = None
