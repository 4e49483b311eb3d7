"""The G1 footwear-contact scene: robot links, shoes per world, ground lanes coloured by surface, per-foot GRF arrows
(true and, when present, predicted side by side), contact points; recorded to HTML or shown live.

* :func:`write_rollout_html` — a rollout (``RolloutRecorder.arrays()`` or ``load_rollout``) as one self-contained
  meshcat page with an animation at the rollout's playback rate (at most ``max_frames`` frames).
* :class:`G1LiveViewer` — the same scene on a loopback meshcat server, updated from a running ``G1Env``.

Drawn through :class:`~.meshcat_viewer.ViewerMeshcat` (``log_mesh``/``log_instances``/``log_arrows``/``log_points``).
Worlds are laid out in lanes along y (``lane_spacing``), ``worlds_per_row`` lanes a row, rows along x; each world is
shifted so that it starts at its lane's origin.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .g1_meshes import footwear_meshes, g1_link_meshes
from .meshcat_scene import quat_to_matrix
from .meshcat_viewer import HIDDEN_SCALE, ViewerMeshcat

SURFACE_COLORS = {"flat": (0.80, 0.80, 0.78), "concrete": (0.80, 0.80, 0.78), "wood": (0.74, 0.58, 0.38),
                  "carpet": (0.62, 0.36, 0.36), "yoga_mat": (0.45, 0.62, 0.78)}  # fmt: skip
"""Ground colour per surface name (others: light grey)."""
PRED_COLOR = (0.2, 0.35, 0.95)
CONTACT_COLOR = (1.0, 0.55, 0.0)


@dataclass
class SceneConfig:
    """What the scene draws and how; validated on construction (``ValueError`` naming the field)."""

    grf_scale: float = 0.001
    """Arrow length per newton of vertical GRF [m/N] (1 mm/N: body weight ~0.33 m)."""
    grf_key: str = "grf_mean"
    """Rollout array drawn as the true GRF: ``grf_mean``, ``grf_max`` or ``grf`` (last substep)."""
    grf_color_max: float = 600.0
    """Force [N] drawn fully red (green at 0 N, yellow at half)."""
    arrow_radius: float = 0.012
    """Arrow shaft radius [m] (head twice as wide)."""
    arrow_offset: float = 0.09
    """Arrows stand this far [m] outside each sole centre (along the foot's lateral axis), clear of the leg."""
    pred_offset: float = 0.05
    """Predicted-GRF arrow: a further offset [m] outward beside the true one."""
    contact_radius: float = 0.1
    """Radius [m] of the contact disc drawn on the ground under a foot in contact."""
    ground_z: float = 0.0
    """Ground height [m]: contact discs and GRF arrows start there, under the sole centre."""
    lane_spacing: float = 1.2
    """Distance [m] between neighbouring worlds (lanes along y)."""
    worlds_per_row: int = 8
    """Lanes per row; more worlds start another row further along x."""
    mesh_cell: float = 0.005
    """Mesh decimation cell [m] (vertex clustering); 0 keeps the full meshes."""

    def __post_init__(self):
        for name in ("grf_scale", "grf_color_max", "arrow_radius", "contact_radius", "lane_spacing"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SceneConfig.{name} must be a finite number > 0, got {v!r}")
        for name in ("arrow_offset", "pred_offset", "ground_z"):
            if not (isinstance(getattr(self, name), (int, float)) and math.isfinite(getattr(self, name))):
                raise ValueError(f"SceneConfig.{name} must be a finite number, got {getattr(self, name)!r}")
        if not (math.isfinite(self.mesh_cell) and self.mesh_cell >= 0):
            raise ValueError(f"SceneConfig.mesh_cell must be >= 0 [m], got {self.mesh_cell!r}")
        if self.grf_key not in ("grf_mean", "grf_max", "grf"):
            raise ValueError(f"SceneConfig.grf_key must be grf_mean, grf_max or grf, got {self.grf_key!r}")
        if not (isinstance(self.worlds_per_row, int) and self.worlds_per_row >= 1):
            raise ValueError(f"SceneConfig.worlds_per_row must be an integer >= 1, got {self.worlds_per_row!r}")


def grf_colors(force: np.ndarray, force_max: float) -> np.ndarray:
    """Colours (..., 3) green -> yellow -> red for forces (...) [N] from 0 to ``force_max``."""
    u = np.clip(np.asarray(force, dtype=np.float64) / force_max, 0.0, 1.0)[..., None]
    green, yellow, red = np.array([0.1, 0.75, 0.2]), np.array([0.95, 0.85, 0.1]), np.array([0.9, 0.1, 0.1])
    return np.where(u < 0.5, green + (yellow - green) * (2 * u), yellow + (red - yellow) * (2 * u - 1))


class G1Scene:
    """Draws K G1 worlds into a :class:`ViewerMeshcat`; call :meth:`draw` once per frame (inside begin/end_frame).

    Args:
        viewer: the viewer (recording or live).
        body_names: the B body names in ``body_q`` order; foot_body_index: [left, right] indices into them.
        footwear, surface: one name per drawn world. lanes: (K, 3) [m] where each world is drawn.
        starts: (K, 3) [m] each world's start position (subtracted; default 0).
        ground_x: (x_min, x_max) [m] of the ground lanes, relative to the lane origins.
        follow: the camera pivot follows the robots (the view angle and distance stay the user's).
    """

    PIVOT_Z = 0.55
    """Camera pivot height [m]."""

    def __init__(self, viewer: ViewerMeshcat, body_names, foot_body_index, footwear, surface, lanes, starts=None,
                 ground_x=(-1.0, 3.0), cfg: SceneConfig | None = None, mjcf: str | None = None,
                 follow: bool = True):  # fmt: skip
        self.viewer, self.cfg, self.follow = viewer, cfg or SceneConfig(), bool(follow)
        self.lanes = np.asarray(lanes, dtype=np.float64).reshape(-1, 3)
        k = len(self.lanes)
        self.offsets = self.lanes - (0.0 if starts is None else np.asarray(starts, dtype=np.float64).reshape(k, 3))
        if len(footwear) != k or len(surface) != k:
            raise ValueError(f"footwear/surface: expected {k} names each, got {len(footwear)}/{len(surface)}")
        self.foot_body_index = [int(i) for i in foot_body_index]
        meshes = g1_link_meshes(mjcf, self.cfg.mesh_cell)
        self.batches: list[tuple[str, int, np.ndarray]] = []  # (batch path, body index, world rows)
        for b, body in enumerate(body_names):
            parts = list(meshes.get(body, ()))
            if not parts:
                continue
            self._add(f"/g1/robot/{body}", parts, b, np.arange(k))
        for side, b in zip(("left", "right"), self.foot_body_index):  # shoes on the worlds that wear them
            for name in sorted(set(footwear)):
                shoe = footwear_meshes(name, side, self.cfg.mesh_cell, mjcf)
                if shoe:
                    rows = np.flatnonzero(np.asarray(footwear) == name)
                    self._add(f"/g1/footwear/{name}/{side}", list(shoe), b, rows)
        import trimesh

        disc = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=24)
        self.viewer.log_mesh("/g1/contact/mesh", disc.vertices, disc.faces, color=CONTACT_COLOR, opacity=0.7)
        self._draw_ground(surface, ground_x)

    def _add(self, path: str, parts: list, body: int, rows: np.ndarray) -> None:
        """One batch: the parts (LinkMesh) merged into one mesh with vertex colours, one instance per world row."""
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        v = np.concatenate([p.vertices for p in parts])
        f = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])
        c = np.concatenate([np.tile(p.color, (len(p.vertices), 1)) for p in parts])
        self.viewer.log_mesh(path + "/mesh", v, f, color=(1.0, 1.0, 1.0), vertex_colors=c)
        self.batches.append((path, body, rows))

    def _draw_ground(self, surface, ground_x) -> None:
        x0, x1 = float(ground_x[0]) - 1.0, float(ground_x[1]) + 1.0
        w, thick = self.cfg.lane_spacing, 0.02
        pos = self.lanes + np.array([(x0 + x1) / 2, 0.0, -thick / 2])
        scale = np.tile([x1 - x0, w * 0.98, thick], (len(pos), 1))
        colors = np.array([SURFACE_COLORS.get(s, (0.82, 0.82, 0.82)) for s in surface])
        xforms = np.concatenate([pos, np.tile([0.0, 0.0, 0.0, 1.0], (len(pos), 1))], axis=1)
        self.viewer.log_instances("/g1/ground", "__box__", xforms, scale, colors, None)

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """A view of all worlds from the front right, above the robots' hips; returns ``(eye, target)`` [m]."""
        lo, hi = self.lanes.min(0), self.lanes.max(0)
        target = self.lanes.mean(0) + np.array([0.0, 0.0, self.PIVOT_Z])
        span = max(float(np.max(hi - lo)), 1.0)
        eye = target + np.array([1.6, -1.3, 0.5]) * (0.4 + 0.35 * span)
        self.viewer.look_at(eye, target)
        return eye, target

    def draw(self, body_q, foot_pos, grf, contact, grf_pred=None) -> None:
        """One frame. body_q (K, B, 7) [m, xyzw]; foot_pos (K, 2, 3) [m]; grf (K, 2) [N]; contact (K, 2) bool;
        grf_pred (K, 2) [N] or None."""
        v, cfg, off = self.viewer, self.cfg, self.offsets
        body_q = np.asarray(body_q, dtype=np.float64)
        for path, b, rows in self.batches:
            x = body_q[rows, b].copy()
            x[:, :3] += off[rows]
            v.log_instances(path, path + "/mesh", x, None, None, None)
        start = (np.asarray(foot_pos, dtype=np.float64) + off[:, None, :]).reshape(-1, 3)
        start[:, 2] = cfg.ground_z + 0.003  # on the ground under the sole centre
        # outward (+y of the left foot, -y of the right foot), in the ground plane
        lateral = quat_to_matrix(body_q[:, self.foot_body_index, 3:7])[..., :, 1] * np.array([1.0, -1.0])[None, :, None]
        lateral[..., 2] = 0.0
        lateral = (lateral / np.maximum(np.linalg.norm(lateral, axis=-1, keepdims=True), 1e-9)).reshape(-1, 3)
        f = np.maximum(np.asarray(grf, dtype=np.float64), 0.0).reshape(-1, 1)
        up = np.array([0.0, 0.0, 1.0])
        s1 = start + lateral * cfg.arrow_offset
        v.log_arrows("/g1/grf/true", s1, s1 + f * cfg.grf_scale * up, grf_colors(f[:, 0], cfg.grf_color_max),
                     width=2 * cfg.arrow_radius)  # fmt: skip
        if grf_pred is not None:
            fp = np.maximum(np.asarray(grf_pred, dtype=np.float64), 0.0).reshape(-1, 1)
            s2 = s1 + lateral * cfg.pred_offset
            v.log_arrows("/g1/grf/pred", s2, s2 + fp * cfg.grf_scale * up, PRED_COLOR, width=2 * cfg.arrow_radius)
        c = np.asarray(contact, dtype=bool).reshape(-1, 1)
        disc = np.where(c, [cfg.contact_radius, cfg.contact_radius, 0.004], HIDDEN_SCALE)
        xf = np.concatenate([start - [0.0, 0.0, 0.002], np.tile([0.0, 0.0, 0.0, 1.0], (len(start), 1))], axis=1)
        v.log_instances("/g1/contact", "/g1/contact/mesh", xf, disc, None, None)
        if self.follow:  # the camera pivot follows the worlds' mean pelvis position
            v.log_camera_target((body_q[:, 0, :3] + off).mean(0) * [1.0, 1.0, 0.0] + [0.0, 0.0, self.PIVOT_Z])


def lane_offsets(n: int, cfg: SceneConfig, row_length: float) -> np.ndarray:
    """(n, 3) lane origins [m]: ``worlds_per_row`` lanes along y, centred; rows ``row_length`` apart along x."""
    cols = min(n, cfg.worlds_per_row)
    j = np.arange(n)
    return np.stack([(j // cols) * row_length, (j % cols - (cols - 1) / 2) * cfg.lane_spacing, np.zeros(n)], 1)


def parse_worlds(worlds, num_worlds: int) -> list[int]:
    """World indices from None (all), a list or a ``"0,1,2"`` string; out-of-range indices raise ValueError."""
    if worlds is None:
        return list(range(num_worlds))
    if isinstance(worlds, str):
        try:
            worlds = [int(w) for w in worlds.split(",") if w.strip()]
        except ValueError:
            raise ValueError(f"worlds: expected comma-separated integers, got {worlds!r}") from None
    worlds = [int(w) for w in worlds]
    if not worlds:
        raise ValueError("worlds: empty selection")
    bad = [w for w in worlds if not 0 <= w < num_worlds]
    if bad:
        raise ValueError(f"worlds: index {bad[0]} out of range: the rollout has {num_worlds} worlds "
                         f"(0..{num_worlds - 1})")
    return worlds


def write_rollout_html(arrays: dict, path, worlds=None, max_frames: int = 500, meta: dict | None = None,
                       cfg: SceneConfig | None = None, mjcf: str | None = None,
                       autoplay: bool = True) -> dict:  # fmt: skip
    """Write a rollout as one self-contained HTML page (meshcat animation) a person can open offline and scrub.

    Args:
        arrays: rollout arrays (T, N, ...) as in docs/formats.md (``meta`` inside, or pass ``meta``).
        path: output ``.html`` (written atomically).
        worlds: rollout world indices to draw (None: all; a list or ``"0,1"``).
        max_frames: at most this many frames are kept (every k-th step; the page plays at the rollout's rate).
        cfg: scene options. mjcf: G1 MJCF for the meshes (default: ``meta["mjcf"]`` if it exists, else menagerie).

    Returns:
        ``{"path", "bytes", "frames", "stride", "worlds", "duration_s", "offsets" (K x 3 display shift [m]),
        "camera" ({"eye", "target"} [m])}``.

    Raises:
        ValueError: missing arrays or meta, inconsistent shapes, a world index out of range, bad options.
    """
    from pathlib import Path

    from ..io import atomic_write_text

    cfg = cfg or SceneConfig()
    if meta is None:
        if "meta" not in arrays:
            raise ValueError("rollout: no 'meta' (pass meta= or arrays from RolloutRecorder.arrays())")
        meta = json.loads(str(arrays["meta"]))
    for key in ("body_q", "foot_pos", "contact", cfg.grf_key):
        if key not in arrays:
            raise ValueError(f"rollout: missing array {key!r} (the viewer needs body_q, foot_pos, contact, "
                             f"{cfg.grf_key})")
    if not isinstance(max_frames, (int, np.integer)) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    body_q = np.asarray(arrays["body_q"])
    if body_q.ndim != 4 or body_q.shape[-1] != 7:
        raise ValueError(f"rollout: body_q must be (T, N, B, 7), got {body_q.shape}")
    n_t, n_w, n_b = body_q.shape[:3]
    names = list(meta.get("body_names") or [])
    if len(names) != n_b:
        raise ValueError(f"rollout: meta body_names has {len(names)} names, body_q has {n_b} bodies")
    sel = parse_worlds(worlds, n_w)
    dt = float(meta.get("dt", 0.02))
    stride = max(1, math.ceil(n_t / max_frames))
    steps = np.arange(0, n_t, stride)
    footwear = [(meta.get("footwear") or ["barefoot"] * n_w)[w] for w in sel]
    surface = [(meta.get("surface") or ["flat"] * n_w)[w] for w in sel]
    root = body_q[:, sel, 0, :3]  # pelvis path per world
    start_xy = np.concatenate([root[0, :, :2], np.zeros((len(sel), 1))], 1)
    rel_x = root[..., 0] - root[0, :, 0]
    ground_x = (float(rel_x.min()), float(rel_x.max()))
    lanes = lane_offsets(len(sel), cfg, ground_x[1] - ground_x[0] + 3.0)
    if mjcf is None and meta.get("mjcf") and Path(meta["mjcf"]).is_file():
        mjcf = meta["mjcf"]
    viewer = ViewerMeshcat(mode="record", max_frames=len(steps) + 1, autoplay=autoplay)
    feet = meta.get("foot_body_index") or [names.index("left_ankle_roll_link"), names.index("right_ankle_roll_link")]
    scene = G1Scene(viewer, names, feet, footwear, surface, lanes, start_xy, ground_x=ground_x, cfg=cfg, mjcf=mjcf)
    eye, target = scene.camera()
    pred = arrays.get("grf_pred")
    for t in steps:
        viewer.begin_frame(float(t) * dt)
        scene.draw(body_q[t, sel], arrays["foot_pos"][t, sel], arrays[cfg.grf_key][t, sel], arrays["contact"][t, sel],
                   None if pred is None else pred[t, sel])  # fmt: skip
        viewer.end_frame()
    from .legend import add_legend, legend_html

    legend = legend_html(grf_key=cfg.grf_key, grf_scale_mm_per_n=1e3 * cfg.grf_scale, grf_color_max=cfg.grf_color_max,
                         surfaces=surface, predicted=pred is not None)  # fmt: skip
    html = add_legend(viewer.static_html(), legend)
    out = atomic_write_text(path, html)
    return {"path": str(out), "bytes": len(html.encode()), "frames": len(steps), "stride": int(stride),
            "worlds": sel, "duration_s": float(steps[-1] * dt), "offsets": scene.offsets.tolist(),
            "camera": {"eye": eye.tolist(), "target": target.tolist()}}  # fmt: skip


class G1LiveViewer:
    """The scene on a loopback meshcat server, fed from a running ``G1Env`` (call :meth:`update` after each step).

    Cheap: :meth:`update` returns at once unless a frame is due (``max_fps``); a due frame copies a few KB from the
    device and hands them to a sender thread (the newest frame wins when the thread is busy), so the rollout never
    waits on meshcat. Nothing runs inside the env's captured graph: it reads the env's torch views between steps.

    Args:
        env: a ``G1Env``. worlds: env world indices to show. zmq_url: None or ``tcp://127.0.0.1:PORT``.
        threaded: send from a background thread (False: send in :meth:`update`).
    """

    def __init__(self, env, worlds=(0,), zmq_url: str | None = None, max_fps: float = 20.0,
                 cfg: SceneConfig | None = None, lane_length: float = 30.0, threaded: bool = True):  # fmt: skip
        import threading

        from .meshcat_viewer import MeshcatLive

        if not (math.isfinite(max_fps) and max_fps > 0):
            raise ValueError(f"max_fps must be > 0, got {max_fps}")
        self.env, self.cfg, self.max_fps = env, cfg or SceneConfig(), float(max_fps)
        self.worlds = parse_worlds(list(worlds), env.num_envs)
        self.viewer = MeshcatLive(zmq_url, max_fps=1e6)  # throttled here, before any device copy
        s = env.sim
        lanes = lane_offsets(len(self.worlds), self.cfg, lane_length + 3.0)
        starts = None  # each world drawn from its spawn (terrain tiles put worlds apart), an env without one at 0
        if getattr(env, "spawn_origin", None) is not None:
            xy = env.spawn_origin[self.worlds].detach().cpu().numpy()
            starts = np.concatenate([xy, np.zeros((len(self.worlds), 1))], 1)
        self.scene = G1Scene(self.viewer, s.body_names, s.foot_body, [env.footwear[w] for w in self.worlds],
                             [env.surface[w] for w in self.worlds], lanes, starts, ground_x=(-1.0, lane_length),
                             cfg=self.cfg, mjcf=str(env.cfg.mjcf) if env.cfg.mjcf else None)  # fmt: skip
        self.scene.camera()
        self._t, self._last, self.error = 0.0, -math.inf, None
        self._pending, self._cond, self._stop, self._drawing = None, threading.Condition(), False, False
        self._thread = threading.Thread(target=self._run, name="meshcat-live", daemon=True) if threaded else None
        if self._thread is not None:
            self._thread.start()

    @property
    def url(self) -> str:
        return self.viewer.url

    def update(self, grf_pred=None) -> bool:
        """Queue the env's current state if a frame is due; returns whether it was queued (or drawn)."""
        import time

        e = self.env
        self._t += e.dt
        now = time.perf_counter()
        if self.error is not None or now - self._last < 1.0 / self.max_fps:
            return False
        self._last = now
        w = self.worlds
        get = lambda t: t[w].detach().cpu().numpy()  # noqa: E731
        frame = (self._t, get(e.body_poses), get(e.sole_pos), get(getattr(e, self.cfg.grf_key)), get(e.contact),
                 None if grf_pred is None else get(grf_pred))  # fmt: skip
        if self._thread is None:
            self._draw(frame)
        else:
            with self._cond:
                self._pending = frame
                self._cond.notify()
        return True

    def _draw(self, frame) -> None:
        self.viewer.begin_frame(frame[0])
        self.scene.draw(*frame[1:])
        self.viewer.end_frame()

    def _run(self) -> None:
        import warnings

        while True:
            with self._cond:
                while self._pending is None and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                frame, self._pending, self._drawing = self._pending, None, True
            try:
                self._draw(frame)
            except Exception as exc:  # the server went away: stop drawing, keep the rollout going
                self.error = exc
                warnings.warn(f"meshcat live viewer stopped: {exc}", stacklevel=1)
                return
            finally:
                with self._cond:
                    self._drawing = False
                    self._cond.notify_all()

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until the sender thread has drawn every queued frame (at most ``timeout`` [s]); returns whether it
        has. The meshcat socket is not thread-safe: read the scene back (``viewer.visualizer.window.get_scene()``)
        only after this."""
        if self._thread is None:
            return True
        with self._cond:
            return self._cond.wait_for(lambda: (self._pending is None and not self._drawing) or self._stop
                                       or self.error is not None or not self._thread.is_alive(), timeout)

    def close(self) -> None:
        """Stop the sender thread and the meshcat server."""
        if self._thread is not None:
            with self._cond:
                self._stop = True
                self._cond.notify()
            self._thread.join(timeout=10.0)
        self.viewer.close()
