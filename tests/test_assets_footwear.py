"""Footwear assets: mass properties vs closed form, watertight merges, contact geometry, parameter validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from quietwalk_warp.assets import footwear as fw
from quietwalk_warp.assets import geometry as geo
from quietwalk_warp.assets.footwear import FOOTWEAR_PRESETS, NUM_SPHERES, FootwearParams, build_footwear
from quietwalk_warp.assets.inertia import combine, mesh_mass_properties, mjcf_body_inertial, principal_axes

PRESETS = list(FOOTWEAR_PRESETS)
SIDES = ("left", "right")


def box_closed_form(size, density, center):
    a, b, c = size
    m = density * a * b * c
    inertia = m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return m, np.asarray(center, dtype=float), inertia


def steiner(inertia, mass, d):
    d = np.asarray(d, dtype=float)
    return inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))


# --- mass properties -------------------------------------------------------------------------------------------
def test_box_mesh_mass_properties_match_closed_form():
    size, rho, center = (0.24, 0.09, 0.02), 1100.0, (0.04, 0.0, -0.045)
    box = trimesh.creation.box(extents=size)
    box.apply_translation(center)
    props = mesh_mass_properties(box, rho)
    m, com, inertia = box_closed_form(size, rho, center)
    assert props.mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(props.com, com, atol=1e-12)
    np.testing.assert_allclose(props.inertia, inertia, rtol=1e-10, atol=1e-14)
    # rotated box: I = R I0 R^T, off-diagonal terms with the URDF/MJCF sign convention (I_xy = -sum m x y)
    rot = trimesh.transformations.rotation_matrix(0.3, [0.2, 1.0, 0.1])
    box_r = trimesh.creation.box(extents=size, transform=rot)
    props_r = mesh_mass_properties(box_r, rho)
    r3 = rot[:3, :3]
    np.testing.assert_allclose(props_r.inertia, r3 @ box_closed_form(size, rho, (0, 0, 0))[2] @ r3.T, atol=1e-12)
    moments, quat = principal_axes(props_r.inertia)
    from quietwalk_warp.assets.inertia import quat_wxyz_to_matrix

    rp = quat_wxyz_to_matrix(quat)
    np.testing.assert_allclose(rp @ np.diag(moments) @ rp.T, props_r.inertia, atol=1e-12)


def test_primitive_box_shoe_under_a_box_foot_closed_form():
    """A box 'shoe' (rubber) under a box 'foot': the composite equals the parallel-axis closed form, and with equal
    densities it equals the single box they make together."""
    foot_size, shoe_size = (0.20, 0.07, 0.03), (0.20, 0.07, 0.01)
    foot_c, shoe_c = (0.03, 0.0, -0.02), (0.03, 0.0, -0.04)
    def solid(size, c):
        return geo.to_trimesh(geo.prism(
            np.array([[c[0] - size[0] / 2, -size[1] / 2], [c[0] + size[0] / 2, -size[1] / 2],
                      [c[0] + size[0] / 2, size[1] / 2], [c[0] - size[0] / 2, size[1] / 2]]),
            c[2] - size[2] / 2, c[2] + size[2] / 2))  # fmt: skip
    foot, shoe = solid(foot_size, foot_c), solid(shoe_size, shoe_c)
    assert foot.is_watertight and shoe.is_watertight
    p_foot, p_shoe = mesh_mass_properties(foot, 2000.0), mesh_mass_properties(shoe, 1100.0)
    total = combine([p_foot, p_shoe])
    mf, cf, i_f = box_closed_form(foot_size, 2000.0, foot_c)
    ms, cs, i_s = box_closed_form(shoe_size, 1100.0, shoe_c)
    com = (mf * cf + ms * cs) / (mf + ms)
    expected = steiner(i_f, mf, cf - com) + steiner(i_s, ms, cs - com)
    assert total.mass == pytest.approx(mf + ms, rel=1e-6)  # prisms come from float32 cross-sections
    np.testing.assert_allclose(total.com, com, atol=1e-8)
    np.testing.assert_allclose(total.inertia, expected, rtol=1e-5, atol=1e-11)
    one = combine([mesh_mass_properties(foot, 1000.0), mesh_mass_properties(shoe, 1000.0)])
    m, c, i = box_closed_form((0.20, 0.07, 0.04), 1000.0, (0.03, 0.0, -0.025))
    assert one.mass == pytest.approx(m, rel=1e-6)
    np.testing.assert_allclose(one.com, c, atol=1e-8)
    np.testing.assert_allclose(one.inertia, i, rtol=1e-5, atol=1e-11)


def test_flat_shoe_sole_volume_is_outline_area_times_height():
    p = dataclasses.replace(FOOTWEAR_PRESETS["skate_shoe"], toe_spring=0.0)
    outline = fw._outline(p)
    x, y = outline[:, 0], outline[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    sole = fw._shoe_parts(p, outline, geo.BAREFOOT_CONTACT_Z - p.sole_drop)["sole"]
    assert sole.volume() == pytest.approx(area * (p.outsole_thickness + p.upper_height), rel=1e-6)


def test_barefoot_keeps_the_mjcf_foot():
    for side in SIDES:
        ref = mjcf_body_inertial(f"{side}_ankle_roll_link")
        assert ref.mass == pytest.approx(0.608)
        per = build_footwear(dataclasses.replace(FOOTWEAR_PRESETS["barefoot"], density_mode="per_material"), side)
        assert per.mass == ref.mass
        np.testing.assert_array_equal(per.com, ref.com)
        np.testing.assert_array_equal(per.inertia, ref.inertia)
        uni = build_footwear("barefoot", side)
        assert uni.mass == pytest.approx(0.608, rel=1e-12)  # unified density scaled to the MJCF foot mass


@pytest.mark.parametrize("name", PRESETS[1:])
def test_mass_modes_add_up(name):
    uni = build_footwear(name, "left")
    rho = 0.608 / geo.foot_mesh("left").volume
    assert uni.mass == pytest.approx(rho * uni.mesh.volume, rel=1e-9)
    # booleans on coincident faces leave ~1 mm^3 of numerical fins: 1e-5 relative
    assert uni.part_masses["shoe"] == pytest.approx(rho * uni.shoe_mesh.volume, rel=1e-5)
    per = build_footwear(dataclasses.replace(FOOTWEAR_PRESETS[name], density_mode="per_material"), "left")
    assert per.mass == pytest.approx(sum(per.part_masses.values()), rel=1e-12)
    assert per.part_masses["foot"] == pytest.approx(0.608)
    p = per.params
    shoe_v = per.shoe_mesh.volume
    densities = (p.rubber_density, p.midsole_density, p.heel_density)
    lo, hi = min(densities), max(densities)
    assert lo * shoe_v * 0.999 <= per.mass - 0.608 <= hi * shoe_v * 1.001
    assert np.all(np.linalg.eigvalsh(per.inertia) > 0) and np.all(np.linalg.eigvalsh(uni.inertia) > 0)
    # one shoe density: the material split must add up to foot (MJCF) + the whole shoe at that density
    one = build_footwear(dataclasses.replace(per.params, shoe_density=500.0), "left")
    expected = combine([mjcf_body_inertial("left_ankle_roll_link"), mesh_mass_properties(one.shoe_mesh, 500.0)])
    assert one.mass == pytest.approx(expected.mass, rel=1e-5)
    np.testing.assert_allclose(one.com, expected.com, atol=1e-6)
    np.testing.assert_allclose(one.inertia, expected.inertia, rtol=1e-4, atol=1e-9)


# --- geometry ----------------------------------------------------------------------------------------------------
def test_foot_constants_match_the_mesh():
    for side in SIDES:
        foot = geo.foot_mesh(side)
        assert foot.is_watertight and foot.is_winding_consistent and foot.volume > 0
        lo, hi = foot.bounds
        assert lo[2] == pytest.approx(geo.FOOT_SOLE_Z, abs=1e-4)
        assert (lo[0], hi[0]) == pytest.approx(geo.FOOT_X_RANGE, abs=1e-4)
        assert max(-lo[1], hi[1]) == pytest.approx(geo.FOOT_HALF_WIDTH, abs=1e-4)
        plate = geo.foot_plate_outline(foot)
        heel = plate[plate[:, 0] < -0.02]
        assert np.abs(heel[:, 1]).max() == pytest.approx(geo.FOOT_HEEL_HALF_WIDTH, abs=5e-4)


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("side", SIDES)
def test_merged_mesh_is_watertight_without_gaps(name, side):
    a = build_footwear(name, side)
    foot = geo.foot_mesh(side)
    m = a.mesh
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    assert len(geo.shells(m)) == len(geo.shells(foot)), "the shoe must fuse with the foot (no gap)"
    assert a.collision_hull.is_watertight and a.collision_hull.is_convex
    assert len(a.collision_hull.vertices) <= a.params.hull_max_vertices
    if a.shoe_mesh is not None:  # no interpenetration: the union counts the overlap once
        assert m.volume == pytest.approx(foot.volume + a.shoe_mesh.volume, rel=1e-5)
        assert m.bounds[0, 2] == a.contact_plane_z
        assert np.all(m.vertices[:, 2] >= a.contact_plane_z)
    assert a.collision_hull.bounds[0, 2] == pytest.approx(a.contact_plane_z, abs=1e-12)
    assert a.contact_plane_z == pytest.approx(geo.BAREFOOT_CONTACT_Z - a.sole_drop, abs=1e-15)


def test_sole_drops():
    drops = {n: build_footwear(n).sole_drop for n in PRESETS}
    assert drops == {"barefoot": 0.0, "skate_shoe": 0.010, "sneaker": 0.024, "high_heel": 0.075}


@pytest.mark.parametrize("name", PRESETS)
def test_collision_spheres_lie_on_the_contact_plane(name):
    a = build_footwear(name, "left")
    s = a.collision_spheres
    assert s.shape == (NUM_SPHERES, 4) and not s.flags.writeable
    bottoms = s[:, 2] - s[:, 3]
    on_plane = [i for i, role in enumerate(fw.SPHERE_ROLES) if role != "toe"]
    np.testing.assert_allclose(bottoms[on_plane], a.contact_plane_z, rtol=0, atol=1e-15)
    assert np.all(bottoms >= a.contact_plane_z)
    if a.params.barefoot:
        return
    p = a.params
    outline = fw._outline(p)
    for x, y, z, r in s:  # inside the outsole outline
        assert abs(y) + r <= geo.half_width_at(outline, x) + 1e-9
    x_front = p.x_rear + p.outsole_length
    for i in (4, 5):  # toe spheres ride on the toe spring
        lift = geo.toe_spring_lift(s[i, 0], p.toe_spring_start, x_front, p.toe_spring)
        assert bottoms[i] == pytest.approx(a.contact_plane_z + lift, abs=1e-12)


def test_barefoot_spheres_keep_the_menagerie_four():
    import mujoco

    from quietwalk_warp.robot import g1_mjcf_path

    model = mujoco.MjModel.from_xml_path(str(g1_mjcf_path()))
    for side in SIDES:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_ankle_roll_link")
        spheres = [g for g in range(model.ngeom)
                   if model.geom_bodyid[g] == bid and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]  # fmt: skip
        ref = sorted(tuple(model.geom_pos[g]) + (model.geom_size[g, 0],) for g in spheres)
        got = sorted(map(tuple, build_footwear("barefoot", side).collision_spheres[:4]))
        np.testing.assert_allclose(got, ref, atol=1e-12)


def test_high_heel_spheres_sit_under_the_heel_tip():
    a = build_footwear("high_heel", "right")
    p = a.params
    for x, y, z, r in a.collision_spheres[:2]:
        assert abs(x - p.heel_x) + r <= 0.5 * p.heel_tip_length + 1e-12
        assert abs(y) + r <= 0.5 * p.heel_tip_width + 1e-12
        assert z - r == pytest.approx(a.contact_plane_z, abs=1e-15)
    # the tip is the only material near the ground behind the platform: the heel carries load
    v = a.mesh.vertices
    low = v[(v[:, 2] < a.contact_plane_z + 1e-6) & (v[:, 0] < p.platform_start - 1e-6)]
    assert np.abs(low[:, 0] - p.heel_x).max() <= 0.5 * p.heel_tip_length + 1e-9
    assert np.abs(low[:, 1]).max() <= 0.5 * p.heel_tip_width + 1e-9


def test_cache_and_read_only_arrays():
    a, b = build_footwear("sneaker", "left"), build_footwear(FOOTWEAR_PRESETS["sneaker"], "left")
    assert a is b and a.name == "sneaker" and a.contact is None
    for arr in (a.com, a.inertia, a.collision_spheres):
        assert not arr.flags.writeable


def test_sole_contact_knob():
    est = fw.SOLE_CONTACT_ESTIMATES["sneaker"]
    p = dataclasses.replace(FOOTWEAR_PRESETS["sneaker"], sole_contact=est)
    a = build_footwear(p, "left")
    assert a.contact == est and a.params.key() != FOOTWEAR_PRESETS["sneaker"].key()
    k, c = est.mujoco_solref(16.0, 8)
    assert (k, c) == pytest.approx((-est.stiffness / 128.0, -est.damping / 128.0))
    with pytest.raises(ValueError, match="stiffness"):
        fw.SoleContact(stiffness=-1.0, damping=0.0)


# --- validation --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, field, words",
    [
        ({"outsole_thickness": -0.01}, "outsole_thickness", "negative"),
        ({"outsole_thickness": 0.001}, "outsole_thickness", ">="),
        ({"heel_height": 0.2, "outsole_thickness": 0.006}, "heel_height", "taller than the shoe allows"),
        ({"heel_height": 0.012, "outsole_thickness": 0.006}, "heel_height", "outsole_thickness"),
        ({"outsole_width": 0.06}, "outsole_width", "too narrow"),
        ({"outsole_length": 0.18}, "outsole_length", "too short"),
        ({"toe_spring": 0.05}, "toe_spring", "too large"),
        ({"toe_spring": -0.001}, "toe_spring", "negative"),
        ({"density_mode": "magic"}, "density_mode", "one of"),
        ({"rubber_density": 0.0}, "rubber_density", "positive"),
        ({"heel_height": 0.07, "outsole_thickness": 0.006, "heel_tip_length": 0.04}, "heel_tip_length", "heel_top"),
        ({"outsole_thickness": "thin"}, "outsole_thickness", "number"),
        ({"heel_height": 0.07, "outsole_thickness": 0.006, "platform_start": -0.02}, "platform_start", "in front"),
        ({"outsole_thickness": float("nan")}, "outsole_thickness", "finite"),
        ({"name": "a b"}, "name", "letters"),
        ({"hull_max_vertices": 3}, "hull_max_vertices", "integer"),
    ],
)  # fmt: skip
def test_bad_params_name_the_field(kwargs, field, words):
    with pytest.raises(ValueError, match=rf"FootwearParams\.{field}\b.*{words}"):
        FootwearParams(**kwargs)


def test_build_time_checks():
    with pytest.raises(ValueError, match="FootwearParams.outsole_width"):  # fits the scalars, not the foot's outline
        build_footwear(FootwearParams(outsole_width=0.082, forefoot_length=0.04), "left")
    with pytest.raises(ValueError, match="unknown footwear"):
        build_footwear("flip_flop")
    with pytest.raises(ValueError, match="side"):
        build_footwear("sneaker", side="middle")
    with pytest.raises(ValueError, match="FootwearParams.heel_top_width"):
        build_footwear(dataclasses.replace(FOOTWEAR_PRESETS["high_heel"], heel_top_width=0.066), "left")


def test_non_watertight_result_is_rejected(monkeypatch):
    broken = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    broken = trimesh.Trimesh(broken.vertices, broken.faces[:-1], process=False)
    monkeypatch.setattr(geo, "mesh_union", lambda solids: broken)
    with pytest.raises(ValueError, match="not watertight"):
        fw._build.__wrapped__(dataclasses.replace(FOOTWEAR_PRESETS["sneaker"], name="broken"), "left", None)
