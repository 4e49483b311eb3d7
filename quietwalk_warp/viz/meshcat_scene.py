"""Low-level meshcat pieces: an offline scene written as one self-contained HTML page, instanced mesh groups that
share one geometry, animation tracks as typed arrays with keyframe reduction, a loopback meshcat server.

Why not meshcat's own recording path: ``Visualizer.static_html()`` asks a running meshcat server (two TCP ports) for
the page, embeds every mesh once per object and stores animation keys as msgpack maps of float64. Here
:class:`OfflineWindow` stands in for meshcat's ``ViewerWindow`` (``meshcat.Visualizer(window=OfflineWindow())``, so
``vis.static_html()`` works without a server), :class:`InstancedGroup` draws K copies of a mesh from one geometry
(N worlds cost one robot's geometry) and :func:`track` packs times/values as ``Float32Array`` (4 bytes a number).
The page decodes its commands synchronously, in order, with the meshcat 0.3.2 viewer script (three.js r132).
"""

from __future__ import annotations

import base64
import socket
import uuid
from pathlib import Path
from urllib.parse import urlparse

import meshcat.geometry as mg
import numpy as np
import umsgpack

MESHCAT_JS = "viewer/dist/main.min.js"
_EXT_F32, _EXT_U16, _EXT_U32 = 0x17, 0x14, 0x16
_LOOPBACK = ("127.0.0.1", "localhost")


def _packb(data) -> bytes:
    return umsgpack.packb(data, force_float_precision="single")


def _f32(a) -> object:
    return umsgpack.Ext(_EXT_F32, np.ascontiguousarray(a, dtype="<f4").tobytes())


def _uid() -> str:
    return str(uuid.uuid4())


def rgb_int(color) -> int:
    """(r, g, b) in [0, 1] -> 0xRRGGBB."""
    c = np.clip(np.asarray(color, dtype=np.float64)[:3], 0.0, 1.0)
    r, g, b = (int(round(255 * x)) for x in c)
    return (r << 16) | (g << 8) | b


# ------------------------------------------------------------------------------------------------ offline scene
class OfflineWindow:
    """A stand-in for meshcat's ``ViewerWindow`` that keeps the scene in memory: no server, no ports.

    ``meshcat.Visualizer(window=OfflineWindow())`` then works as usual (``vis[path].set_object(...)``,
    ``set_transform``, ``set_property``, ``set_animation``, ``delete``) and ``vis.static_html()`` returns the page.
    """

    def __init__(self):
        self._nodes: dict[str, dict] = {}  # path -> {"object": bytes|None, "transform": bytes|None, "properties": []}
        self._animation: bytes | None = None
        self.web_url = None

    def _node(self, path: str) -> dict:
        return self._nodes.setdefault(path, {"object": None, "transform": None, "properties": []})

    def send(self, command) -> None:
        data = command.lower()
        kind, path = data["type"], data.get("path", "")
        packed = _packb(data)
        if kind == "set_object":
            node = self._node(path)
            node["object"], node["properties"] = packed, []
        elif kind == "set_transform":
            self._node(path)["transform"] = packed
        elif kind == "set_property":
            self._node(path)["properties"].append(packed)
        elif kind == "set_animation":
            self._animation = packed
        elif kind == "delete":
            for p in [p for p in self._nodes if p == path or p.startswith(path.rstrip("/") + "/")]:
                del self._nodes[p]
        else:
            raise ValueError(f"OfflineWindow: command {kind!r} needs a live meshcat server")

    def commands(self) -> list[bytes]:
        """The scene as msgpack commands, in the order the page replays them (animation last)."""
        out = []
        for node in self._nodes.values():
            out += [node["object"]] if node["object"] is not None else []
            out += node["properties"]
            out += [node["transform"]] if node["transform"] is not None else []
        return out + ([self._animation] if self._animation is not None else [])

    def get_scene(self) -> str:
        return static_page(self.commands())

    def close(self) -> None:
        pass


def static_page(commands: list[bytes], title: str = "QuietWalk meshcat") -> str:
    """One self-contained HTML page: the meshcat viewer script and ``commands`` (decoded synchronously, in order)."""
    import meshcat

    js = (Path(meshcat.__file__).parent / MESHCAT_JS).read_text()
    calls = "\n".join(f'_qw("{base64.b64encode(c).decode("ascii")}");' for c in commands)
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
function _qw(b64) {{
  const s = atob(b64), a = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
  viewer.handle_command_bytearray(a);
}}
{calls}
</script>
</body>
</html>
"""


def read_static_page(html: str) -> list[dict]:
    """Decode the commands of a page written by :func:`static_page` or by meshcat's server (``get_scene``), in
    order (for tests and inspection)."""
    import re

    found = re.findall(r'_qw\("([A-Za-z0-9+/=]*)"\);|octet-binary;base64,([A-Za-z0-9+/=]*)"', html)
    return [umsgpack.unpackb(base64.b64decode(a or b)) for a, b in found]


# ------------------------------------------------------------------------------------------------ objects
def _geometry_json(vertices: np.ndarray, faces: np.ndarray, vertex_colors: np.ndarray | None = None) -> dict:
    v = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    f = np.asarray(faces).reshape(-1, 3)
    if len(v) < 65536:
        index = {"itemSize": 1, "type": "Uint16Array", "normalized": False,
                 "array": umsgpack.Ext(_EXT_U16, np.ascontiguousarray(f, dtype="<u2").tobytes())}  # fmt: skip
    else:
        index = {"itemSize": 1, "type": "Uint32Array", "normalized": False,
                 "array": umsgpack.Ext(_EXT_U32, np.ascontiguousarray(f, dtype="<u4").tobytes())}  # fmt: skip
    attributes = {"position": {"itemSize": 3, "type": "Float32Array", "normalized": False, "array": _f32(v)}}
    if vertex_colors is not None:  # 3 bytes a vertex (normalized Uint8)
        c = np.clip(np.round(np.asarray(vertex_colors, dtype=np.float64).reshape(-1, 3) * 255), 0, 255)
        attributes["color"] = {"itemSize": 3, "type": "Uint8Array", "normalized": True,
                               "array": umsgpack.Ext(0x12, c.astype(np.uint8).tobytes())}  # fmt: skip
    return {"uuid": _uid(), "type": "BufferGeometry", "data": {"attributes": attributes, "index": index}}


def _material_json(color, opacity: float = 1.0, flat: bool = True, vertex_colors: bool = False) -> dict:
    return {"uuid": _uid(), "type": "MeshPhongMaterial", "color": rgb_int(color), "flatShading": bool(flat),
            "shininess": 15, "side": 2, "transparent": bool(opacity < 1.0), "opacity": float(opacity),
            "vertexColors": bool(vertex_colors)}  # fmt: skip


class InstancedGroup(mg.Object):
    """A meshcat object: a Group of ``K`` meshes ``i0 .. i{K-1}`` sharing one geometry, each with its own material
    colour (K, 3) and initial 4x4 transform (K, 4, 4); tracks named ``i{k}.position`` etc. animate them. Optional
    ``vertex_colors`` (V, 3) in [0, 1] are multiplied by each instance's colour."""

    def __init__(self, vertices, faces, colors, matrices, opacity: float = 1.0, flat: bool = True,
                 vertex_colors=None):  # fmt: skip
        self.uuid = _uid()  # meshcat Object without a geometry/material pair: lower() writes the whole group
        self.vertices, self.faces, self.vertex_colors = vertices, faces, vertex_colors
        self.matrices = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        self.colors = np.broadcast_to(np.asarray(colors, dtype=np.float64).reshape(-1, 3), (len(self.matrices), 3))
        self.opacity, self.flat = float(opacity), bool(flat)

    def lower(self):
        geom = _geometry_json(self.vertices, self.faces, self.vertex_colors)
        materials, children = [], []
        for k, mat in enumerate(self.matrices):
            m = _material_json(self.colors[k], self.opacity, self.flat, self.vertex_colors is not None)
            materials.append(m)
            children.append({"uuid": _uid(), "type": "Mesh", "name": f"i{k}", "geometry": geom["uuid"],
                             "material": m["uuid"], "matrix": mat.T.ravel().tolist()})  # fmt: skip
        group = {"uuid": self.uuid, "type": "Group", "matrix": np.eye(4).ravel().tolist(), "children": children}
        return {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [geom], "materials": materials,
                "object": group}  # fmt: skip


# ------------------------------------------------------------------------------------------------ animation
def track(name: str, jstype: str, times: np.ndarray, values: np.ndarray) -> dict:
    """A three.js keyframe track (``KeyframeTrack.parse`` JSON) with Float32Array ``times`` [s] and flat ``values``."""
    return {"name": name, "type": jstype, "times": _f32(times), "values": _f32(np.asarray(values).ravel())}


class TrackAnimation:
    """Clips of typed-array tracks, one per meshcat path; ``vis.set_animation(anim)`` sends them (times in seconds)."""

    def __init__(self):
        self.clips: dict[str, list[dict]] = {}

    def add(self, path: str, tracks: list[dict]) -> None:
        if tracks:
            self.clips.setdefault(path, []).extend(tracks)

    def num_tracks(self) -> int:
        return sum(len(t) for t in self.clips.values())

    def lower(self) -> list[dict]:
        return [{"path": p, "clip": {"fps": 1.0, "name": "default", "tracks": t}} for p, t in self.clips.items()]


def reduce_keys(times: np.ndarray, values: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the keys to keep so that linear interpolation between kept keys stays within ``tol`` (max abs,
    per component) of every dropped key. First and last keys are always kept. ``values`` (T, D)."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    n = len(t)
    if n <= 2:
        return np.arange(n)

    def ok(a: int, b: int) -> bool:
        if b - a < 2:
            return True
        w = ((t[a + 1 : b] - t[a]) / (t[b] - t[a]))[:, None]
        return bool(np.abs(v[a] + w * (v[b] - v[a]) - v[a + 1 : b]).max() <= tol)

    keep, a = [0], 0
    while a < n - 1:
        good, step = a + 1, 1
        while good + step < n and ok(a, good + step):  # grow the segment geometrically ...
            good += step
            step *= 2
        bad = min(good + step, n)
        while bad - good > 1:  # ... then bisect between the last good end and the first bad one
            mid = (good + bad) // 2
            if ok(a, mid):
                good = mid
            else:
                bad = mid
        keep.append(good)
        a = good
    return np.asarray(keep)


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so consecutive quaternions (T, ..., 4) lie in the same hemisphere."""
    q = np.array(q, dtype=np.float64)
    for k in range(1, len(q)):
        flip = np.sum(q[k] * q[k - 1], axis=-1) < 0
        q[k][flip] *= -1.0
    return q


# ------------------------------------------------------------------------------------------------ math helpers
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in (x, y, z, w) order."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=-1).reshape(q.shape[:-1] + (3, 3))  # fmt: skip


def transform_matrices(pos: np.ndarray, quat_xyzw: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """4x4 matrices (..., 4, 4) of position (..., 3), quaternion xyzw (..., 4) and optional scale (..., 3)."""
    pos = np.asarray(pos, dtype=np.float64)
    m = np.zeros(pos.shape[:-1] + (4, 4))
    r = quat_to_matrix(quat_xyzw)
    m[..., :3, :3] = r if scale is None else r * np.asarray(scale, dtype=np.float64)[..., None, :]
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m


def quat_from_z(direction: np.ndarray) -> np.ndarray:
    """Quaternions xyzw (..., 4) rotating +z onto each (..., 3) direction (identity for zero vectors)."""
    d = np.asarray(direction, dtype=np.float64)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.where(n > 1e-12, d / np.maximum(n, 1e-12), [0.0, 0.0, 1.0])
    axis = np.stack([-u[..., 1], u[..., 0], np.zeros_like(u[..., 0])], axis=-1)  # z x u
    w = 1.0 + u[..., 2:3]
    q = np.concatenate([axis, w], axis=-1)
    flip = w[..., 0] < 1e-9  # u = -z: rotate pi about x
    q[flip] = [1.0, 0.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# ------------------------------------------------------------------------------------------------ live server
def parse_loopback_url(zmq_url: str) -> int:
    """The port of a ``tcp://127.0.0.1:PORT`` meshcat zmq URL; anything not on loopback raises ValueError."""
    u = urlparse(zmq_url)
    if u.scheme != "tcp" or u.hostname not in _LOOPBACK or u.port is None:
        raise ValueError(f"zmq_url: expected tcp://127.0.0.1:PORT (loopback only), got {zmq_url!r}")
    return int(u.port)


def port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether ``host:port`` can be bound, as meshcat's server binds it (SO_REUSEADDR: a listener blocks it, a
    closed connection's TIME_WAIT does not)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def start_loopback_server(zmq_url: str | None = None, timeout_s: float = 30.0):
    """Start meshcat's own server (zmq + web page) on 127.0.0.1 and connect a ``meshcat.Visualizer`` to it.

    Args:
        zmq_url: ``None`` (meshcat picks the first free port from 6000) or ``tcp://127.0.0.1:PORT``.
        timeout_s: replies from the server slower than this raise instead of hanging.

    Returns:
        ``(visualizer, server_process)``; the page is at ``visualizer.url()``.

    Raises:
        ValueError: a URL not on loopback. RuntimeError: a busy port (named) or a server that does not start.
    """
    import meshcat
    import zmq
    from meshcat.visualizer import ViewerWindow

    if zmq_url is not None:
        port = parse_loopback_url(zmq_url)
        if not port_is_free(port):
            raise RuntimeError(
                f"meshcat: port {port} on 127.0.0.1 is busy (another meshcat server or program listens there); "
                f"stop it or pass another tcp://127.0.0.1:PORT"
            )
        zmq_url = f"tcp://127.0.0.1:{port}"
    try:
        window = ViewerWindow(zmq_url=zmq_url, start_server=True, server_args=[])
    except RuntimeError as e:
        raise RuntimeError(f"meshcat: the server did not start on {zmq_url or 'tcp://127.0.0.1:6000+'}: {e}") from e
    window.zmq_socket.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
    window.zmq_socket.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
    window.zmq_socket.setsockopt(zmq.LINGER, 0)
    return meshcat.Visualizer(window=window), window.server_proc
