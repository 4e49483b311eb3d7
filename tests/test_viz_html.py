"""Meshcat viewer: the recorded HTML page (objects, frames, animation values against the rollout), keyframe
reduction, bounded recording, the Newton ViewerBase path, the live server, errors and the ``view`` command."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from quietwalk_warp.viz.g1_meshes import g1_link_meshes
from quietwalk_warp.viz.g1_scene import SceneConfig, grf_colors, write_rollout_html
from quietwalk_warp.viz.meshcat_scene import port_is_free, read_static_page, reduce_keys
from quietwalk_warp.viz.meshcat_viewer import HIDDEN_SCALE, MeshcatLive, ViewerMeshcat
from quietwalk_warp.viz.synthetic import synthetic_rollout

STEPS, WORLDS, MAX_FRAMES = 60, 2, 25


def _f32(ext) -> np.ndarray:
    return np.frombuffer(ext.data, dtype="<f4")


@pytest.fixture(scope="module")
def rollout():
    return synthetic_rollout(STEPS, WORLDS, footwear=["sneaker", "barefoot"], surface=["flat", "wood"])


@pytest.fixture(scope="module")
def page(rollout, tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "rollout.html"
    info = write_rollout_html(rollout, path, max_frames=MAX_FRAMES)
    html = path.read_text()
    cmds = read_static_page(html)
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    anim = next(c for c in cmds if c["type"] == "set_animation")
    clips = {a["path"]: {t["name"]: t for t in a["clip"]["tracks"]} for a in anim["animations"]}
    return info, html, objects, clips


def _interp(track, t):
    times, values = _f32(track["times"]), _f32(track["values"]).reshape(len(_f32(track["times"])), -1)
    return np.stack([np.interp(t, times, values[:, j]) for j in range(values.shape[1])], axis=-1)


def test_page_has_robot_links_footwear_arrows_and_frames(rollout, page):
    info, html, objects, clips = page
    meta = json.loads(str(rollout["meta"]))
    assert html.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in html
    assert "<script src" not in html and "<link" not in html  # self-contained: opens offline
    assert info["frames"] <= MAX_FRAMES and info["stride"] == int(np.ceil(STEPS / MAX_FRAMES))
    assert info["bytes"] < 4e6, f"page too large: {info['bytes'] / 1e6:.2f} MB"
    linked = {p.split("/")[4] for p in objects if p.startswith("/world/g1/robot/")}
    assert linked == set(g1_link_meshes()) and len(linked) == len(meta["body_names"])  # every G1 link
    for path in [p for p in objects if p.startswith("/world/g1/robot/")]:
        assert len(objects[path]["object"]["children"]) == WORLDS  # one instance per world, one geometry
        assert len(objects[path]["geometries"]) == 1
    assert {"/world/g1/footwear/sneaker/left", "/world/g1/footwear/sneaker/right"} <= set(objects)
    assert len(objects["/world/g1/footwear/sneaker/left"]["object"]["children"]) == 1  # world 0 only wears it
    assert not any("barefoot" in p for p in objects)
    for path in ("/world/g1/grf/true", "/world/g1/grf/pred", "/world/g1/contact", "/world/g1/ground"):
        assert path in objects
    assert len(objects["/world/g1/grf/true"]["object"]["children"]) == 2 * WORLDS
    # the animation: frames at the rollout's rate, last key at the last kept step
    times = _f32(clips["/world/g1/robot/pelvis"]["i0.position"]["times"])
    dt = json.loads(str(rollout["meta"]))["dt"]
    assert times[0] == 0 and times[-1] == pytest.approx((info["frames"] - 1) * info["stride"] * dt, rel=1e-6)
    assert len(times) <= info["frames"]


def test_page_has_a_legend_for_its_colours(rollout, page):
    """The legend names the true-GRF ramp, the contact discs and each shown surface (and the predicted GRF if any)."""
    _, html, _, _ = page
    start = html.index('<div id="quietwalk-legend"')
    legend = html[start:html.index("</body>", start)]
    assert "true GRF" in legend and "600 N" in legend and "contact disc" in legend
    assert "ground: flat" in legend and "ground: wood" in legend
    assert ("predicted GRF" in legend) == ("grf_pred" in rollout)
    read_static_page(html)  # the meshcat commands still parse around the legend


def test_animation_matches_rollout_body_poses(rollout, page):
    info, _, objects, clips = page
    offsets = np.asarray(info["offsets"])
    steps = np.arange(0, STEPS, info["stride"])
    dt = json.loads(str(rollout["meta"]))["dt"]
    names = json.loads(str(rollout["meta"]))["body_names"]
    for body in ("pelvis", "left_ankle_roll_link", "right_knee_link"):
        path = f"/world/g1/robot/{body}"
        for w in range(WORLDS):
            want = rollout["body_q"][steps, w, names.index(body), :3] + offsets[w]
            got = _interp(clips[path][f"i{w}.position"], steps * dt)
            np.testing.assert_allclose(got, want, atol=1.5e-3)  # keyframe tolerance 1 mm + float32
            q = rollout["body_q"][steps, w, names.index(body), 3:]
            if f"i{w}.quaternion" in clips[path]:
                qa = _interp(clips[path][f"i{w}.quaternion"], steps * dt)
                assert np.all(np.abs(np.sum(qa * q, axis=1)) > 0.999)
    # the camera pivot follows the robots: the drawn world shifts by -(mean pelvis position) at pivot height
    shift = _interp(clips["/world"][".position"], steps * dt)
    pivot = (rollout["body_q"][steps][:, :, 0, :3] + offsets[None]).mean(1) * [1, 1, 0] + [0, 0, 0.55]
    np.testing.assert_allclose(shift, -pivot, atol=1.5e-3)
    np.testing.assert_allclose(info["camera"]["target"], pivot[0], atol=1e-6)
    # initial matrices = frame 0 (what a page shows before playing)
    m0 = np.array(objects["/world/g1/robot/pelvis"]["object"]["children"][1]["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(m0[:3, 3], rollout["body_q"][0, 1, 0, :3] + offsets[1], atol=1e-5)


def test_grf_arrows_and_contacts_follow_the_forces(rollout, page):
    info, _, objects, clips = page
    steps = np.arange(0, STEPS, info["stride"])
    t = steps * json.loads(str(rollout["meta"]))["dt"]
    cfg = SceneConfig()
    for w in range(WORLDS):
        for foot in range(2):
            k = 2 * w + foot
            f = rollout["grf_mean"][steps, w, foot]
            length = _interp(clips["/world/g1/grf/true"][f"i{k}.scale"], t)[:, 2]
            np.testing.assert_allclose(length, np.maximum(f * cfg.grf_scale, HIDDEN_SCALE), atol=1.5e-3)
            color = _interp(clips["/world/g1/grf/true"][f"i{k}.material.color"], t)
            np.testing.assert_allclose(color, grf_colors(f, cfg.grf_color_max), atol=2e-3)
            pred = _interp(clips["/world/g1/grf/pred"][f"i{k}.scale"], t)[:, 2]
            np.testing.assert_allclose(pred, rollout["grf_pred"][steps, w, foot] * cfg.grf_scale, atol=1.5e-3)
            contact = rollout["contact"][steps, w, foot]
            assert 0 < contact.sum() < len(contact)  # the synthetic gait has stance and swing
            disc = _interp(clips["/world/g1/contact"][f"i{k}.scale"], t)[:, 0]
            np.testing.assert_allclose(disc, np.where(contact, cfg.contact_radius, HIDDEN_SCALE), atol=1.5e-3)
    g = grf_colors(np.array([0.0, 300.0, 600.0, 900.0]), 600.0)
    assert g[0, 1] > g[0, 0] and g[2, 0] > g[2, 1] and np.allclose(g[2], g[3])  # green -> red, saturating


def test_reduce_keys_keeps_interpolation_within_tolerance():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 4.0, 400)
    v = np.stack([np.sin(3 * t), np.cumsum(rng.normal(0, 0.002, len(t))), np.where(t > 2, 1.0, 0.0)], axis=1)
    keep = reduce_keys(t, v, 1e-3)
    assert keep[0] == 0 and keep[-1] == len(t) - 1 and len(keep) < len(t)
    back = np.stack([np.interp(t, t[keep], v[keep, j]) for j in range(3)], axis=1)
    assert np.abs(back - v).max() <= 1e-3 + 1e-12
    assert len(reduce_keys(t, np.ones((len(t), 3)), 1e-3)) == 2


def test_recording_keeps_a_bounded_number_of_frames():
    v = ViewerMeshcat(mode="record", max_frames=50)
    for k in range(1000):
        v.begin_frame(k * 0.01)
        v.log_points("/pts", np.array([[0.0, 0.0, k * 1e-3]]), 0.02, (1.0, 0.0, 0.0))
        v.end_frame()
    t = v.frame_times
    assert len(t) <= 50 and t[0] == 0.0 and t[-1] > 9.0  # spans the run
    assert np.allclose(np.diff(t), t[1] - t[0])  # uniform sampling
    clip = {a["path"]: a["clip"]["tracks"] for a in v._build_recording().lower()}["/world/pts"]
    z = _f32(clip[0]["values"]).reshape(-1, 3)[:, 2]
    np.testing.assert_allclose(z[[0, -1]], [0.0, t[-1] / 10], atol=1e-5)


def test_newton_viewerbase_model_state(tmp_path):
    import newton
    import warp as wp

    b = newton.ModelBuilder()
    body = b.add_body(xform=wp.transform((0.0, 0.0, 1.0), wp.quat_identity()))
    b.add_shape_box(body, hx=0.2, hy=0.1, hz=0.05)
    scene = newton.ModelBuilder()
    scene.replicate(b, 2)
    scene.add_ground_plane()
    model = scene.finalize(device="cpu")
    state = model.state()
    viewer = ViewerMeshcat(mode="record")
    viewer.set_model(model)
    zs = []
    for k in range(10):
        q = state.body_q.numpy()
        q[:, 2] = 1.0 + 0.1 * k * k  # accelerating: every key is kept
        state.body_q.assign(q)
        zs.append(q[:, 2].copy())
        viewer.begin_frame(k * 0.1)
        viewer.log_state(state)
        viewer.end_frame()
    out = viewer.save_html(tmp_path / "newton.html")
    cmds = read_static_page(out.read_text())
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    box = next(p for p, o in objects.items() if len(o["object"]["children"]) == 2 and "shape" in p)
    anim = next(c for c in cmds if c["type"] == "set_animation")["animations"]
    tracks = {t["name"]: t for a in anim if a["path"] == box for t in a["clip"]["tracks"]}
    for w in range(2):
        z = _f32(tracks[f"i{w}.position"]["values"]).reshape(-1, 3)[:, 2]
        np.testing.assert_allclose(z, np.array(zs)[:, w], atol=1e-5)
    assert any(p != box and "shape" in p for p in objects)  # the ground plane


def test_live_server_loopback_and_busy_port(rollout):
    import socket

    from quietwalk_warp.viz.g1_scene import G1Scene, lane_offsets

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.listen()
        with pytest.raises(RuntimeError, match=f"port {port} on 127.0.0.1 is busy"):
            MeshcatLive(f"tcp://127.0.0.1:{port}")
    with pytest.raises(ValueError, match="loopback only"):
        MeshcatLive("tcp://0.0.0.0:6000")
    assert port_is_free(port)
    live = MeshcatLive(f"tcp://127.0.0.1:{port}", max_fps=1e6)
    try:
        assert live.url.startswith("http://127.0.0.1:")
        meta = json.loads(str(rollout["meta"]))
        scene = G1Scene(live, meta["body_names"], meta["foot_body_index"], ["sneaker", "barefoot"],
                        ["flat", "wood"], lane_offsets(WORLDS, SceneConfig(), 3.0))  # fmt: skip
        for t in range(3):
            live.begin_frame(t * 0.02)
            scene.draw(rollout["body_q"][t], rollout["foot_pos"][t], rollout["grf"][t], rollout["contact"][t])
            live.end_frame()
        cmds = read_static_page(live.visualizer.window.get_scene())  # the server's copy of the scene
        paths = {c["path"] for c in cmds if c["type"] == "set_object"}
        assert {"/world/g1/robot/pelvis/0", "/world/g1/robot/pelvis/1", "/world/g1/footwear/sneaker/left/0",
                "/world/g1/grf/true/3", "/world/g1/contact/0"} <= paths  # fmt: skip
        moved = [c for c in cmds if c["type"] == "set_transform" and c["path"] == "/world/g1/robot/pelvis/1"]
        np.testing.assert_allclose(np.array(moved[-1]["matrix"]).reshape(4, 4).T[:3, 3],
                                   rollout["body_q"][2, 1, 0, :3] + scene.offsets[1], atol=1e-5)  # fmt: skip
    finally:
        live.close()
    assert port_is_free(port)


def test_errors_are_clear(rollout, tmp_path):
    html = tmp_path / "x.html"
    with pytest.raises(ValueError, match="index 2 out of range: the rollout has 2 worlds"):
        write_rollout_html(rollout, html, worlds=[0, 2])
    no_meta = {k: v for k, v in rollout.items() if k != "meta"}
    with pytest.raises(ValueError, match="no 'meta'"):
        write_rollout_html(no_meta, html)
    with pytest.raises(ValueError, match="missing array 'body_q'"):
        write_rollout_html({k: v for k, v in rollout.items() if k != "body_q"}, html)
    with pytest.raises(ValueError, match="max_frames"):
        write_rollout_html(rollout, html, max_frames=1)
    with pytest.raises(ValueError, match="SceneConfig.grf_scale"):
        SceneConfig(grf_scale=-1.0)
    with pytest.raises(ValueError, match="mode"):
        ViewerMeshcat(mode="video")
    assert not html.exists()


def test_unknown_footwear_falls_back_to_bare_foot(rollout, tmp_path):
    meta = json.loads(str(rollout["meta"]))
    meta["footwear"] = ["moon_boot", "barefoot"]
    with pytest.warns(UserWarning, match="moon_boot"):
        write_rollout_html(rollout, tmp_path / "x.html", meta=meta, max_frames=5)
    objects = {c["path"] for c in read_static_page((tmp_path / "x.html").read_text()) if c["type"] == "set_object"}
    assert not any(p.startswith("/world/g1/footwear") for p in objects)
    assert "/world/g1/robot/left_ankle_roll_link" in objects


def test_missing_footwear_module_falls_back_with_a_warning(monkeypatch):
    import sys

    from quietwalk_warp.viz.g1_meshes import footwear_meshes

    footwear_meshes.cache_clear()
    monkeypatch.setitem(sys.modules, "quietwalk_warp.assets.footwear", None)  # import fails
    try:
        with pytest.warns(UserWarning, match="footwear module unavailable"):
            assert footwear_meshes("sneaker", "left") is None
    finally:
        footwear_meshes.cache_clear()


def _view_args(*argv):
    from quietwalk_warp.viz import commands

    parser = argparse.ArgumentParser(prog="quietwalk")
    commands.register(parser.add_subparsers(dest="command"))
    return parser.parse_args(["view", *argv])


def test_view_command(rollout, tmp_path, capsys):
    from quietwalk_warp.io import atomic_savez

    npz = atomic_savez(tmp_path / "r.rollout.npz", **rollout)
    out = tmp_path / "r.html"
    args = _view_args(str(npz), "--html", str(out), "--worlds", "1", "--max-frames", "10")
    assert args.func(args) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["worlds"] == [1] and info["frames"] <= 10 and out.stat().st_size == info["bytes"]
    with pytest.raises(FileNotFoundError, match="rollout not found"):
        args = _view_args(str(tmp_path / "missing.npz"), "--html", str(out))
        args.func(args)
    with pytest.raises(ValueError, match="out of range"):
        args = _view_args(str(npz), "--html", str(out), "--worlds", "0,5")
        args.func(args)
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(ValueError, match="missing 'meta'"):
        args = _view_args(str(bad), "--html", str(out))
        args.func(args)


def test_g1_live_viewer_from_an_env(rollout):
    """The live viewer reads the env's torch views (a stand-in env here) and sends frames from its thread."""
    import time
    from types import SimpleNamespace

    import torch

    from quietwalk_warp.viz.g1_scene import G1LiveViewer
    from quietwalk_warp.viz.meshcat_scene import read_static_page

    meta = json.loads(str(rollout["meta"]))
    tensors = {k: torch.as_tensor(rollout[k][0]) for k in ("body_q", "foot_pos", "grf_mean", "contact")}
    env = SimpleNamespace(num_envs=WORLDS, dt=0.02, footwear=["sneaker", "barefoot"], surface=["flat", "wood"],
                          sim=SimpleNamespace(body_names=meta["body_names"], foot_body=meta["foot_body_index"]),
                          cfg=SimpleNamespace(mjcf=None), body_poses=tensors["body_q"], sole_pos=tensors["foot_pos"],
                          grf_mean=tensors["grf_mean"], contact=tensors["contact"])  # fmt: skip
    with pytest.raises(ValueError, match="out of range"):
        G1LiveViewer(env, worlds=[3])
    live = G1LiveViewer(env, worlds=[1], max_fps=1e6)
    try:
        for t in range(5):
            env.body_poses.copy_(torch.as_tensor(rollout["body_q"][t]))
            assert live.update()
            time.sleep(0.2)  # let the sender thread catch up (newest frame wins otherwise)
        assert live.flush()  # the socket is the sender thread's until it is idle
        cmds = read_static_page(live.viewer.visualizer.window.get_scene())
        moved = [c for c in cmds if c["type"] == "set_transform" and c["path"] == "/world/g1/robot/pelvis/0"]
        np.testing.assert_allclose(np.array(moved[-1]["matrix"]).reshape(4, 4).T[:3, 3],
                                   rollout["body_q"][4, 1, 0, :3] + live.scene.offsets[0], atol=1e-5)  # fmt: skip
        assert live.error is None
    finally:
        live.close()


def test_viewer_flags_cost_nothing_when_off():
    from quietwalk_warp.viz.commands import add_viewer_arguments, live_viewer_from_args

    parser = argparse.ArgumentParser()
    add_viewer_arguments(parser)
    args = parser.parse_args([])
    assert args.viewer == "none" and live_viewer_from_args(args, env=None) is None
    assert parser.parse_args(["--viewer", "meshcat", "--zmq-url", "tcp://127.0.0.1:6001"]).viewer == "meshcat"
