"""Per-substep recording of the feet's vertical force and lowest-point height (``G1EnvConfig.record_substeps``): the
physics-rate (500 Hz) traces the noise measure's touchdown windows are cut from (``acoustics.windows``).

The height is the foot's lowest point, min over its collision spheres of (centre z - radius): the point that strikes
the floor, so the touchdown speed read off it is the striking point's. The sole centre's speed is not: a foot that
lands tilted, swinging its toe or heel into the floor, can hold the centre still while the edge hits at full speed
(the contact-velocity control of D2 learned exactly that: 1,000 N landings at a sole-centre speed of 0.015 m/s).

Both kernels write slot ``substep`` of (worlds, substeps, 2) buffers, one thread per (world, foot), and read only what
the substep loop has already computed: the substep's per-foot force (the contact sensor's ``total_force`` or
``kernels.foot_contact``'s ``foot_fz``, before ``grf_accumulate_kernel`` zeroes it) and the foot body's pose at the
end of the substep (Newton's ``body_q``, or MuJoCo Warp's ``xpos``/``xmat`` after ``mujoco_warp.kinematics``).
"""

from __future__ import annotations

import warp as wp

from .observations import lowest_point


@wp.kernel
def record_grf_kernel(
    total_force: wp.array[wp.vec3],
    foot_fz: wp.array2d[float],
    substep: int,
    grf_substeps: wp.array3d[float],
):
    """grf_substeps[w, substep, f] = max(F_z, 0) [N], as ``grf_accumulate_kernel`` folds it into grf_max/grf_mean."""
    w, f = wp.tid()
    fz = float(0.0)
    if total_force:
        fz = total_force[w * 2 + f][2]
    else:
        fz = foot_fz[w, f]
    grf_substeps[w, substep, f] = wp.max(fz, 0.0)


@wp.kernel
def record_sole_z_newton_kernel(
    body_q: wp.array[wp.transform],
    foot_body: wp.array[int],
    bodies_per_world: int,
    foot_spheres: wp.array3d[wp.vec4],
    substep: int,
    sole_z_substeps: wp.array3d[float],
):
    """The foot's lowest-point height [m] (world z) from Newton's body poses."""
    w, f = wp.tid()
    X = body_q[w * bodies_per_world + foot_body[f]]
    R = wp.quat_to_matrix(wp.transform_get_rotation(X))
    sole_z_substeps[w, substep, f] = lowest_point(wp.transform_get_translation(X), R, foot_spheres, w, f)[2]


@wp.kernel
def record_sole_z_mujoco_kernel(
    xpos: wp.array2d[wp.vec3],
    xmat: wp.array2d[wp.mat33],
    mj_foot_body: wp.array[int],
    foot_spheres: wp.array3d[wp.vec4],
    substep: int,
    sole_z_substeps: wp.array3d[float],
):
    """The foot's lowest-point height [m] from MuJoCo Warp's body frames (the same frames as Newton's bodies)."""
    w, f = wp.tid()
    b = mj_foot_body[f]
    sole_z_substeps[w, substep, f] = lowest_point(xpos[w, b], xmat[w, b], foot_spheres, w, f)[2]


def launch_record_grf(total_force, foot_fz, substep: int, grf_substeps) -> None:
    """Write substep ``substep``'s per-foot vertical force into ``grf_substeps`` (worlds, substeps, 2) [N]: from
    ``total_force`` (2 * worlds,) vec3 or, with ``total_force`` None, from ``foot_fz`` (worlds, 2) (not zeroed)."""
    if (total_force is None) == (foot_fz is None):
        raise ValueError("launch_record_grf: give exactly one of total_force and foot_fz")
    wp.launch(record_grf_kernel, dim=(grf_substeps.shape[0], 2), inputs=[total_force, foot_fz, int(substep)],
              outputs=[grf_substeps], device=grf_substeps.device)  # fmt: skip


def launch_record_sole_z_newton(body_q, foot_body, bodies_per_world: int, foot_spheres, substep: int,
                                sole_z_substeps) -> None:  # fmt: skip
    """Lowest-point heights (worlds, 2) of Newton's ``body_q`` into slot ``substep`` of ``sole_z_substeps`` [m];
    ``foot_spheres`` (worlds, 2, K) vec4: each foot sphere's centre [m] in the foot frame and radius [m]."""
    wp.launch(record_sole_z_newton_kernel, dim=(sole_z_substeps.shape[0], 2),
              inputs=[body_q, foot_body, int(bodies_per_world), foot_spheres, int(substep)], outputs=[sole_z_substeps],
              device=sole_z_substeps.device)  # fmt: skip


def launch_record_sole_z_mujoco(xpos, xmat, mj_foot_body, foot_spheres, substep: int, sole_z_substeps) -> None:
    """Lowest-point heights (worlds, 2) of MuJoCo Warp's ``xpos``/``xmat`` (worlds, nbody) into slot ``substep`` [m]
    (``foot_spheres`` as for :func:`launch_record_sole_z_newton`)."""
    wp.launch(record_sole_z_mujoco_kernel, dim=(sole_z_substeps.shape[0], 2),
              inputs=[xpos, xmat, mj_foot_body, foot_spheres, int(substep)], outputs=[sole_z_substeps],
              device=sole_z_substeps.device)  # fmt: skip
