"""The reset lift (``G1EnvConfig.reset_ground_clearance``, ``envs.reset_lift``): a noisy reset pose starts with its
lowest foot collision point just above the ground, on a heightfield and on a plane; other worlds are untouched."""

import numpy as np
import pytest
import torch
from conftest import lowest_foot_points
from quietwalk_warp.envs.config import g1_stand
from quietwalk_warp.envs.g1 import G1Env

from quietwalk_warp.robot import DEFAULT_PELVIS_HEIGHT

pytestmark = pytest.mark.slow  # builds G1 envs

NOISE = 0.3  # [rad] far beyond the evaluation's 0.1: some worlds start centimetres into the ground without the lift
CLEARANCE = 0.001
FLOORS = {
    "terrain": {"terrain": "asphalt", "terrain_size": 3.0},
    "plane": {"footwear": ("barefoot", "sneaker", "high_heel"), "reset_height_margin": 0.01},
}


def _pair(overrides):
    """The same noisy resets with the lift on and off (same seed, so the same joint draws)."""
    on, off = (G1Env(g1_stand(num_envs=3, reset_joint_noise=NOISE, reset_ground_clearance=c, **overrides))
               for c in (CLEARANCE, 0.0))  # fmt: skip
    return on, off


@pytest.mark.parametrize("floor", FLOORS)
def test_lift_puts_the_lowest_foot_point_at_the_clearance(floor):
    on, off = _pair(FLOORS[floor])
    on.reset(), off.reset()
    margin = on.cfg.reset_height_margin
    low_off = lowest_foot_points(off) - margin  # the pose as placed without the margin
    assert low_off.min() < -0.005, "the noise must put some foot into the ground for the test to mean anything"
    low_on = lowest_foot_points(on) - margin
    # lifted exactly to the clearance, never lowered: a world whose feet were clear already keeps its height
    np.testing.assert_allclose(low_on, np.maximum(low_off, CLEARANCE), atol=1e-5)
    lifted = low_off < CLEARANCE
    assert np.all(low_on >= -1e-4) and np.all(low_on[lifted] <= CLEARANCE + 1e-3)
    rise = (on.base_pos[:, 2] - off.base_pos[:, 2]).numpy()
    np.testing.assert_allclose(rise, np.maximum(CLEARANCE - low_off, 0.0), atol=1e-5)
    # only the pelvis height differs; the lift-off env spawns where it always did
    assert torch.equal(on.q, off.q) and torch.equal(on.base_quat, off.base_quat)
    assert torch.equal(on.base_pos[:, :2], off.base_pos[:, :2]) and torch.equal(on._joint_qd, off._joint_qd)
    spawn = (DEFAULT_PELVIS_HEIGHT + margin + off.sole_drop)[:, None]
    assert torch.equal(off.base_pos[:, 2:], spawn.expand(3, 1))
    # the sole states were refreshed at the raised pose
    sole_rise = (on.sole_pos[..., 2] - off.sole_pos[..., 2]).numpy()
    np.testing.assert_allclose(sole_rise, np.repeat(rise[:, None], 2, axis=1), atol=1e-5)


def test_worlds_outside_the_mask_keep_every_bit():
    env = G1Env(g1_stand(num_envs=3, reset_joint_noise=NOISE, **FLOORS["terrain"]))
    env.reset()
    zeros = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(3):
        env.step(zeros)
    keep = torch.tensor([False, True, True])
    before = [t.clone() for t in (env._joint_q, env._joint_qd, env.body_poses, env.sole_pos, env.sole_vel,
                                  env.base_lin_vel, env.projected_gravity)]  # fmt: skip
    for _ in range(4):  # several draws for world 0: each lands with its feet at or above the clearance
        env.reset_worlds(~keep)
        after = (env._joint_q, env._joint_qd, env.body_poses, env.sole_pos, env.sole_vel, env.base_lin_vel,
                 env.projected_gravity)  # fmt: skip
        for b, a in zip(before, after):
            assert torch.equal(a[keep], b[keep])
        assert lowest_foot_points(env)[0] >= CLEARANCE - 1e-5
