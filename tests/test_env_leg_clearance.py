"""The foot-to-other-shank clearance (envs.leg_clearance): the capsule distance against a NumPy reference, the
capsule constants against the MJCF's knee-link mesh, the reward term's margin, and the standing env's feet."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from quietwalk_warp import robot
from quietwalk_warp.envs import leg_clearance as lc
from quietwalk_warp.envs.rewards import REWARD_TERMS

IDENTITY = [0.0, 0.0, 0.0, 1.0]  # xyzw


def _reference(foot_pose, spheres, knee_pose, ankle_pos, radius, offset):
    """NumPy, world by world and sphere by sphere: sphere centres by scipy's rotation, the closest point of the
    shifted knee-ankle segment by projection."""
    n = foot_pose.shape[0]
    out = np.zeros((n, 2))
    for w in range(n):
        for f in range(2):
            o = 1 - f
            shift = Rotation.from_quat(knee_pose[w, o, 3:]).apply(offset)
            a, b = knee_pose[w, o, :3] + shift, ankle_pos[w, o] + shift
            best = np.inf
            for c, r in zip(spheres[w, f, :, :3], spheres[w, f, :, 3]):
                p = foot_pose[w, f, :3] + Rotation.from_quat(foot_pose[w, f, 3:]).apply(c)
                t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
                best = min(best, np.linalg.norm(p - (a + t * (b - a))) - radius - r)
            out[w, f] = best
    return out


def _scene(right_foot_xyz, knee_quat=IDENTITY):
    """One world: the left shank vertical from (0, 0, 0.3) to (0, 0, 0); the right foot (one 5 mm sphere at its
    origin) at ``right_foot_xyz``; the left foot and the right shank far away."""
    foot = torch.tensor([[[5.0, 5.0, 0.0, *IDENTITY], [*right_foot_xyz, *IDENTITY]]], dtype=torch.float64)
    spheres = torch.tensor([[[[0.0, 0.0, 0.0, 0.005]], [[0.0, 0.0, 0.0, 0.005]]]], dtype=torch.float64)
    knee = torch.tensor([[[0.0, 0.0, 0.3, *knee_quat], [9.0, 9.0, 0.3, *IDENTITY]]], dtype=torch.float64)
    ankle = torch.tensor([[[0.0, 0.0, 0.0], [9.0, 9.0, 0.0]]], dtype=torch.float64)
    return foot, spheres, knee, ankle


@pytest.mark.parametrize("xyz, want", [
    ((0.015, 0.0, 0.1), -0.010),          # inside: centre 15 mm from the axis, 20 + 5 mm radii
    ((0.025, 0.0, 0.1), 0.0),             # touching the side
    ((0.0, 0.0, -0.025), 0.0),            # touching the ankle-end cap
    ((0.0, 0.3, 0.1), 0.275),             # far
    ((0.03, 0.04, -0.03), 0.0583095 - 0.025),  # beyond the ankle end: to the ankle point, |(3, 4, 3)| cm - radii
])  # fmt: skip
def test_distance_on_hand_placed_spheres(xyz, want):
    foot, spheres, knee, ankle = _scene(xyz)
    d = lc.foot_shank_distance(foot, spheres, knee, ankle, radius=0.02, offset=(0.0, 0.0, 0.0))
    ref = _reference(*(t.numpy() for t in (foot, spheres, knee, ankle)), 0.02, (0.0, 0.0, 0.0))
    assert d.shape == (1, 2) and float(d[0, 1]) == pytest.approx(want, abs=1e-7)
    assert d.numpy() == pytest.approx(ref, abs=1e-9)


def test_offset_is_in_the_knee_frame():
    """A 10 mm forward offset of a knee yawed by 90 degrees moves the axis along world +y."""
    yaw90 = Rotation.from_euler("z", 90, degrees=True).as_quat().tolist()
    foot, spheres, knee, ankle = _scene((0.0, 0.035, 0.1), knee_quat=yaw90)
    d = lc.foot_shank_distance(foot, spheres, knee, ankle, radius=0.02, offset=(0.01, 0.0, 0.0))
    assert float(d[0, 1]) == pytest.approx(0.0, abs=1e-9)


def test_distance_matches_reference_on_random_poses():
    gen = np.random.default_rng(0)
    n, k = 6, 8
    q = lambda *s: Rotation.random(int(np.prod(s)), random_state=gen).as_quat().reshape(*s, 4)  # noqa: E731
    foot = np.concatenate([gen.normal(0, 0.1, (n, 2, 3)), q(n, 2)], -1)
    knee = np.concatenate([gen.normal(0, 0.1, (n, 2, 3)) + [0, 0, 0.3], q(n, 2)], -1)
    ankle = gen.normal(0, 0.1, (n, 2, 3))
    spheres = np.concatenate([gen.normal(0, 0.05, (n, 2, k, 3)), gen.uniform(0.003, 0.02, (n, 2, k, 1))], -1)
    args = [torch.as_tensor(a) for a in (foot, spheres, knee, ankle)]
    d = lc.foot_shank_distance(*args)
    ref = _reference(foot, spheres, knee, ankle, robot.SHANK_CAPSULE_RADIUS, robot.SHANK_CAPSULE_OFFSET)
    assert d.numpy() == pytest.approx(ref, abs=1e-9)
    assert (ref < 0).any() and (ref > 0).any()  # both sides of contact are exercised
    f32 = lc.foot_shank_distance(*(a.float() for a in args))
    assert f32.dtype == torch.float32 and f32.numpy() == pytest.approx(ref, abs=1e-5)


def test_capsule_constants_are_the_mesh_fit(g1_mjcf):
    """robot.SHANK_CAPSULE_* are shank_capsule_fit's measurement of the MJCF's knee-link mesh, rounded to 1 mm."""
    fit = lc.shank_capsule_fit(str(g1_mjcf))
    assert fit["n_vertices"] > 500
    assert robot.SHANK_CAPSULE_OFFSET == pytest.approx((fit["offset_x"], 0.0, 0.0), abs=5e-4)
    assert robot.SHANK_CAPSULE_RADIUS == pytest.approx(fit["radius"], abs=5e-4)
    assert fit["outside_max"] < 0.011 and fit["whole_mesh_axis_distance_max"] < 0.06  # the documented fit quality


def test_leg_clearance_term_penalises_below_the_margin_only():
    term = REWARD_TERMS["leg_clearance"]
    env = lambda d: SimpleNamespace(leg_clearance=torch.tensor(d), cfg=SimpleNamespace(  # noqa: E731
        rewards=SimpleNamespace(leg_clearance_margin=0.02)))
    assert term(env([[0.05, 0.021], [0.2, 0.02]])).tolist() == [0.0, 0.0]
    r = term(env([[0.01, 0.05], [0.0, -0.004], [-0.004, -0.004]]))
    assert r.tolist() == pytest.approx([0.01**2, 0.02**2 + 0.024**2, 2 * 0.024**2])
    assert bool(torch.all(r[1:] > r[:-1]))  # the deeper, the more


def test_standing_feet_are_well_clear_of_the_other_shank(stand_env):
    """At the default standing pose each foot is ~20 cm from the other shank; the env's view equals the NumPy
    reference on its body poses and foot spheres, and the term (weight 0 by default) is not computed."""
    env = stand_env
    env.reset()
    d = env.leg_clearance
    assert d.shape == (env.num_envs, 2) and bool((d > 0.05).all()), d
    names = env.body_names
    idx = lambda group: [names.index(b) for b in group]  # noqa: E731
    poses = env.body_poses.cpu().double().numpy()
    ref = _reference(poses[:, idx(robot.FOOT_BODIES)], env.foot_spheres.cpu().double().numpy(),
                     poses[:, idx(robot.SHANK_BODIES)], poses[:, idx(robot.ANKLE_PITCH_BODIES), :3],
                     robot.SHANK_CAPSULE_RADIUS, robot.SHANK_CAPSULE_OFFSET)  # fmt: skip
    assert d.cpu().double().numpy() == pytest.approx(ref, abs=1e-5)
    assert env.cfg.rewards.weights.get("leg_clearance", 0.0) == 0.0 and "leg_clearance" not in env._reward_terms


def test_the_term_enters_the_reward_when_weighted(stand_env):
    """With a weight (and, standing, a margin beyond the feet's ~20 cm) the term is summed into the episode like any
    other: weight * dt * term per step."""
    env = stand_env
    env.reset()
    margin = env.cfg.rewards.leg_clearance_margin
    try:
        env.cfg.rewards.leg_clearance_margin = 0.3
        env.set_reward_weight("leg_clearance", -100.0)
        env.step(torch.zeros(env.num_envs, env.num_actions))
        col = list(env._reward_terms).index("leg_clearance")
        want = -100.0 * env.dt * REWARD_TERMS["leg_clearance"](env)
        assert bool((want < 0).all()) and env.episode_sums[:, col].tolist() == pytest.approx(want.tolist(), rel=1e-5)
    finally:
        env.set_reward_weight("leg_clearance", 0.0)
        env.cfg.rewards.leg_clearance_margin = margin
        env.reset()
