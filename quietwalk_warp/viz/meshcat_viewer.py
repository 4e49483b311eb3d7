"""``ViewerMeshcat``: a Newton ``ViewerBase`` backend on meshcat, live (loopback server) or recording (one HTML page).

Any Newton example can use it::

    viewer = ViewerMeshcat(mode="record")          # or mode="live" (prints the page URL; viewer.url)
    viewer.set_model(model)
    for k in range(steps):
        viewer.begin_frame(k * dt); viewer.log_state(state); viewer.end_frame()
    viewer.save_html("out.html")

Mapping: ``log_mesh`` registers a prototype (decimated above ``max_mesh_faces``); ``log_instances`` draws it under
its name, one child per instance. Live: one meshcat object per instance, ``set_transform`` per frame (at most
``max_fps`` frames a second are sent, the others cost nothing); ``log_lines``/``log_points`` send one line/point
object per frame. Recording: one :class:`~.meshcat_scene.InstancedGroup` per batch (the geometry once, whatever the
instance count), position/quaternion/scale/colour tracks per instance (typed arrays, keys dropped where linear
interpolation is within tolerance); lines, arrows and points become pooled cylinders/arrows/spheres; at most
``max_frames`` frames are kept (when full, every other frame is dropped and the sampling stride doubles).
``log_array``/``log_scalar``/``apply_forces`` do nothing. The G1 rollout page (:func:`write_rollout_html`) is
built on this class.
"""

from __future__ import annotations

import time as _time
from typing import Any

import numpy as np
import warp as wp

from newton.viewer import ViewerBase

from .meshcat_scene import (
    InstancedGroup, OfflineWindow, TrackAnimation, continuous_quaternions, quat_from_z, reduce_keys, rgb_int,
    start_loopback_server, track, transform_matrices,
)  # fmt: skip

ROOT = "/world"
"""meshcat path under which everything the viewer logs is drawn (shifted so that the camera pivot is the origin)."""
HIDDEN_SCALE = 1e-5
"""Scale of an instance that is not drawn in a recorded frame."""
_IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0])


def _np(a) -> np.ndarray | None:
    if a is None:
        return None
    return a.numpy() if hasattr(a, "numpy") else np.asarray(a)


def _colors(colors, k: int, default=(0.7, 0.7, 0.7)) -> np.ndarray:
    """(k, 3) colours from an array, a single (r, g, b) or None."""
    c = _np(colors)
    if c is None or c.size == 0:
        c = np.asarray(default, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    if c.ndim == 1 and c.size == 3:
        return np.tile(c, (k, 1))
    if c.ndim == 1:  # scalars: grey levels
        return np.repeat(c[:k, None], 3, axis=1)
    return c.reshape(-1, 3)[:k]


def unit_arrow(shaft_radius: float = 0.5, head_radius: float = 1.0, head_length: float = 0.25, sections: int = 12):
    """Arrow mesh from the origin along +z, length 1: ``(vertices (V, 3), faces (F, 3))``."""
    import trimesh

    shaft = trimesh.creation.cylinder(radius=shaft_radius, height=1.0 - head_length, sections=sections)
    shaft.apply_translation([0.0, 0.0, (1.0 - head_length) / 2])
    head = trimesh.creation.cone(radius=head_radius, height=head_length, sections=sections)
    head.apply_translation([0.0, 0.0, 1.0 - head_length])
    m = trimesh.util.concatenate([shaft, head])
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.int32)


def _prototypes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    line = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=8)
    line.apply_translation([0.0, 0.0, 0.5])
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    return {
        "__box__": (np.asarray(box.vertices, np.float32), np.asarray(box.faces, np.int32)),
        "__sphere__": (np.asarray(sphere.vertices, np.float32), np.asarray(sphere.faces, np.int32)),
        "__line__": (np.asarray(line.vertices, np.float32), np.asarray(line.faces, np.int32)),
        "__arrow__": unit_arrow(),
    }


class _Batch:
    """Instances of one prototype under one path: recorded frames, or the live objects sent so far."""

    def __init__(self, path: str, mesh: str):
        self.path, self.mesh = path, mesh
        self.frames: dict[int, tuple[np.ndarray, ...]] = {}  # frame -> (pos (K,3), quat (K,4), scale (K,3), color)
        self.static: tuple[np.ndarray, ...] | None = None
        self.colors: np.ndarray | None = None
        self.live_count, self.live_colors, self.live_hidden = 0, None, False


class ViewerMeshcat(ViewerBase):
    """Newton viewer on meshcat (see the module docstring).

    Args:
        mode: ``"record"`` (offline scene; :meth:`save_html`) or ``"live"`` (meshcat's server on 127.0.0.1).
        zmq_url: live: ``None`` (first free port from 6000) or ``"tcp://127.0.0.1:PORT"`` (a busy port raises).
        max_frames: recording: frames kept at most (memory and page size stay bounded on long runs).
        record_every: recording: keep every k-th frame to begin with.
        max_fps: live: frames sent per second at most.
        max_mesh_faces: prototypes with more triangles are decimated (vertex clustering).
        background: (r, g, b) of the page background (uniform).
        show_grid: keep meshcat's 20 m grid at z = 0.
        autoplay: recording: start the animation when the page opens.
        tolerance: recording: keyframe reduction tolerance [m for positions, unit quaternion components, colour].
    """

    def __init__(self, *, mode: str = "record", zmq_url: str | None = None, max_frames: int = 500,
                 record_every: int = 1, max_fps: float = 30.0, max_mesh_faces: int = 20000,
                 background=(0.97, 0.97, 0.98), show_grid: bool = False, autoplay: bool = True,
                 tolerance: float = 1e-3):  # fmt: skip
        if mode not in ("record", "live"):
            raise ValueError(f"mode must be 'record' or 'live', got {mode!r}")
        for name, value, lo in (("max_frames", max_frames, 2), ("record_every", record_every, 1),
                                ("max_mesh_faces", max_mesh_faces, 12)):  # fmt: skip
            if not isinstance(value, (int, np.integer)) or value < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
        if not (np.isfinite(max_fps) and max_fps > 0):
            raise ValueError(f"max_fps must be > 0, got {max_fps}")
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance must be >= 0, got {tolerance}")
        super().__init__()
        self.mode, self.max_frames, self.max_fps = mode, int(max_frames), float(max_fps)
        self.max_mesh_faces, self.autoplay, self.tolerance = int(max_mesh_faces), bool(autoplay), float(tolerance)
        self._server = None
        if mode == "record":
            import meshcat

            self._vis = meshcat.Visualizer(window=OfflineWindow())
        else:
            self._vis, self._server = start_loopback_server(zmq_url)
        self._meshes: dict[str, tuple[np.ndarray, np.ndarray, tuple, float]] = {}
        for name, (v, f) in _prototypes().items():
            self._meshes[name] = (v, f, (0.7, 0.7, 0.7), 1.0, None)
        self._batches: dict[str, _Batch] = {}
        self._camera_targets: dict[int, np.ndarray] = {}
        self._times: list[float] = []
        self._stride, self._tick, self._frame, self._last_sent = int(record_every), 0, None, -np.inf
        self._vis["/Background"].set_property("top_color", list(map(float, background)))
        self._vis["/Background"].set_property("bottom_color", list(map(float, background)))
        if not show_grid:
            self._vis["/Grid"].set_property("visible", False)
        self._vis["/Axes"].set_property("visible", False)
        self.look_at((3.0, -2.5, 1.6), (0.0, 0.0, 0.5))

    # ------------------------------------------------------------------------------------------------ info
    @property
    def url(self) -> str | None:
        """Live: the page to open in a browser. Recording: None."""
        return self._vis.url() if self.mode == "live" else None

    @property
    def visualizer(self):
        """The underlying ``meshcat.Visualizer`` (add your own objects under other paths)."""
        return self._vis

    @property
    def frame_times(self) -> np.ndarray:
        """Recording: the times [s] of the frames kept."""
        return np.asarray(self._times, dtype=np.float64)

    def look_at(self, eye, target) -> None:
        """Place the camera at ``eye`` [m] orbiting around ``target`` [m] (world, z up).

        meshcat's orbit controls always pivot about the page origin, so the drawn world (everything under
        :data:`ROOT`) is shifted by ``-target`` and the camera placed at ``eye - target``.
        """
        eye, target = np.asarray(eye, np.float64), np.asarray(target, np.float64)
        d = eye - target
        self._vis[ROOT].set_transform(transform_matrices(-target, _IDENTITY_Q))
        # the camera node is rotated +90 deg about x (three.js y-up): world (x, y, z) -> (x, z, -y)
        self._vis["/Cameras/default/rotated/<object>"].set_property("position", [d[0], d[2], -d[1]])

    def log_camera_target(self, target) -> None:
        """Move the camera pivot to ``target`` [m] this frame (the camera keeps its offset from the pivot; recorded as
        an animation track of the world shift when recording)."""
        if self._skip():
            return
        target = np.asarray(target, dtype=np.float64).reshape(3)
        if self.mode == "live":
            self._vis[ROOT].set_transform(transform_matrices(-target, _IDENTITY_Q))
        elif getattr(self, "_in_frame", False):
            self._camera_targets[self._frame] = target

    def set_camera(self, pos, pitch: float | None = None, yaw: float | None = None):
        """Camera at ``pos`` [m] looking along (``pitch``, ``yaw``) [deg] (z up; yaw 0 = +x), pivot 2 m ahead."""
        p, y = np.radians(pitch or 0.0), np.radians(yaw or 0.0)
        pos = np.array([float(pos[0]), float(pos[1]), float(pos[2])])
        self.look_at(pos, pos + 2.0 * np.array([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), np.sin(p)]))

    # ------------------------------------------------------------------------------------------------ frames
    def begin_frame(self, time: float):
        super().begin_frame(time)
        if self.mode == "record":
            self._frame = None
            if self._tick % self._stride == 0:
                self._times.append(float(time))
                self._frame = len(self._times) - 1
        else:
            now = _time.perf_counter()
            self._frame = 0 if now - self._last_sent >= 1.0 / self.max_fps else None
            if self._frame is not None:
                self._last_sent = now
        self._in_frame = True

    def end_frame(self):
        self._in_frame = False
        self._tick += 1
        if self.mode == "record" and len(self._times) > self.max_frames:
            self._times = self._times[::2]
            for b in self._batches.values():
                b.frames = {k // 2: v for k, v in b.frames.items() if k % 2 == 0}
            self._camera_targets = {k // 2: v for k, v in self._camera_targets.items() if k % 2 == 0}
            self._stride *= 2

    @property
    def drawing(self) -> bool:
        """Inside a frame: whether this frame is drawn (recorded / sent); callers can skip their own work if not."""
        return not self._skip()

    def _skip(self) -> bool:
        """True when this frame is not drawn (cheap path)."""
        return getattr(self, "_in_frame", False) and self._frame is None

    # ------------------------------------------------------------------------------------------------ ViewerBase
    def log_mesh(self, name, points, indices, normals=None, uvs=None, texture=None, hidden=False,
                 backface_culling=True, color=None, roughness=None, metallic=None, dynamic=False, opacity=None,
                 vertex_colors=None):  # fmt: skip
        """Register a mesh prototype (``vertex_colors`` (V, 3) in [0, 1]: an extension of ViewerBase's signature;
        such meshes are not decimated)."""
        from .g1_meshes import cluster_decimate

        v = np.asarray(_np(points), dtype=np.float32).reshape(-1, 3)
        f = np.asarray(_np(indices), dtype=np.int64).reshape(-1, 3)
        vc = None if vertex_colors is None else np.asarray(vertex_colors, dtype=np.float64).reshape(len(v), 3)
        cell = 0.0
        if len(f) > self.max_mesh_faces and vc is None:
            cell = float(np.max(np.ptp(v, axis=0))) / 200.0
            while len(f) > self.max_mesh_faces and cell > 0:
                dv, df = cluster_decimate(v, f, cell)
                if len(df) <= self.max_mesh_faces or len(df) < 12:
                    v, f = dv, df
                    break
                cell *= 1.4
        self._meshes[self._qualify(name)] = (v, f.astype(np.int32), tuple(color or (0.7, 0.7, 0.7)),
                                             1.0 if opacity is None else float(opacity), vc)  # fmt: skip

    def log_instances(self, name, mesh, xforms, scales, colors, materials, hidden=False, opacities=None):
        name, mesh = self._qualify(name), self._qualify(mesh)
        b = self._batches.get(name)
        if b is None:
            b = self._batches[name] = _Batch(ROOT + name, mesh)
        if colors is not None:
            b.colors = np.asarray(_np(colors), dtype=np.float64).reshape(-1, 3)
        if self._skip() or xforms is None:
            return
        x = np.asarray(_np(xforms), dtype=np.float64).reshape(-1, 7)
        s = np.ones((len(x), 3)) if scales is None else np.asarray(_np(scales), dtype=np.float64).reshape(-1, 3)
        self._put(b, x[:, :3], x[:, 3:7], s, b.colors, hidden)

    def log_lines(self, name, starts, ends, colors, width: float = 0.01, hidden: bool = False):
        self._log_segments(self._qualify(name), "__line__", starts, ends, colors, 0.5 * width, hidden)

    def log_arrows(self, name, starts, ends, colors, width: float = 0.01, hidden: bool = False):
        self._log_segments(self._qualify(name), "__arrow__", starts, ends, colors, width, hidden)

    def log_points(self, name, points, radii=None, colors=None, hidden=False):
        name = self._qualify(name)
        if self._skip():
            return
        p = _np(points)
        if p is None or len(p) == 0:
            self._hide(name, "__sphere__")
            return
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        r = _np(radii)
        r = np.full(len(p), 0.01) if r is None else np.broadcast_to(np.asarray(r, np.float64).reshape(-1), (len(p),))
        b = self._batches.setdefault(name, _Batch(ROOT + name, "__sphere__"))
        self._put(b, p, np.tile(_IDENTITY_Q, (len(p), 1)), np.repeat(r[:, None], 3, 1), _colors(colors, len(p)), hidden)

    def log_array(self, name: str, array: wp.array[Any] | np.ndarray):
        pass

    def log_scalar(self, name: str, value, *, clear: bool = False, smoothing: int = 1):
        pass

    def apply_forces(self, state):
        pass

    def close(self):
        """Live: stop the meshcat server this viewer started."""
        if self._server is not None:
            self._vis.window.zmq_socket.close(linger=0)
            self._server.kill()
            self._server.wait()
            self._server = None

    # ------------------------------------------------------------------------------------------------ internals
    def _log_segments(self, name, mesh, starts, ends, colors, radius, hidden):
        if self._skip():
            return
        a, e = _np(starts), _np(ends)
        if a is None or e is None or len(a) == 0:
            self._hide(name, mesh)
            return
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(e, dtype=np.float64).reshape(-1, 3) - a
        length = np.linalg.norm(d, axis=1)
        s = np.stack([np.full_like(length, radius), np.full_like(length, radius), np.maximum(length, HIDDEN_SCALE)], 1)
        b = self._batches.setdefault(name, _Batch(ROOT + name, mesh))
        self._put(b, a, quat_from_z(d), s, _colors(colors, len(a)), hidden)

    def _hide(self, name: str, mesh: str) -> None:
        b = self._batches.get(name)
        if b is not None:
            self._put(b, np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), None, True)

    def _put(self, b: _Batch, pos, quat, scale, colors, hidden: bool) -> None:
        k = len(pos)
        col = None if colors is None else _colors(colors, k)
        if hidden:
            scale = np.full((k, 3), HIDDEN_SCALE)
        if self.mode == "live":
            self._send_live(b, pos, quat, scale, col, hidden)
        elif getattr(self, "_in_frame", False):
            b.frames[self._frame] = (pos.copy(), quat.copy(), scale.copy(), None if col is None else col.copy())
        else:
            b.static = (pos.copy(), quat.copy(), scale.copy(), None if col is None else col.copy())

    def _send_live(self, b: _Batch, pos, quat, scale, col, hidden: bool) -> None:
        import meshcat.geometry as mg

        vis = self._vis
        if hidden != b.live_hidden:
            vis[b.path].set_property("visible", not hidden)
            b.live_hidden = hidden
        if hidden:
            return
        v, f, color, opacity, vc = self._meshes[b.mesh]
        col = np.tile(color, (len(pos), 1)) if col is None else col
        for k in range(b.live_count, len(pos)):  # new instances
            vis[f"{b.path}/{k}"].set_object(mg.TriangularMeshGeometry(v, f, color=vc),
                                            mg.MeshPhongMaterial(color=rgb_int(col[k]), opacity=opacity,
                                                                 vertexColors=vc is not None))  # fmt: skip
        for k in range(len(pos), b.live_count):  # instances gone this frame
            vis[f"{b.path}/{k}"].set_transform(np.diag([HIDDEN_SCALE] * 3 + [1.0]))
        if b.live_colors is not None:
            n = min(len(pos), len(b.live_colors))
            for k in np.nonzero(np.any(np.abs(b.live_colors[:n] - col[:n]) > 1e-3, axis=1))[0]:
                vis[f"{b.path}/{k}"].set_property("color", [*map(float, col[k]), 1.0])
        b.live_count, b.live_colors = max(b.live_count, len(pos)), col.copy()
        for k, m in enumerate(transform_matrices(pos, quat, scale)):
            vis[f"{b.path}/{k}"].set_transform(m)

    # ------------------------------------------------------------------------------------------------ recording
    def _build_recording(self) -> TrackAnimation:
        times = self.frame_times
        anim = TrackAnimation()
        for b in self._batches.values():
            frames = sorted(b.frames.items()) or ([(0, b.static)] if b.static is not None else [])
            frames = [(i, fr) for i, fr in frames if len(fr[0])]
            if not frames or b.mesh not in self._meshes:
                continue
            v, f, color, opacity, vc = self._meshes[b.mesh]
            n_inst, n_t = max(len(fr[0]) for _, fr in frames), len(frames)
            P, Q = np.zeros((n_t, n_inst, 3)), np.tile(_IDENTITY_Q, (n_t, n_inst, 1))
            S, C = np.full((n_t, n_inst, 3), HIDDEN_SCALE), np.tile(np.asarray(color, np.float64), (n_t, n_inst, 1))
            for j, (_, (p, q, s, c)) in enumerate(frames):
                k = len(p)
                if j > 0:  # absent instances keep their last pose (fewer keys)
                    P[j], Q[j], C[j] = P[j - 1], Q[j - 1], C[j - 1]
                P[j, :k], Q[j, :k], S[j, :k] = p, q, s
                if c is not None:
                    C[j, :k] = c
            if np.all(S <= HIDDEN_SCALE):
                continue
            self._vis[b.path].set_object(InstancedGroup(v, f, C[0], transform_matrices(P[0], Q[0], S[0]), opacity,
                                                        vertex_colors=vc))  # fmt: skip
            if n_t < 2:
                continue
            t = times[[i for i, _ in frames]] if len(times) else np.arange(n_t, dtype=np.float64)
            Q = continuous_quaternions(Q)
            tracks = []
            for k in range(n_inst):
                props = (("position", "vector3", P[:, k]), ("quaternion", "quaternion", Q[:, k]),
                         ("scale", "vector3", S[:, k]), ("material.color", "color", C[:, k]))
                for prop, jstype, values in props:
                    if np.ptp(values, axis=0).max() > self.tolerance:
                        keep = reduce_keys(t, values, self.tolerance)
                        tracks.append(track(f"i{k}.{prop}", jstype, t[keep], values[keep]))
            anim.add(self._vis[b.path].path.lower(), tracks)
        if len(self._camera_targets) > 1:
            keys = sorted(self._camera_targets)
            t, p = times[keys], np.stack([self._camera_targets[k] for k in keys])
            keep = reduce_keys(t, p, self.tolerance)
            anim.add(self._vis[ROOT].path.lower(), [track(".position", "vector3", t[keep], -p[keep])])
        if anim.clips:
            self._vis.set_animation(anim, play=self.autoplay, repetitions=1)
        return anim

    def static_html(self) -> str:
        """Recording: the whole scene and animation as one self-contained HTML page."""
        if self.mode != "record":
            raise RuntimeError("static_html: only a recording viewer (mode='record') writes a page")
        self._build_recording()
        return self._vis.static_html()

    def save_html(self, path) -> Any:
        """Recording: write :meth:`static_html` to ``path`` atomically; returns the path."""
        from ..io import atomic_write_text

        return atomic_write_text(path, self.static_html())


def write_rollout_html(arrays: dict, path, worlds=None, max_frames: int = 500, **kwargs):
    """Write a rollout (``RolloutRecorder.arrays()`` or ``load_rollout(...)[0]`` + ``meta``) as one HTML page; see
    :func:`quietwalk_warp.viz.g1_scene.write_rollout_html`."""
    from .g1_scene import write_rollout_html as _write

    return _write(arrays, path, worlds=worlds, max_frames=max_frames, **kwargs)


class MeshcatLive(ViewerMeshcat):
    """A live viewer: meshcat's own server on 127.0.0.1 (``zmq_url=None`` or ``"tcp://127.0.0.1:PORT"``)."""

    def __init__(self, zmq_url: str | None = None, **kwargs):
        super().__init__(mode="live", zmq_url=zmq_url, **kwargs)
