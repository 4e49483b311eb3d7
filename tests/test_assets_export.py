"""Footwear exports: MJCF/URDF load in MuJoCo, USD in pxr, deterministic bytes; the full G1 MJCF stands on spheres."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from quietwalk_warp.assets import footwear as fw
from quietwalk_warp.assets import geometry as geo
from quietwalk_warp.assets.export import default_out_dir, export_footwear, export_g1_mjcf
from quietwalk_warp.assets.footwear import FOOTWEAR_PRESETS, SPHERE_ROLES, build_footwear
from quietwalk_warp.assets.inertia import quat_wxyz_to_matrix

PRESETS = list(FOOTWEAR_PRESETS)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("assets")
    result = {}
    for name in PRESETS:
        g1 = export_g1_mjcf(name, out)
        left, right = build_footwear(name, "left"), build_footwear(name, "right")
        result[name] = (export_footwear(left, right, out), g1, (left, right))
    return out, result


def _body_inertia(model, body):
    rot = quat_wxyz_to_matrix(model.body_iquat[body])
    return rot @ np.diag(model.body_inertia[body]) @ rot.T


@pytest.mark.parametrize("name", PRESETS)
def test_mjcf_and_urdf_load_in_mujoco_with_the_recomputed_inertial(exported, name):
    _, result = exported
    paths, _, assets = result[name]
    for asset in assets:
        for key in ("mjcf", "urdf"):
            model = mujoco.MjModel.from_xml_path(str(paths[f"{asset.side}_{key}"]))
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, asset.body_name)
            assert body > 0, key
            assert model.body_mass[body] == pytest.approx(asset.mass, rel=1e-8)
            np.testing.assert_allclose(model.body_ipos[body], asset.com, atol=1e-9)
            np.testing.assert_allclose(_body_inertia(model, body), asset.inertia, atol=1e-9 * asset.mass)
            expected = sorted([len(asset.collision_hull.vertices), len(asset.mesh.vertices)])
            assert sorted(model.mesh_vertnum) == expected, key


def test_foot_mjcf_rests_on_its_hull(exported):
    _, result = exported
    paths, _, (left, _) = result["high_heel"]
    model = mujoco.MjModel.from_xml_path(str(paths["left_mjcf"]))
    data = mujoco.MjData(model)
    for _ in range(250):
        mujoco.mj_step(model, data)
    assert abs(data.qpos[2] - (-left.contact_plane_z)) < 2e-3  # settled on the sole, neither sunk nor floating
    assert np.linalg.norm(data.qvel) < 0.05


@pytest.mark.parametrize("name", ["barefoot", "high_heel"])
def test_usd_has_rigid_body_mass_and_convex_hull_collision(exported, name):
    from pxr import Usd, UsdGeom, UsdPhysics

    _, result = exported
    paths, _, assets = result[name]
    for asset in assets:
        stage = Usd.Stage.Open(str(paths[f"{asset.side}_usd"]))
        assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
        link = stage.GetDefaultPrim()
        assert link.GetName() == asset.body_name and link.HasAPI(UsdPhysics.RigidBodyAPI)
        mass = UsdPhysics.MassAPI(link)
        assert mass.GetMassAttr().Get() == pytest.approx(asset.mass, rel=1e-6)
        np.testing.assert_allclose(np.array(mass.GetCenterOfMassAttr().Get()), asset.com, atol=1e-7)
        q = mass.GetPrincipalAxesAttr().Get()
        rot = quat_wxyz_to_matrix([q.GetReal(), *q.GetImaginary()])
        inertia = rot @ np.diag(np.array(mass.GetDiagonalInertiaAttr().Get(), dtype=float)) @ rot.T
        np.testing.assert_allclose(inertia, asset.inertia, atol=1e-6 * np.abs(asset.inertia).max())
        col = stage.GetPrimAtPath(link.GetPath().AppendChild("collision"))
        assert col.HasAPI(UsdPhysics.CollisionAPI) and col.HasAPI(UsdPhysics.MeshCollisionAPI)
        assert UsdPhysics.MeshCollisionAPI(col).GetApproximationAttr().Get() == UsdPhysics.Tokens.convexHull
        assert len(UsdGeom.Mesh(col).GetPointsAttr().Get()) == len(asset.collision_hull.vertices)
        vis = UsdGeom.Mesh(stage.GetPrimAtPath(link.GetPath().AppendChild("visual")))
        assert len(vis.GetFaceVertexIndicesAttr().Get()) == 3 * len(asset.mesh.faces)


def test_stl_round_trip_is_watertight(exported):
    _, result = exported
    paths, _, (left, _) = result["sneaker"]
    mesh = trimesh.load(str(paths["left_stl"]), force="mesh")
    assert mesh.is_watertight and len(mesh.faces) == len(left.mesh.faces)
    assert mesh.volume == pytest.approx(left.mesh.volume, rel=1e-5)
    manifest = json.loads(paths["manifest"].read_text())
    assert manifest["sides"]["left"]["sole_drop"] == 0.024 and manifest["sphere_roles"] == list(SPHERE_ROLES)


def test_exports_are_deterministic(exported, tmp_path):
    out, result = exported
    fw._build.cache_clear()  # rebuild from scratch: booleans, hull, writers
    geo.foot_mesh.cache_clear()
    for name in ("sneaker", "high_heel"):
        g1 = export_g1_mjcf(name, tmp_path)
        first = result[name][1].parent
        names = sorted(p.name for p in first.iterdir())
        assert names == sorted(p.name for p in g1.parent.iterdir())
        for file in names:
            assert (first / file).read_bytes() == (g1.parent / file).read_bytes(), file


def test_out_dir_rules(monkeypatch, tmp_path):
    import quietwalk_warp

    left, right = build_footwear("barefoot", "left"), build_footwear("barefoot", "right")
    with pytest.raises(ValueError, match="package tree"):
        export_footwear(left, right, Path(quietwalk_warp.__path__[0]) / "generated")
    with pytest.raises(ValueError, match="left asset first"):
        export_footwear(right, left, tmp_path)
    monkeypatch.setenv("QUIETWALK_CACHE", str(tmp_path / "cache"))
    assert default_out_dir() == tmp_path / "cache" / "assets"
    monkeypatch.delenv("QUIETWALK_CACHE")
    assert default_out_dir() == Path("build") / "assets"


def _foot_contacts(model, data):
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    forces: dict[str, float] = {}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        other = c.geom2 if c.geom1 == floor else c.geom1
        mujoco.mj_contactForce(model, data, i, f6)
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, other) or f"geom{other}"
        forces[name] = forces.get(name, 0.0) + f6[0]
    return forces


@pytest.mark.parametrize("name", PRESETS)
def test_full_g1_with_shoes_starts_on_and_stays_on_its_spheres(exported, name):
    """Leg-length compensation: the stand keyframe leaves the sphere bottoms exactly as high as barefoot; after 1 s of
    MuJoCo (position actuators holding the keyframe) only the foot spheres touch the floor and carry m g."""
    _, result = exported
    g1 = result[name][1]
    model = mujoco.MjModel.from_xml_path(str(g1.parent / f"scene_{g1.name}"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    def geom(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    sphere_ids = {s: [geom(f"{s}_foot_{i}_{r}") for i, r in enumerate(SPHERE_ROLES)] for s in ("left", "right")}
    bottoms = [min(data.geom_xpos[g, 2] - model.geom_size[g, 0] for g in ids) for ids in sphere_ids.values()]
    menagerie_keyframe_clearance = -0.0018637524  # the same for the unmodified menagerie g1.xml
    np.testing.assert_allclose(bottoms, menagerie_keyframe_clearance, atol=1e-7)
    for _ in range(500):
        mujoco.mj_step(model, data)
    forces = _foot_contacts(model, data)
    assert all(n.startswith(("left_foot_", "right_foot_")) for n in forces), forces
    weight = mujoco.mj_getTotalmass(model) * 9.81
    assert sum(forces.values()) == pytest.approx(weight, rel=0.02)
    for side in ("left", "right"):
        side_force = sum(v for k, v in forces.items() if k.startswith(f"{side}_foot_"))
        assert side_force > 0.3 * weight
        if name == "high_heel":  # the heel tip carries a real share of the load
            heel = sum(v for k, v in forces.items() if k.startswith(f"{side}_foot_") and "heel" in k)
            assert heel > 0.2 * side_force


def test_g1_mjcf_has_the_new_inertials_and_raised_pelvis(exported):
    _, result = exported
    _, g1, (left, right) = result["high_heel"]
    model = mujoco.MjModel.from_xml_path(str(g1))
    for a in (left, right):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, a.body_name)
        assert model.body_mass[body] == pytest.approx(a.mass, rel=1e-8)
        np.testing.assert_allclose(_body_inertia(model, body), a.inertia, atol=1e-9 * a.mass)
    pelvis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    assert model.body_pos[pelvis][2] == pytest.approx(0.793 + 0.075)
    assert model.key_qpos[0][2] == pytest.approx(0.79 + 0.075)


def test_cli_assets_build(tmp_path, capsys):
    from quietwalk_warp.assets.commands import register

    parser = argparse.ArgumentParser(prog="quietwalk")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["assets", "build", "--footwear", "skate_shoe", "--out", str(tmp_path), "--no-g1"])
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["skate_shoe"]["sole_drop"] == 0.010
    assert (tmp_path / "skate_shoe" / "left_ankle_roll_link.usda").is_file()
    with pytest.raises(ValueError, match="unknown footwear"):  # the CLI's main makes it a one-line error, exit 2
        args = parser.parse_args(["assets", "build", "--footwear", "clogs", "--out", str(tmp_path)])
        args.func(args)


def test_full_g1_with_hull_collision_stands(tmp_path):
    g1 = export_g1_mjcf("high_heel", tmp_path, collision="hull")
    model = mujoco.MjModel.from_xml_path(str(g1.parent / f"scene_{g1.name}"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(500):
        mujoco.mj_step(model, data)
    forces = _foot_contacts(model, data)
    assert set(forces) == {"left_foot_hull", "right_foot_hull"}  # no foot-knee contact: the hull is the sole region
    assert sum(forces.values()) == pytest.approx(mujoco.mj_getTotalmass(model) * 9.81, rel=0.02)
    assert data.qpos[2] == pytest.approx(0.79 + 0.075 + 0.0017, abs=3e-3)  # as with the spheres
    with pytest.raises(ValueError, match="collision"):
        export_g1_mjcf("high_heel", tmp_path, collision="boxes")
