"""Loaded collisions on coverings that can bottom out: the superposed shapes (``acoustics.loaded``) against the
piecewise solver, and the level tables interpolated in lambda = load / speed against one table per shape."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quietwalk_warp.acoustics import tables
from quietwalk_warp.acoustics.contact import _solve, contact_shape, speed_grid
from quietwalk_warp.acoustics.impacts import _first_rows, _speed_grid
from quietwalk_warp.acoustics.loaded import superposed
from quietwalk_warp.acoustics.measure import NoiseConfig, measure_rollout
from quietwalk_warp.acoustics.presets import get_footwear, get_surface
from quietwalk_warp.acoustics.synthetic import synthetic_rollout
from quietwalk_warp.acoustics.tables import ShapeLevelTable

FS = 96000.0


def _loaded(footwear: str, surface: str, speed: float, load: float, rise: float = 0.02):
    base = contact_shape(get_footwear(footwear), get_surface(surface), 1.5)
    return replace(base, speed_mps=speed_grid(speed)).with_load(load, rise)


@pytest.mark.parametrize("footwear,surface", [("barefoot", "carpet"), ("high_heel", "carpet"), ("sneaker", "yoga_mat"),
                                              ("high_heel", "yoga_mat")])  # fmt: skip
def test_superposed_shapes_are_the_solvers(footwear, surface):
    """Light and heavy loads (the foot leaves after the collision, or stays and carries the load), slow and fast."""
    checked = stays = 0
    for speed in (0.3, 0.8, 1.2):
        for load in (2.0, 30.0, 150.0, 400.0, 600.0, 1500.0):
            shape = _loaded(footwear, surface, speed, load, rise=0.03)
            x = superposed(shape, FS)
            ref, u_max = _solve(shape, FS)
            if x is None:  # only where the covering bottoms out
                assert u_max * shape.speed_mps > shape.bottom_compression_m
                continue
            checked += 1
            assert x.shape == ref.shape  # cut where the foot leaves, or where a staying foot's residual dies out
            np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
            np.testing.assert_array_equal(shape.samples(FS), x)
            stays += x.shape[0] > 0.1 * FS
    assert checked >= 6 and stays >= 1


def test_a_bottoming_shape_is_left_to_the_solver():
    shape = _loaded("high_heel", "carpet", 2.5, 200.0)
    assert superposed(shape, FS) is None
    np.testing.assert_array_equal(shape.samples(FS), _solve(shape, FS)[0])


@pytest.mark.parametrize("footwear,surface", [("barefoot", "carpet"), ("skate_shoe", "carpet"), ("high_heel", "carpet"),
                                              ("high_heel", "yoga_mat")])  # fmt: skip
def test_interpolated_tables_agree_with_a_table_per_shape(footwear, surface):
    """Every entry within 0.03 dB (npk within 1 ms) of the exact per-shape table, over the loads of a light 1.5 kg
    landing; the high heel on carpet crosses the load ratio (~200 N per m/s) above which its foot stays, and its
    fast-weighted peak then moves between two maxima (240 vs 280 N per m/s)."""
    sf = get_surface(surface)
    fast, exact = ShapeLevelTable(sf, "A", FS), ShapeLevelTable(sf, "A", FS, interpolate=False)
    rng = np.random.default_rng(1)
    shapes = [_loaded(footwear, surface, v, f) for v, f in zip(rng.uniform(0.3, 1.2, 24), np.geomspace(2.0, 260.0, 24))]
    shapes += [_loaded("high_heel", "carpet", 1.0, f) for f in (150.0, 190.0, 200.0, 215.0, 230.0, 240.0, 280.0)]
    a, b = fast.lookup(shapes), exact.lookup(shapes)
    for k in (0, 1, 3):
        assert np.abs(10.0 * np.log10(a[:, k] / b[:, k])).max() < 0.03
    assert np.abs(a[:, 2] - b[:, 2]).max() < 1e-3 * FS
    assert len(fast._entries) > len(shapes)  # (nodes included) the interpolated path was taken, not a table each
    for shape in shapes[::5]:
        d = np.array([0, 1000, 20000, 60000, 200000])
        for pa, pb in zip(fast.partial(shape, d), exact.partial(shape, d)):
            np.testing.assert_allclose(pa, pb, rtol=0.01, atol=1e-3 * pb.max())


def test_measure_with_fixed_mass_matches_a_table_per_shape(monkeypatch):
    """MNL / PNL per world within 0.05 dB of scoring every loaded shape with its own table."""
    fws, sfs = ["barefoot", "skate_shoe", "sneaker", "high_heel"], ["carpet", "yoga_mat"]
    n = 16
    rollout = synthetic_rollout(n, 3.0, footwear=[fws[i % 4] for i in range(n)],
                                surface=[sfs[(i // 4) % 2] for i in range(n)], touchdown_speed_mps=np.linspace(0.3, 1.2, n),
                                include_bodies=False, windows=True)  # fmt: skip
    config = NoiseConfig(impact_mass="fixed")
    tables.shape_table.cache_clear()
    fast = measure_rollout(rollout, config)
    monkeypatch.setattr(ShapeLevelTable, "_interpolate", lambda self, shape: False)
    tables.shape_table.cache_clear()
    try:
        ref = measure_rollout(rollout, config)
    finally:
        tables.shape_table.cache_clear()
    for got, want in ((fast.mnl_db, ref.mnl_db), (fast.pnl_db, ref.pnl_db)):
        assert np.all(np.isfinite(want))
        assert np.abs(got - want).max() < 0.05


def test_key_helpers():
    v = np.concatenate([np.random.default_rng(0).uniform(0.0, 300.0, 5000), [0.0, 0.01, 0.01 * 1.02**7]])
    np.testing.assert_array_equal(_speed_grid(v), [speed_grid(float(x)) for x in v])
    first, inv = _first_rows(np.array([3, 1, 3, 2, 1]), np.array([0.5, 0.5, 0.5, 0.5, 0.5]))
    np.testing.assert_array_equal(first, [0, 1, 3])  # in order of appearance
    np.testing.assert_array_equal(inv, [0, 1, 0, 2, 1])
    assert math.isfinite(_loaded("barefoot", "carpet", 0.5, 10.0).load_n)
