"""Footwear per world in the vectorized G1 env: standing loads, leg-length compensation, mixes, switching, errors."""

import numpy as np
import pytest
import torch

from quietwalk_warp.assets.footwear import NUM_SPHERES, build_footwear
from quietwalk_warp.envs import surfaces
from quietwalk_warp.envs.config import G1EnvConfig, g1_stand
from quietwalk_warp.envs.world_assignment import assign_mix
from quietwalk_warp.envs.g1 import G1Env
from quietwalk_warp.robot import DEFAULT_PELVIS_HEIGHT
from conftest import lowest_foot_points

pytestmark = pytest.mark.slow  # builds G1 envs

G = 9.81
FOOTWEAR = ("barefoot", "skate_shoe", "sneaker", "high_heel")
MENAGERIE_ROBOT_MASS = 33.341  # [kg] menagerie G1, barefoot


def stand(env, steps=100, settle=50):
    """Zero actions (offset mode: hold the default pose); returns mean sum-GRF and pelvis height after ``settle``."""
    zeros = torch.zeros(env.num_envs, env.num_actions)
    sums, heights = [], []
    for i in range(steps):
        _, _, dones, _ = env.step(zeros)
        assert not dones.any(), f"a world fell at step {i}"
        if i >= settle:
            sums.append(env.grf_mean.sum(1).clone())
            heights.append(env.base_pos[:, 2].clone())
    return torch.stack(sums).mean(0), torch.stack(heights).mean(0)


@pytest.fixture(scope="module")
def shod_env():
    return G1Env(g1_stand(num_envs=4, footwear=FOOTWEAR))


def test_four_footwear_stand_with_their_weight_and_compensated_height(shod_env):
    env = shod_env
    assert env.sim.foot_collision == "spheres" and env.sim.spheres_per_foot == NUM_SPHERES
    assert env.footwear == list(FOOTWEAR)
    # the model carries each world's merged foot+shoe links (unified density, paper)
    mass = env.sim.model.body_mass.numpy().reshape(4, -1).sum(1)
    for w, name in enumerate(FOOTWEAR):
        links = sum(build_footwear(name, side).mass for side in ("left", "right"))
        assert mass[w] == pytest.approx(MENAGERIE_ROBOT_MASS - 2 * 0.608 + links, abs=2e-3)
    # MuJoCo got the per-world sphere radii and foot masses
    mj = env.sim.solver.mjw_model
    radii = mj.geom_size.numpy()[:, 1:, 0].reshape(4, 2, NUM_SPHERES)
    for w, name in enumerate(FOOTWEAR):
        np.testing.assert_allclose(radii[w, 0], build_footwear(name, "left").collision_spheres[:, 3], atol=1e-7)
    np.testing.assert_allclose(mj.body_mass.numpy().sum(1), mass, rtol=1e-6)
    sole_drop = np.array([build_footwear(n, "left").sole_drop for n in FOOTWEAR])
    np.testing.assert_allclose(env.sole_drop.numpy(), sole_drop, atol=1e-7)

    env.reset()
    # the default pose puts every foot ~2 mm into the plane: the reset lift raises each world until its lowest foot
    # point is at the clearance, by the same height for every footwear (leg-length compensation)
    lift = env.base_pos[:, 2].numpy() - (DEFAULT_PELVIS_HEIGHT + sole_drop)
    np.testing.assert_allclose(lowest_foot_points(env), env.cfg.reset_ground_clearance, atol=1e-6)
    assert np.all((lift > 0) & (lift < env.cfg.reset_ground_clearance + 0.003)) and np.ptp(lift) < 2e-4, lift
    grf, height = stand(env)
    ratio = grf / (torch.as_tensor(mass) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio
    # leg-length compensation: pelvis height over barefoot = sole_drop (no floating, no penetration)
    rise = (height - height[0]).numpy()
    np.testing.assert_allclose(rise, sole_drop, atol=2e-3)
    assert env.contact.all()


def test_mix_proportions_are_respected():
    names = assign_mix({"barefoot": 0.5, "sneaker": 0.3, "high_heel": 0.2}, 10)
    assert [names.count(n) for n in ("barefoot", "sneaker", "high_heel")] == [5, 3, 2]
    # largest remainder: 7 * (0.5, 0.3, 0.2) = (3.5, 2.1, 1.4) -> (4, 2, 1)
    names = assign_mix({"barefoot": 0.5, "sneaker": 0.3, "high_heel": 0.2}, 7)
    assert [names.count(n) for n in ("barefoot", "sneaker", "high_heel")] == [4, 2, 1]
    # interleaved: every half of the batch holds about the proportions
    names = assign_mix({"barefoot": 1, "skate_shoe": 1, "sneaker": 1, "high_heel": 1}, 8)
    assert sorted(names[:4]) == sorted(FOOTWEAR) and sorted(names[4:]) == sorted(FOOTWEAR)
    assert assign_mix({"barefoot": 0.0, "sneaker": 2.0}, 3) == ["sneaker"] * 3
    cfg = G1EnvConfig(num_envs=6, footwear_mix={"barefoot": 2.0, "high_heel": 1.0}).validate()
    assert sorted(cfg.footwear_per_world()) == ["barefoot"] * 4 + ["high_heel"] * 2


def test_set_footwear_switches_a_world_at_its_reset():
    env = G1Env(g1_stand(num_envs=2, foot_collision="spheres"))
    zeros = torch.zeros(2, 29)
    for _ in range(5):
        env.step(zeros)
    barefoot_mass = env.sim.world_mass.copy()
    env.set_footwear(("high_heel",))
    assert env.footwear == ["barefoot", "barefoot"] and env.sim.footwear_pending  # waits for the resets
    env.reset_worlds(torch.tensor([True, False]))
    assert env.footwear == ["high_heel", "barefoot"]
    heel = sum(build_footwear("high_heel", side).mass for side in ("left", "right"))
    assert env.sim.world_mass[0] == pytest.approx(barefoot_mass[0] - 2 * 0.608 + heel, abs=2e-3)
    assert env.sim.world_mass[1] == barefoot_mass[1]
    grf, height = stand(env, steps=60, settle=40)
    ratio = grf / (torch.as_tensor(env.sim.world_mass) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio
    assert float(height[0] - height[1]) == pytest.approx(0.075, abs=2e-3)
    env.reset_worlds(torch.tensor([False, True]))
    assert env.footwear == ["high_heel", "high_heel"] and not env.sim.footwear_pending
    # a mix, applied now
    env.set_footwear({"sneaker": 1.0, "skate_shoe": 1.0}, immediately=True)
    assert sorted(env.footwear) == ["skate_shoe", "sneaker"]
    np.testing.assert_allclose(sorted(env.sole_drop.tolist()), [0.010, 0.024], atol=1e-7)


def test_sole_compliance_softens_the_contact():
    env = G1Env(g1_stand(num_envs=2, footwear=("sneaker",), surface=("concrete", "flat"), sole_compliance=True))
    load = 0.5 * env.sim.world_mass[0]
    k_sole, c_sole = surfaces.SURFACES["concrete"].spring(load)
    from quietwalk_warp.envs.sim import footwear_spec

    sole = footwear_spec("sneaker").sole
    k, c = surfaces.series_spring(k_sole, c_sole, *sole, load)
    assert k < min(k_sole, sole[0])  # springs in series are softer than either
    solref = env.sim.solver.mjw_model.geom_solref.numpy()[:, 1]
    np.testing.assert_allclose(solref[0], surfaces.contact_solref(surfaces.SURFACES["concrete"], load, sole), rtol=1e-5)
    assert -solref[0, 0] == pytest.approx(k / load, rel=1e-5)
    # on the (time-constant) flat floor the sole alone sets the contact
    assert -solref[1, 0] == pytest.approx(sole[0] / (0.5 * env.sim.world_mass[1]), rel=1e-5)
    grf, _ = stand(env, steps=60, settle=40)
    assert torch.all((grf / (torch.as_tensor(env.sim.world_mass) * G) - 1).abs() < 0.03)


def test_barefoot_default_keeps_the_menagerie_feet():
    env = G1Env(g1_stand(num_envs=1))
    s = env.sim
    assert (s.foot_collision, s.spheres_per_foot, s.njmax, s.nconmax) == ("menagerie", 4, 80, 24)
    assert env.footwear == ["barefoot"] and env.surface == ["flat"] and env.sole_drop.tolist() == [0.0]
    # nothing was rewritten: the imported (MJCF-default) solref mode and MuJoCo's default contact
    assert not np.any(s.model.mujoco.solref_mode.numpy()[s.foot_shapes.reshape(-1)] == 1)
    np.testing.assert_allclose(s.solver.mjw_model.geom_solref.numpy()[0, 1:], [[0.02, 1.0]] * 8)
    with pytest.raises(ValueError, match="foot_collision=.spheres. for shoes"):
        env.set_footwear(("sneaker",))
    env.set_footwear(("barefoot",))  # fine


@pytest.mark.parametrize(
    "overrides,match",
    [
        ({"footwear": ("flipflop",)}, r"footwear: unknown names \['flipflop'\]; known: \['barefoot'"),
        ({"footwear_mix": {"sneaker": 1.0, "clog": 1.0}}, r"footwear_mix: unknown names \['clog'\]"),
        ({"footwear_mix": {"sneaker": -1.0}}, r"footwear_mix\['sneaker'\]"),
        ({"footwear_mix": {"sneaker": 0.0}}, "footwear_mix: shares must not all be 0"),
        ({"footwear": "sneaker"}, "footwear: expected a non-empty tuple"),
        ({"footwear_density": "heavy"}, "footwear_density"),
        ({"foot_collision": "boxes"}, "foot_collision"),
        ({"foot_collision": "menagerie", "footwear": ("sneaker",)}, "foot_collision: 'menagerie'"),
        ({"sole_compliance": 1}, "sole_compliance"),
        ({"njmax": 0}, "njmax"),
    ],
)
def test_bad_footwear_config_names_the_field(overrides, match):
    with pytest.raises(ValueError, match=match):
        G1EnvConfig(**overrides).validate()


def test_bad_set_footwear_arguments(shod_env):
    with pytest.raises(ValueError, match=r"unknown names \['boot'\]; known"):
        shod_env.set_footwear(("sneaker", "boot"))
    with pytest.raises(ValueError, match="share"):
        shod_env.set_footwear({"sneaker": float("nan")})
    assert not shod_env.sim.footwear_pending
