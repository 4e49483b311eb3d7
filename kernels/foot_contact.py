"""Per-foot vertical contact force straight from MuJoCo Warp's contact rows (no Newton contact conversion, no sensor).

MuJoCo keeps one row per active contact (``nacon`` of ``naconmax``, all worlds in one list): the two geoms, the world,
the contact frame (row 0 the normal, pointing from geom 0 to geom 1; rows 1, 2 the tangents) and the constraint
forces ``efc_force`` at ``efc_address``. For a pyramidal cone of dimension ``condim`` the force in the contact frame
is decoded as MuJoCo does (``mj_contactForce``; ``mujoco_warp.support._decode_pyramid``): normal
f_0 = sum_i (p_2i + p_2i+1), tangential f_i = (p_2i - p_2i+1) mu_i; for an elliptic cone the rows are the force
itself. Minus the adhesion, rotated to the world frame, this is the force geom 0 exerts on geom 1 [N]; geom 0 feels
its negative. The vertical world component is summed per (world, foot) with atomics.

``geom_foot`` (ngeom,) maps each geom of the per-world template to its foot (0 left, 1 right) or -1; contacts that
touch no foot are skipped. The sum equals what ``newton.sensors.SensorContact`` reports for the foot bodies after
``SolverMuJoCo`` converted the contacts (tested), at one launch instead of the conversion, the sensor's transforms,
its accumulation and their memsets.
"""

from __future__ import annotations

import numpy as np
import warp as wp

vec5 = wp.types.vector(length=5, dtype=float)


@wp.func
def contact_normal_and_tangents(
    efc_force: wp.array2d[float], world: int, address: int, condim: int, mu: vec5, njmax: int, pyramidal: int
) -> wp.vec3:
    """(f_normal, f_tangent1, f_tangent2) [N] of one contact in its frame (see the module docstring)."""
    f = wp.vec3(0.0, 0.0, 0.0)
    if pyramidal == 0 or condim == 1:
        for i in range(wp.min(condim, 3)):
            if address + i < njmax:
                f[i] = efc_force[world, address + i]
        return f
    for i in range(condim - 1):
        a = address + 2 * i
        p1 = float(0.0)
        p2 = float(0.0)
        if a < njmax:
            p1 = efc_force[world, a]
        if a + 1 < njmax:
            p2 = efc_force[world, a + 1]
        f[0] = f[0] + p1 + p2
        if i < 2:
            f[i + 1] = (p1 - p2) * mu[i]
    return f


@wp.kernel
def foot_contact_force_kernel(
    nacon: wp.array[int],
    contact_geom: wp.array[wp.vec2i],
    contact_worldid: wp.array[int],
    contact_frame: wp.array[wp.mat33],
    contact_friction: wp.array[vec5],
    contact_dim: wp.array[int],
    contact_efc_address: wp.array2d[int],
    contact_adhesion: wp.array[float],
    efc_force: wp.array2d[float],
    njmax: int,
    pyramidal: int,
    geom_foot: wp.array[int],
    foot_fz: wp.array2d[float],
):
    """One thread per contact row: add its vertical world-frame force [N] to ``foot_fz[world, foot]`` (worlds, 2) of
    each foot it touches (the caller zeroes ``foot_fz`` before the substep: ``grf_accumulate_kernel`` does)."""
    c = wp.tid()
    if c >= nacon[0]:
        return
    geoms = contact_geom[c]
    foot0 = int(-1)
    foot1 = int(-1)
    if geoms[0] >= 0:
        foot0 = geom_foot[geoms[0]]
    if geoms[1] >= 0:
        foot1 = geom_foot[geoms[1]]
    if foot0 < 0 and foot1 < 0:
        return
    address = contact_efc_address[c, 0]
    if address < 0:
        return
    world = contact_worldid[c]
    f = contact_normal_and_tangents(efc_force, world, address, contact_dim[c], contact_friction[c], njmax, pyramidal)
    f[0] = f[0] - contact_adhesion[c]
    frame = contact_frame[c]
    fz = f[0] * frame[0, 2] + f[1] * frame[1, 2] + f[2] * frame[2, 2]  # on geom 1, world z
    if foot1 >= 0:
        wp.atomic_add(foot_fz, world, foot1, fz)
    if foot0 >= 0:
        wp.atomic_add(foot_fz, world, foot0, -fz)


def launch_foot_contact_force(mjw_model, mjw_data, geom_foot: wp.array, foot_fz: wp.array) -> None:
    """Add the feet's vertical contact forces [N] of MuJoCo Warp's current contacts into ``foot_fz`` (worlds, 2).

    ``mjw_model``/``mjw_data``: ``mujoco_warp`` Model and Data (``SolverMuJoCo.mjw_model``/``mjw_data``), read only.
    """
    contact = mjw_data.contact
    pyramidal = int(int(mjw_model.opt.cone) == 0)  # mjCONE_PYRAMIDAL
    wp.launch(
        foot_contact_force_kernel,
        dim=mjw_data.naconmax,
        inputs=[mjw_data.nacon, contact.geom, contact.worldid, contact.frame, contact.friction, contact.dim,
                contact.efc_address, contact.adhesion, mjw_data.efc.force, int(mjw_data.njmax), pyramidal, geom_foot],
        outputs=[foot_fz],
        device=foot_fz.device,
    )  # fmt: skip


def foot_contact_force_reference(nacon, geom, worldid, frame, friction, dim, efc_address, adhesion, efc_force,
                                 njmax, pyramidal, geom_foot, worlds) -> np.ndarray:
    """NumPy reference of ``foot_contact_force_kernel`` (arrays as NumPy; returns (worlds, 2))."""
    out = np.zeros((worlds, 2))
    for c in range(int(nacon)):
        feet = [geom_foot[g] if g >= 0 else -1 for g in geom[c]]
        a = efc_address[c, 0]
        if max(feet) < 0 or a < 0:
            continue
        w, condim = worldid[c], dim[c]
        rows = [efc_force[w, a + i] if a + i < njmax else 0.0 for i in range(2 * max(condim - 1, 1))]
        f = np.zeros(3)
        if not pyramidal or condim == 1:
            f[: min(condim, 3)] = rows[: min(condim, 3)]
        else:
            for i in range(condim - 1):
                f[0] += rows[2 * i] + rows[2 * i + 1]
                if i < 2:
                    f[i + 1] = (rows[2 * i] - rows[2 * i + 1]) * friction[c, i]
        f[0] -= adhesion[c]
        fz = f @ np.asarray(frame[c]).reshape(3, 3)[:, 2]
        if feet[1] >= 0:
            out[w, feet[1]] += fz
        if feet[0] >= 0:
            out[w, feet[0]] -= fz
    return out
