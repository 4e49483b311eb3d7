"""Reward terms: small pure functions ``term(env) -> Tensor[num_envs]`` (mjlab style), weighted by the env.

Each term reads only the env's torch views (zero-copy over Warp buffers). The env sums ``weight * term * dt`` over
terms with non-zero weight and logs per-term episode sums under ``Episode_Reward/<term>``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import torch

from . import gait

if TYPE_CHECKING:  # pragma: no cover
    from .g1 import G1Env


def track_lin_vel_xy(env: G1Env) -> torch.Tensor:
    """exp(-|v_cmd,xy - v_xy|^2 / sigma^2), base frame; in [0, 1]."""
    err = torch.sum(torch.square(env.commands[:, :2] - env.base_lin_vel[:, :2]), dim=1)
    return torch.exp(-err / env.cfg.rewards.tracking_sigma**2)


def track_ang_vel_z(env: G1Env) -> torch.Tensor:
    """exp(-(w_cmd - w_z)^2 / sigma^2); in [0, 1]."""
    err = torch.square(env.commands[:, 2] - env.base_ang_vel[:, 2])
    return torch.exp(-err / env.cfg.rewards.tracking_sigma**2)


def upright(env: G1Env) -> torch.Tensor:
    """exp(-|g_xy|^2 / sigma^2) with g the projected gravity (pelvis frame); 1 when level."""
    return torch.exp(-torch.sum(torch.square(env.projected_gravity[:, :2]), dim=1) / env.cfg.rewards.upright_sigma**2)


def lin_vel_z(env: G1Env) -> torch.Tensor:
    """Vertical base velocity squared [m^2/s^2]."""
    return torch.square(env.base_lin_vel[:, 2])


def ang_vel_xy(env: G1Env) -> torch.Tensor:
    """Roll/pitch rate squared [rad^2/s^2]."""
    return torch.sum(torch.square(env.base_ang_vel[:, :2]), dim=1)


def joint_deviation(env: G1Env) -> torch.Tensor:
    """Sum |q - q0| over the waist and arm joints [rad]."""
    return torch.sum(torch.abs(env.q[:, env.posture_joints] - env.default_q[env.posture_joints]), dim=1)


def hip_deviation(env: G1Env) -> torch.Tensor:
    """Sum |q - q0| over hip roll and yaw [rad] (weighted lighter: side steps and turns need them)."""
    return torch.sum(torch.abs(env.q[:, env.hip_posture_joints] - env.default_q[env.hip_posture_joints]), dim=1)


def energy(env: G1Env) -> torch.Tensor:
    """Mechanical power sum |tau * qd| [W]."""
    return torch.sum(torch.abs(env.torque * env.qd), dim=1)


def action_rate(env: G1Env) -> torch.Tensor:
    """|a_t - a_{t-1}|^2."""
    return torch.sum(torch.square(env.actions - env.last_actions), dim=1)


def joint_acc(env: G1Env) -> torch.Tensor:
    """|qdd|^2 [rad^2/s^4] (finite differences at 50 Hz)."""
    return torch.sum(torch.square(env.qdd), dim=1)


def joint_limits(env: G1Env) -> torch.Tensor:
    """Distance beyond the soft joint limits [rad], summed over joints."""
    below = (env.soft_q_lower - env.q).clamp(min=0.0)
    above = (env.q - env.soft_q_upper).clamp(min=0.0)
    return torch.sum(below + above, dim=1)


def feet_air_time(env: G1Env) -> torch.Tensor:
    """Sum over touchdowns of (air time - target) [s]; zero when the command is (near) zero."""
    r = torch.sum((env.last_air_time - env.cfg.rewards.air_time_target) * env.first_contact, dim=1)
    moving = torch.linalg.norm(env.commands, dim=1) > 0.1
    return r * moving


def foot_slip(env: G1Env) -> torch.Tensor:
    """Horizontal sole speed squared while in contact [m^2/s^2]."""
    v2 = torch.sum(torch.square(env.sole_vel[:, :, :2]), dim=2)
    return torch.sum(v2 * env.contact, dim=1)


def foot_clearance(env: G1Env) -> torch.Tensor:
    """Swing feet off the target clearance: sum over feet not in contact of (sole height - target)^2 weighted by
    tanh(2 |v_xy|) (a foot moving forward should be lifted) [m^2] (mjlab's G1 velocity term; against shuffling)."""
    speed = torch.linalg.norm(env.sole_vel[:, :, :2], dim=2)
    err = torch.square(env.sole_pos[:, :, 2] - env.cfg.rewards.foot_clearance_target) * torch.tanh(2.0 * speed)
    return torch.sum(err * (~env.contact), dim=1)


def gait_contact(env: G1Env) -> torch.Tensor:
    """Feet whose contact matches the gait clock's schedule (stance on the ground, swing in the air), in {0, 1, 2}
    (unitree_rl_gym's G1 ``contact`` term). Unlike an air-time bonus paid at touchdown, it cannot be escaped by
    never lifting a foot: a dragged foot misses every scheduled swing."""
    return torch.sum((env.contact == gait.stance_scheduled(env)).float(), dim=1)


def swing_height(env: G1Env) -> torch.Tensor:
    """Sum over scheduled-swing feet of (sole height - h(s))^2 [m^2], h the clock's swing reference (peak
    ``gait.swing_height`` mid-swing): asks for clearance whether or not the foot touches, so a foot that slides
    through its swing pays as much as one held low."""
    err = torch.square(env.sole_pos[:, :, 2] - gait.swing_height_reference(env))
    return torch.sum(err * ~gait.stance_scheduled(env), dim=1)


def stand_still(env: G1Env) -> torch.Tensor:
    """Sum |q - q0| over the leg joints [rad] while the command is (near) zero: no stepping in place."""
    dev = torch.sum(torch.abs(env.q[:, :12] - env.default_q[:12]), dim=1)
    return dev * gait.standing(env)


def contact_velocity(env: G1Env) -> torch.Tensor:
    """Sum over the feet touching down this step of their vertical sole speed squared [m^2/s^2]: the legged-robot
    "soft landing" penalty on contact velocity (Sony's Aibo, Disney's Olaf), the kinematic stand-in for a force
    critic (the contact-velocity control of QuietWalk's D2)."""
    return torch.sum(torch.square(env.touchdown_speed), dim=1)


def leg_clearance(env: G1Env) -> torch.Tensor:
    """Sum over feet of max(0, margin - d)^2 [m^2], d [m] the foot's signed distance to the other leg's shank
    (``env.leg_clearance``: foot spheres against a capsule fitted to the knee-link mesh, < 0 inside it), margin
    ``rewards.leg_clearance_margin`` [m]: 0 while both feet keep the margin, (margin + depth)^2 for a foot in the other
    shank. The env collides no leg meshes, so without it a swing foot may pass through the stance shank (the
    shipped D1's medial toe does, in MuJoCo C with the MJCF's meshes)."""
    short = (env.cfg.rewards.leg_clearance_margin - env.leg_clearance).clamp(min=0.0)
    return torch.sum(torch.square(short), dim=1)


def feet_orientation(env: G1Env) -> torch.Tensor:
    """Sole tilt: |g_xy|^2 of gravity seen in each foot frame, summed over feet."""
    return torch.sum(torch.square(env.foot_gravity[:, :, :2]), dim=(1, 2))


def alive(env: G1Env) -> torch.Tensor:
    """1 while the episode goes on: a positive baseline, so that ending an episode early never pays."""
    return (~env.terminated).float()


def termination(env: G1Env) -> torch.Tensor:
    """1 where the episode ended by a fall (not by timeout)."""
    return env.terminated.float()


def impact(env: G1Env) -> torch.Tensor:
    """QuietWalk r_impact / weight = -alpha (f_L^2 + f_R^2) with per-world alpha [1/N^2] and the impact forces
    [N] from ``env.impact_forces()`` (ground truth by default, or a plugged-in GRF predictor)."""
    return env.impact_reward()


REWARD_TERMS: dict[str, Callable] = {
    f.__name__: f
    for f in (
        track_lin_vel_xy, track_ang_vel_z, upright, lin_vel_z, ang_vel_xy, joint_deviation, hip_deviation, energy,
        action_rate, joint_acc, joint_limits, feet_air_time, foot_slip, foot_clearance, gait_contact, swing_height,
        stand_still, contact_velocity, leg_clearance, feet_orientation, alive, termination, impact,
    )
}  # fmt: skip
