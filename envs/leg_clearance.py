"""Leg clearance: how far each foot's collision spheres are from the OTHER leg's shank, without mesh collision.

The env collides only the foot spheres with the floor (``envs.sim_build`` drops the MJCF's ``collision`` meshes and
self-collisions), so a swing foot can pass through the stance leg's shank unseen: the shipped D1's medial toe does,
1-9 mm deep into the ``*_knee_link`` mesh in MuJoCo C (``docs/results/d1_gait.md``). Here the shank is a capsule from
the knee body origin to the ankle-pitch body origin, shifted by ``robot.SHANK_CAPSULE_OFFSET`` (knee frame), of radius
``robot.SHANK_CAPSULE_RADIUS`` (fitted to the mesh: ``shank_capsule_fit``), and

    d[f] = min over foot f's spheres of |c - closest point of the capsule axis| - r_capsule - r_sphere   [m]

for foot f (0 left, 1 right) against the other leg's shank: the signed distance between the sphere and capsule
surfaces, negative = penetration. Pure torch over the worlds' body poses (no host sync, no data-dependent branching,
no host-to-device copy: the constants are Python floats), so it runs inside a CUDA-graph-captured step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
import torch

from . import g1_model

if TYPE_CHECKING:  # pragma: no cover
    from .g1 import G1Env

LOWER_SHANK_Z = -0.25
"""[m] knee-frame z below which ``shank_capsule_fit`` measures the mesh: the lowest 65 mm of the shank, the part a
swing foot below ~10 cm reaches."""


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate ``v`` (..., 3) by the unit quaternions ``q`` (..., 4) in (x, y, z, w) order (broadcast)."""
    u, w = q[..., :3], q[..., 3:4]
    u, v = torch.broadcast_tensors(u, v)
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


def _rotate_const(q: torch.Tensor, v: Sequence[float]) -> torch.Tensor:
    """``quat_rotate(q, v)`` for a constant vector of Python floats (..., 4) -> (..., 3), with no tensor made from
    ``v`` (a host-to-device copy would break a CUDA-graph capture)."""
    x, y, z, w = q.unbind(-1)
    vx, vy, vz = (float(c) for c in v)
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return torch.stack([vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
                        vz + w * tz + (x * ty - y * tx)], dim=-1)  # fmt: skip


def point_segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(...) [m] distance from points ``p`` (..., 3) to the segments ``a``-``b`` (..., 3) (broadcast)."""
    ab = b - a
    t = (torch.sum((p - a) * ab, dim=-1) / torch.sum(ab * ab, dim=-1).clamp(min=1e-12)).clamp(0.0, 1.0)
    return torch.linalg.norm(p - a - t[..., None] * ab, dim=-1)


def foot_shank_distance(foot_pose: torch.Tensor, spheres: torch.Tensor, knee_pose: torch.Tensor,
                        ankle_pos: torch.Tensor, radius: float = g1_model.SHANK_CAPSULE_RADIUS,
                        offset: Sequence[float] = g1_model.SHANK_CAPSULE_OFFSET) -> torch.Tensor:  # fmt: skip
    """(N, 2) [m] each foot's signed distance to the other leg's shank capsule (the module docstring).

    Args:
        foot_pose: (N, 2, 7) the (left, right) foot bodies' world poses: position [m], quaternion (x, y, z, w).
        spheres: (N, 2, K, 4) each foot's collision spheres: centre in its foot frame [m], radius [m].
        knee_pose: (N, 2, 7) the (left, right) knee-link (shank) bodies' world poses.
        ankle_pos: (N, 2, 3) [m] the (left, right) ankle-pitch bodies' world positions.
        radius: [m] the capsule radius; offset: [m] the capsule axis' shift in the knee frame.
    """
    centres = foot_pose[:, :, None, :3] + quat_rotate(foot_pose[:, :, None, 3:], spheres[..., :3])  # (N, 2, K, 3)
    shift = _rotate_const(knee_pose[..., 3:], offset)  # (N, 2, 3)
    a, b = knee_pose[..., :3] + shift, ankle_pos + shift
    a, b = a.flip(1)[:, :, None], b.flip(1)[:, :, None]  # foot f against shank 1 - f
    d = point_segment_distance(centres, a, b) - radius - spheres[..., 3]
    return d.amin(dim=2)


def _body_indices(names: list[str]) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """The (left, right) foot, knee-link and ankle-pitch body indices (host-side lookups: constants in a capture or a
    torch.compile trace)."""
    try:
        return tuple(tuple(names.index(n) for n in group)  # type: ignore[return-value]
                     for group in (g1_model.FOOT_BODIES, g1_model.SHANK_BODIES, g1_model.ANKLE_PITCH_BODIES))
    except ValueError as e:
        raise ValueError(f"leg clearance: the model lacks a foot, knee or ankle-pitch body ({e})") from None


def leg_clearance(env: G1Env) -> torch.Tensor:
    """(N, 2) [m] ``foot_shank_distance`` of the env's current state (body poses, each world's foot spheres)."""
    feet, knees, ankles = _body_indices(env.body_names)
    poses = env.body_poses
    pick = lambda idx: torch.stack([poses[:, idx[0]], poses[:, idx[1]]], dim=1)  # noqa: E731 (int indexing: views)
    return foot_shank_distance(pick(feet), env.foot_spheres, pick(knees), pick(ankles)[..., :3])


def shank_capsule_fit(mjcf: str | None = None, *, z_below: float = LOWER_SHANK_Z) -> dict:
    """Measure the shank capsule on the MJCF's left ``knee_link`` collision mesh (MuJoCo; the right one is its
    mirror image): the mesh vertices in the knee body frame at the default configuration, those below ``z_below``.

    Returns {"offset_x": mid of their x span [m], "radius": max |y| [m] (the half-width facing the other leg),
    "x_span", "max_abs_y", "n_vertices", and for a capsule at (offset_x, radius): "share_inside" of those vertices,
    "axis_distance_p95" / "axis_distance_max" [m] their distance from its axis, "outside_max" [m] how far the farthest
    pokes out; "whole_mesh_axis_distance_p95" / "_max" [m] over every vertex}."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(g1_model.g1_mjcf_path(mjcf)))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    knee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, g1_model.SHANK_BODIES[0])
    ankle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, g1_model.ANKLE_PITCH_BODIES[0])
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == knee and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
             and (m.geom_contype[g] or m.geom_conaffinity[g])]  # fmt: skip
    if not geoms or knee < 0 or ankle < 0:
        raise ValueError(f"shank_capsule_fit: no colliding mesh on {g1_model.SHANK_BODIES[0]!r}")
    g, rot = geoms[0], d.xmat[knee].reshape(3, 3)
    mesh = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]].astype(np.float64)
    v = (d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T - d.xpos[knee]) @ rot  # knee frame
    lower = v[v[:, 2] < z_below]
    x0, x1 = float(lower[:, 0].min()), float(lower[:, 0].max())
    offset, radius = 0.5 * (x0 + x1), float(np.abs(lower[:, 1]).max())
    a = np.array([offset, 0.0, 0.0])
    b = (d.xpos[ankle] - d.xpos[knee]) @ rot + a

    def axis_distance(p):
        t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        return np.linalg.norm(p - a - t[:, None] * (b - a), axis=1)

    r_low, r_all = axis_distance(lower), axis_distance(v)
    return {"offset_x": offset, "radius": radius, "x_span": (x0, x1), "max_abs_y": radius, "n_vertices": len(lower),
            "share_inside": float((r_low <= radius).mean()), "axis_distance_p95": float(np.percentile(r_low, 95)),
            "axis_distance_max": float(r_low.max()), "outside_max": float(r_low.max() - radius),
            "whole_mesh_axis_distance_p95": float(np.percentile(r_all, 95)),
            "whole_mesh_axis_distance_max": float(r_all.max())}  # fmt: skip
