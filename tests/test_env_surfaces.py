"""Surfaces (contact presets per world) and rough terrains (heightfields) of the vectorized G1 env."""

import json
import math

import numpy as np
import pytest
import torch

from quietwalk_warp.envs import surfaces
from quietwalk_warp.envs.config import G1EnvConfig, g1_stand
from quietwalk_warp.envs.g1 import G1Env

pytestmark = pytest.mark.slow  # builds G1 envs

G = 9.81
FLOORS = ("flat", "concrete", "wood", "yoga_mat", "carpet")


def _standing_grf_sums(env, steps: int = 60, settle: int = 40) -> torch.Tensor:
    """Zero action for ``steps`` control steps (none may end an episode); Σ per-foot mean GRF [N] of each step after
    the first ``settle``, (steps - settle, N)."""
    zeros = torch.zeros(env.num_envs, 29)
    sums = []
    for i in range(steps):
        _, _, dones, _ = env.step(zeros)
        assert not dones.any()
        if i >= settle:
            sums.append(env.grf_mean.sum(1))
    return torch.stack(sums)


@pytest.fixture(scope="module")
def floor_env():
    return G1Env(g1_stand(num_envs=len(FLOORS), surface=FLOORS, foot_collision="spheres"))


def test_presets_reach_mujoco_per_world_and_win_the_mix(floor_env):
    env = floor_env
    assert env.surface == list(FLOORS)
    mj = env.sim.solver.mjw_model
    k = env.sim.spheres_per_foot
    for w, name in enumerate(FLOORS):
        p = surfaces.SURFACES[name]
        ref = surfaces.contact_solref(p, 0.5 * env.sim.world_mass[w])
        feet = slice(1, 1 + 2 * k)  # geom 0 is the ground plane
        np.testing.assert_allclose(mj.geom_friction.numpy()[w, feet, 0], p.friction, rtol=1e-6)
        np.testing.assert_allclose(mj.geom_solref.numpy()[w, feet], np.tile(ref, (2 * k, 1)), rtol=1e-5)
        np.testing.assert_allclose(mj.geom_solimp.numpy()[w, feet], np.tile(p.solimp, (2 * k, 1)), rtol=1e-6)
    # the shared ground keeps MuJoCo's defaults; the contacts MuJoCo builds carry the feet's values
    np.testing.assert_allclose(mj.geom_solref.numpy()[:, 0], [[0.02, 1.0]] * len(FLOORS))
    env.reset()
    env.step(torch.zeros(env.num_envs, 29))
    d = env.sim.solver.mjw_data
    nc = int(d.nacon.numpy()[0])
    world = d.contact.worldid.numpy()[:nc]
    assert np.bincount(world, minlength=len(FLOORS)).tolist() == [2 * k] * len(FLOORS)  # no foot-foot pairs
    for w, name in enumerate(FLOORS):
        ref = surfaces.contact_solref(surfaces.SURFACES[name], 0.5 * env.sim.world_mass[w])
        np.testing.assert_allclose(d.contact.solref.numpy()[:nc][world == w], np.tile(ref, (2 * k, 1)), rtol=1e-5)
        np.testing.assert_allclose(d.contact.friction.numpy()[:nc][world == w, 0], surfaces.SURFACES[name].friction)


def test_stiffer_floors_stand_and_give_higher_impact_peaks(floor_env):
    env = floor_env
    n = env.num_envs
    mg = torch.as_tensor(env.sim.world_mass) * G
    zeros = torch.zeros(n, 29)
    env.reset()
    grf = _standing_grf_sums(env)
    assert torch.all((grf.mean(0) / mg - 1).abs() < 0.03)
    assert torch.all(grf.std(0) / mg < 0.01), "no contact chatter while standing"
    # drop from 2 cm above the standing height: the impact peak follows the presets' stiffness order
    env.reset()
    env._joint_q[:, 2] += 0.02
    env._world_mask[:n] = True
    env.sim.reset_worlds()
    peak = torch.zeros(n)
    for _ in range(25):
        env.step(zeros)
        peak = torch.maximum(peak, env.grf_max.sum(1))
    peak = dict(zip(FLOORS, (peak / mg).tolist()))
    stiffness = {name: surfaces.SURFACES[name].stiffness or 0.0 for name in FLOORS}  # flat: softest (omega 50/s)
    by_stiffness = sorted(FLOORS, key=stiffness.get)
    assert sorted(FLOORS, key=peak.get) == by_stiffness, peak
    assert peak["concrete"] > 1.3 * peak["carpet"]


def test_contact_math():
    load = 17.0
    concrete = surfaces.SURFACES["concrete"]
    k, c = concrete.spring(load)
    assert c == pytest.approx(2 * 0.7 * math.sqrt(k * load))
    ref = surfaces.contact_solref(concrete, load)
    assert ref == pytest.approx((-k / load, -c / load))
    assert surfaces.natural_frequency(ref) == pytest.approx(math.sqrt(k / load))
    assert surfaces.natural_frequency((0.02, 1.0)) == pytest.approx(50.0)
    # series springs: softer than either; equal springs halve
    k2, _ = surfaces.series_spring(1e6, 100.0, 1e6, 100.0, load)
    assert k2 == pytest.approx(5e5, rel=1e-3)
    # a weakly damped sole is lifted to the damping floor
    ref = surfaces.contact_solref(surfaces.SURFACES["flat"], load, sole=(3.4e5, 10.0))
    assert -ref[1] == pytest.approx(2 * surfaces.MIN_DAMPING_RATIO * math.sqrt(3.4e5 / load))
    # the floors' order on the acoustics material data
    s = {n: surfaces.SURFACES[n].stiffness for n in ("concrete", "wood", "yoga_mat", "carpet")}
    assert s["concrete"] > s["wood"] > s["yoga_mat"] > s["carpet"]


@pytest.mark.parametrize("cell", [None, 0.01], ids=["preset_cell", "1cm"])
@pytest.mark.parametrize("name", sorted(surfaces.TERRAINS))
def test_terrain_heights(name, cell):
    """Each generator's relief keeps to its preset, at the preset's cell and at the finest one (terrain tiles)."""
    t = surfaces.TERRAINS[name]
    h, half = surfaces.terrain_heights(name, 3.0, seed=1, cell=cell)
    n = int(round(3.0 / (cell or t.cell))) + 1
    assert h.shape == (n, n) and h.dtype == np.float32 and half == pytest.approx((1.5, 1.5))
    xs = np.linspace(-1.5, 1.5, n)
    x, y = np.meshgrid(xs, xs)
    assert h[x**2 + y**2 <= surfaces.SPAWN_RADIUS**2].max() == pytest.approx(0.0, abs=1e-7)
    relief = float(np.percentile(h, 99) - np.percentile(h, 1))
    assert t.amplitude < relief < 12 * t.amplitude, relief  # amplitude: rms, peak or dome height by kind
    assert np.array_equal(h, surfaces.terrain_heights(name, 3.0, seed=1, cell=cell)[0])
    assert not np.array_equal(h, surfaces.terrain_heights(name, 3.0, seed=2, cell=cell)[0])
    if cell is not None:  # same rms relief as at the preset's cell (lengths are in metres, not cells)
        coarse = surfaces.terrain_heights(name, 3.0, seed=1)[0]
        assert h.std() == pytest.approx(coarse.std(), rel=0.15)


def test_terrain_grid_lays_tiles_along_y():
    one = surfaces.terrain_grid(("stone_slab",), 3.0, seed=1)
    assert np.array_equal(one.heights, surfaces.terrain_heights("stone_slab", 3.0, seed=1)[0])
    assert one.center == (0.0, 0.0) and one.half_extent == (1.5, 1.5) and not one.tile_origins.any()
    g = surfaces.terrain_grid(("stone_slab", "gravel", "stone_slab"), 3.0, seed=1)  # duplicates: one tile
    assert g.names == ("stone_slab", "gravel") and g.cell == 0.01 and g.heights.shape == (601, 301)
    assert g.center == (0.0, 1.5) and g.half_extent == (1.5, 3.0)
    np.testing.assert_array_equal(g.tile_origins, [[0.0, 0.0], [0.0, 3.0]])
    xs = np.linspace(-1.5, 1.5, 301)
    x, y = np.meshgrid(xs, xs)
    spawn = x**2 + y**2 <= surfaces.SPAWN_RADIUS**2
    for k, name in enumerate(g.names):
        tile = g.heights[300 * k : 300 * k + 301]
        assert tile[spawn].max() == pytest.approx(0.0, abs=1e-7)  # z = 0 at each tile's spawn
        inner = slice(1, -1)  # the seam rows are shared (the mean of both edges)
        np.testing.assert_array_equal(tile[inner], surfaces.terrain_heights(name, 3.0, 1, cell=0.01)[0][inner])
    np.testing.assert_array_equal(g.spawns, g.tile_origins)  # square tiles spawn at their centres by default


def test_terrain_grid_strips_spawn_off_centre():
    """Strips 3 m along x, 1.5 m along y, spawning 1 m behind their centres: z = 0 at each tile's spawn disc."""
    g = surfaces.terrain_grid(("stone_slab", "gravel"), 3.0, seed=1, width=1.5, spawn_x=-1.0)
    assert g.heights.shape == surfaces.terrain_grid_shape(("stone_slab", "gravel"), 3.0, 1.5) == (301, 301)
    assert g.center == (0.0, 0.75) and g.half_extent == (1.5, 1.5)
    np.testing.assert_array_equal(g.tile_origins, [[0.0, 0.0], [0.0, 1.5]])
    np.testing.assert_array_equal(g.spawns, [[-1.0, 0.0], [-1.0, 1.5]])
    x, y = np.meshgrid(np.linspace(-1.5, 1.5, 301), np.linspace(-0.75, 0.75, 151))
    for k, name in enumerate(g.names):
        tile = g.heights[150 * k : 150 * k + 151]
        assert tile[(x + 1.0) ** 2 + y**2 <= surfaces.SPAWN_RADIUS**2].max() == pytest.approx(0.0, abs=1e-7)
        assert tile[x**2 + y**2 <= surfaces.SPAWN_RADIUS**2].max() != pytest.approx(0.0, abs=1e-4)  # not the centre
        h, half = surfaces.terrain_heights(name, 3.0, 1, cell=0.01, width=1.5, spawn_x=-1.0)
        assert half == (1.5, 0.75)
        np.testing.assert_array_equal(tile[1:-1], h[1:-1])


@pytest.mark.parametrize("name", sorted(surfaces.TERRAINS))
def test_robot_stands_on_each_terrain(name):
    env = G1Env(g1_stand(num_envs=2, terrain=name, terrain_size=3.0, footwear=("barefoot", "sneaker")))
    assert env.surface == [surfaces.TERRAINS[name].surface] * 2
    ratio = _standing_grf_sums(env).mean(0) / (torch.as_tensor(env.sim.world_mass) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio


def _heights_at(grid, xy):
    """[m] the heightfield ``grid`` interpolated (bilinear) at world points ``xy`` (P, 2)."""
    c = (xy[:, 0] - grid.center[0] + grid.half_extent[0]) / grid.cell
    r = (xy[:, 1] - grid.center[1] + grid.half_extent[1]) / grid.cell
    c0, r0 = np.floor(c).astype(int), np.floor(r).astype(int)
    fc, fr, h = c - c0, r - r0, grid.heights
    return ((h[r0, c0] * (1 - fc) + h[r0, c0 + 1] * fc) * (1 - fr)
            + (h[r0 + 1, c0] * (1 - fc) + h[r0 + 1, c0 + 1] * fc) * fr)  # fmt: skip


def _stands_at_spawn_contacts(env) -> list[np.ndarray]:
    """Each world starts at its spawn, stands there (sum GRF = m g within 3 %, still within 0.3 m of it); returns
    the world's contact points (K, 3) [m] from MuJoCo Warp's contact buffer, one array per world."""
    torch.testing.assert_close(env.base_pos[:, :2], env.spawn_origin)
    ratio = _standing_grf_sums(env).mean(0) / (torch.as_tensor(env.sim.world_mass) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio
    assert torch.all((env.base_pos[:, :2] - env.spawn_origin).norm(dim=1) < 0.3)  # still on its own spawn
    d = env.sim.solver.mjw_data
    nc = int(d.nacon.numpy()[0])
    pos, world = d.contact.pos.numpy()[:nc], d.contact.worldid.numpy()[:nc]
    return [pos[world == w] for w in range(env.num_envs)]


def test_robot_stands_on_each_tile_of_a_two_terrain_env():
    """Two terrains, four worlds (cycled: grass, cobblestone, grass, cobblestone; barefoot and sneaker on each):
    each world spawns on its own tile, stands there, and its feet touch that tile's heights, not the other's."""
    cfg = g1_stand(num_envs=4, terrain=("grass", "cobblestone"), terrain_size=2.0,
                   footwear=("barefoot", "barefoot", "sneaker", "sneaker"))  # fmt: skip
    env = G1Env(cfg)
    grid = surfaces.terrain_grid(cfg.terrain_tiles(), cfg.terrain_size, cfg.seed)
    assert env.surface == ["grass", "stone", "grass", "stone"]
    tile = np.array([0, 1, 0, 1])
    np.testing.assert_array_equal(env.spawn_origin.numpy(), grid.tile_origins[tile])
    assert env.spawn_origin[1, 1] == pytest.approx(2.0)
    contacts = _stands_at_spawn_contacts(env)
    for w, p in enumerate(contacts):
        assert len(p) >= 2
        own = _heights_at(grid, p[:, :2])
        other = _heights_at(grid, p[:, :2] + grid.tile_origins[1 - tile[w]] - grid.tile_origins[tile[w]])
        np.testing.assert_allclose(p[:, 2], own, atol=1.5e-3)  # on its own tile's relief (bilinear vs triangles)
        assert np.abs(p[:, 2] - other).max() > 3e-3, "worlds 0 and 1 stand on different ground"


def test_robot_stands_at_the_spawn_of_a_strip():
    """Two terrains as 3 m x 1 m strips, spawning 1 m behind their centres: each world starts at its strip's spawn
    (not its centre), stands there, and its feet touch that strip's heights."""
    cfg = g1_stand(num_envs=2, terrain=("grass", "cobblestone"), terrain_size=3.0, terrain_width=1.0,
                   terrain_spawn_x=-1.0)  # fmt: skip
    env = G1Env(cfg)
    grid = surfaces.terrain_grid(cfg.terrain_tiles(), 3.0, cfg.seed, 1.0, -1.0)
    assert grid.heights.shape == (201, 301)
    np.testing.assert_allclose(env.spawn_origin.numpy(), [[-1.0, 0.0], [-1.0, 1.0]])
    contacts = _stands_at_spawn_contacts(env)
    for p in contacts:
        assert len(p) >= 2 and np.all(np.abs(p[:, 0] + 1.0) < surfaces.SPAWN_RADIUS)
        np.testing.assert_allclose(p[:, 2], _heights_at(grid, p[:, :2]), atol=1.5e-3)


def test_terrain_names_cycle_over_worlds():
    cfg = G1EnvConfig(num_envs=5, terrain=("grass", "grass", "gravel")).validate()  # duplicates allowed
    assert cfg.terrain_tiles() == ("grass", "gravel")
    assert cfg.terrain_per_world() == ["grass", "grass", "gravel", "grass", "grass"]
    assert cfg.surface_per_world() == ["grass", "grass", "gravel", "grass", "grass"]
    assert G1EnvConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))).terrain == cfg.terrain
    one = G1EnvConfig(num_envs=2, terrain="gravel").validate()
    assert one.terrain_tiles() == ("gravel",) and one.surface_per_world() == ["gravel"] * 2
    edge = G1EnvConfig(terrain="gravel", terrain_size=3.0, terrain_width=1.0, terrain_spawn_x=-1.15).validate()
    assert G1EnvConfig.from_dict(json.loads(json.dumps(edge.to_dict()))) == edge  # spawn disc touching the x edge


@pytest.mark.parametrize(
    "overrides,match",
    [
        ({"surface": ("lava",)}, r"surface: unknown names \['lava'\]; known: \['asphalt'"),
        ({"terrain": "moon"}, r"terrain: unknown terrain 'moon'; known: \['asphalt'"),
        ({"terrain": ("grass", "moon")}, r"terrain: unknown names \['moon'\]; known: \['asphalt'"),
        ({"terrain": ()}, r"terrain: expected a non-empty tuple of names, got \(\)"),
        ({"terrain": 3}, "terrain: expected a name, a non-empty tuple of names or None, got 3"),
        ({"terrain": "grass", "surface": ("carpet",)}, "surface: leave it at"),
        ({"terrain": ("grass", "gravel"), "surface": ("carpet",)}, r"contact preset\(s\) \['grass', 'gravel'\]"),
        ({"terrain": "grass", "terrain_size": 0.5}, "terrain_size"),
        ({"terrain": "grass", "terrain_width": 0.0}, "terrain_width: must be a finite number >= 1 m, got 0.0"),
        ({"terrain_width": -3.0}, "terrain_width"),
        ({"terrain_width": float("nan")}, "terrain_width"),
        ({"terrain_width": float("inf")}, "terrain_width"),
        ({"terrain_spawn_x": 4.7}, r"terrain_spawn_x: must lie within \+-4.65 m of the tile centre"),
        ({"terrain_size": 3.0, "terrain_spawn_x": -1.2}, r"terrain_spawn_x: .*\+-1.15 m"),
        ({"terrain_spawn_x": float("nan")}, "terrain_spawn_x"),
        ({"terrain_spawn_x": "0"}, "terrain_spawn_x"),
        ({"reset_height_margin": -0.01}, r"reset_height_margin: must lie in \[0, 0.2\] m, got -0.01"),
        ({"reset_height_margin": float("nan")}, "reset_height_margin"),
        ({"reset_ground_clearance": -0.001}, r"reset_ground_clearance: must lie in \[0, 0.05\] m, got -0.001"),
        ({"reset_ground_clearance": 0.06}, "reset_ground_clearance"),
        ({"reset_ground_clearance": float("inf")}, "reset_ground_clearance"),
        ({"reset_ground_clearance": float("nan")}, "reset_ground_clearance"),
        ({"reset_ground_clearance": True}, "reset_ground_clearance"),
        ({"reset_ground_clearance": "0.001"}, "reset_ground_clearance"),
    ],
)
def test_bad_surface_config_names_the_field(overrides, match):
    with pytest.raises(ValueError, match=match) as err:
        G1EnvConfig(**overrides).validate()
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="unknown surface 'lava'; known"):
        surfaces.get_surface("lava")
    with pytest.raises(ValueError, match="unknown terrain"):
        surfaces.terrain_heights("moon", 2.0)


def test_too_stiff_surface_for_the_step_is_refused():
    with pytest.raises(ValueError, match="too stiff for sim_dt"):
        G1Env(g1_stand(num_envs=1, surface=("concrete",), sim_dt=0.005, decimation=4))


def test_reset_height_margin_raises_the_spawn_by_exactly_itself():
    """The terrain protocol's reset margin (a noisy reset pose's soles stay out of a heightfield's prisms): the
    pelvis starts higher by exactly the margin, the joints as without it."""
    def spawn(margin):
        env = G1Env(g1_stand(num_envs=2, terrain="asphalt", terrain_size=3.0, reset_height_margin=margin))
        env.reset()
        return env.base_pos.clone(), env.q.clone()

    (z0, q0), (z1, q1) = spawn(0.0), spawn(0.015)
    assert torch.allclose(z1[:, 2] - z0[:, 2], torch.full((2,), 0.015), atol=1e-6)
    assert torch.equal(z1[:, :2], z0[:, :2]) and torch.equal(q1, q0)
