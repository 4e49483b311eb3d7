"""Per-substep ground-truth GRF accumulation, per-step foot (sole centre) kinematics and the pelvis-frame base
vectors (velocities, projected gravity) the observations and rewards read."""

from __future__ import annotations

import warp as wp


@wp.kernel
def grf_accumulate_kernel(
    total_force: wp.array[wp.vec3],
    foot_fz: wp.array2d[float],
    first: int,
    last: int,
    inv_substeps: float,
    grf_last: wp.array2d[float],
    grf_max: wp.array2d[float],
    grf_mean: wp.array2d[float],
):
    """One thread per (world, foot). The substep's per-foot force comes from ``total_force`` (the contact sensor's
    per-foot force [N], world frame, ordered world 0 left, world 0 right, world 1 left, ...) when given, else from
    ``foot_fz`` (worlds, 2) [N] (``kernels.foot_contact``), which is zeroed here for the next substep.
    ``first``/``last`` flag the substep's position."""
    w, f = wp.tid()
    fz = float(0.0)
    if total_force:
        fz = wp.max(total_force[w * 2 + f][2], 0.0)
    else:
        fz = wp.max(foot_fz[w, f], 0.0)
        foot_fz[w, f] = 0.0
    if first != 0:
        grf_max[w, f] = fz
        grf_mean[w, f] = fz * inv_substeps
    else:
        grf_max[w, f] = wp.max(grf_max[w, f], fz)
        grf_mean[w, f] = grf_mean[w, f] + fz * inv_substeps
    if last != 0:
        grf_last[w, f] = fz


def launch_grf_accumulate(total_force, substep: int, substeps: int, grf_last, grf_max, grf_mean, *,
                          foot_fz=None) -> None:
    """Fold one substep's per-foot vertical force into the control step's last/max/mean buffers (worlds, 2): from
    the sensor's ``total_force`` (2 * worlds,) vec3, or (``total_force`` None) from ``foot_fz`` (worlds, 2), which
    this zeroes."""
    if (total_force is None) == (foot_fz is None):
        raise ValueError("launch_grf_accumulate: give exactly one of total_force and foot_fz")
    worlds = grf_last.shape[0]
    wp.launch(
        grf_accumulate_kernel,
        dim=(worlds, 2),
        inputs=[total_force, foot_fz, int(substep == 0), int(substep == substeps - 1), 1.0 / substeps],
        outputs=[grf_last, grf_max, grf_mean],
        device=grf_last.device,
    )


@wp.func
def lowest_point(p: wp.vec3, R: wp.mat33, spheres: wp.array3d[wp.vec4], w: int, f: int) -> wp.vec3:
    """The world position [m] of the lowest sphere bottom of foot ``f`` in world ``w`` (``spheres[w, f, k]``: centre
    in the foot frame and radius [m]) for the foot frame at ``p`` [m] with rotation ``R``: the point that strikes the
    floor first."""
    low = wp.vec3(0.0, 0.0, 1.0e9)
    for k in range(spheres.shape[2]):
        s = spheres[w, f, k]
        b = p + R * wp.vec3(s[0], s[1], s[2]) - wp.vec3(0.0, 0.0, s[3])
        if b[2] < low[2]:
            low = b
    return low


@wp.kernel
def sole_state_kernel(
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    body_com: wp.array[wp.vec3],
    foot_body: wp.array[int],
    bodies_per_world: int,
    sole_point: wp.array2d[wp.vec3],
    foot_spheres: wp.array3d[wp.vec4],
    sole_pos: wp.array2d[wp.vec3],
    sole_vel: wp.array2d[wp.vec3],
    foot_gravity: wp.array2d[wp.vec3],
    strike_vz: wp.array2d[float],
):
    """One thread per (world, foot): sole-centre position [m] and velocity [m/s], world frame, the unit gravity
    direction in the foot link frame, and the vertical velocity [m/s] of the foot's lowest point (the bottom of its
    lowest collision sphere: the point that strikes the floor; a tilted foot's edge can hit while its centre is still).

    ``sole_point[w, f]`` is the sole centre in the foot link frame (per world: footwear may differ);
    ``foot_spheres[w, f, k]`` sphere k's centre [m] in the foot link frame and radius [m];
    body_qd follows Newton's (v_com_world, omega_world) convention.
    """
    w, f = wp.tid()
    b = w * bodies_per_world + foot_body[f]
    X = body_q[b]
    p = wp.transform_point(X, sole_point[w, f])
    com = wp.transform_point(X, body_com[b])
    v = wp.spatial_top(body_qd[b])
    omega = wp.spatial_bottom(body_qd[b])
    sole_pos[w, f] = p
    sole_vel[w, f] = v + wp.cross(omega, p - com)
    foot_gravity[w, f] = wp.quat_rotate_inv(wp.transform_get_rotation(X), wp.vec3(0.0, 0.0, -1.0))
    R = wp.quat_to_matrix(wp.transform_get_rotation(X))
    low = lowest_point(wp.transform_get_translation(X), R, foot_spheres, w, f)
    strike_vz[w, f] = (v + wp.cross(omega, low - com))[2]


def launch_sole_state(body_q, body_qd, body_com, foot_body, bodies_per_world, sole_point, foot_spheres, sole_pos,
                      sole_vel, foot_gravity, strike_vz) -> None:
    """Sole states of every (world, foot) (``sole_state_kernel``); ``strike_vz`` (worlds, 2) [m/s] out."""
    worlds = sole_pos.shape[0]
    wp.launch(
        sole_state_kernel,
        dim=(worlds, 2),
        inputs=[body_q, body_qd, body_com, foot_body, bodies_per_world, sole_point, foot_spheres],
        outputs=[sole_pos, sole_vel, foot_gravity, strike_vz],
        device=sole_pos.device,
    )


@wp.kernel
def base_frame_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    coords_per_world: int,
    dofs_per_world: int,
    base_frame: wp.array3d[float],
):
    """One thread per world: the free joint's linear and angular velocity (world frame, Newton's joint_qd layout) and
    the unit gravity direction, rotated into the pelvis frame (quaternion x, y, z, w at joint_q[3:7]).
    ``base_frame`` (worlds, 3, 3): rows lin vel [m/s], ang vel [rad/s], projected gravity [-]."""
    w = wp.tid()
    c = w * coords_per_world
    d = w * dofs_per_world
    rot = wp.quat(joint_q[c + 3], joint_q[c + 4], joint_q[c + 5], joint_q[c + 6])
    lin = wp.quat_rotate_inv(rot, wp.vec3(joint_qd[d + 0], joint_qd[d + 1], joint_qd[d + 2]))
    ang = wp.quat_rotate_inv(rot, wp.vec3(joint_qd[d + 3], joint_qd[d + 4], joint_qd[d + 5]))
    grav = wp.quat_rotate_inv(rot, wp.vec3(0.0, 0.0, -1.0))
    for k in range(3):
        base_frame[w, 0, k] = lin[k]
        base_frame[w, 1, k] = ang[k]
        base_frame[w, 2, k] = grav[k]


def launch_base_frame(joint_q, joint_qd, coords_per_world: int, dofs_per_world: int, base_frame) -> None:
    """Fill ``base_frame`` (worlds, 3, 3) from the state's flat joint_q / joint_qd (see ``base_frame_kernel``)."""
    wp.launch(
        base_frame_kernel,
        dim=base_frame.shape[0],
        inputs=[joint_q, joint_qd, int(coords_per_world), int(dofs_per_world)],
        outputs=[base_frame],
        device=base_frame.device,
    )


@wp.kernel
def imu_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    coords_per_world: int,
    dofs_per_world: int,
    inv_dt: float,
    gravity: float,
    world_mask: wp.array[bool],
    reset_only: int,
    base_vel_prev: wp.array[wp.vec3],
    imu_acc: wp.array2d[float],
):
    """One thread per world: the pelvis accelerometer of a 50 Hz log, the specific force a - g [m/s^2] in the pelvis
    frame, with a the backward difference of the free joint's world-frame linear velocity over the control step
    (``inv_dt`` = 1 / step [1/s]); then remembers the velocity. ``reset_only``: only the worlds flagged in
    ``world_mask`` (just reset, at rest): a = 0."""
    w = wp.tid()
    if reset_only != 0:
        if not world_mask[w]:
            return
    c = w * coords_per_world
    d = w * dofs_per_world
    rot = wp.quat(joint_q[c + 3], joint_q[c + 4], joint_q[c + 5], joint_q[c + 6])
    vel = wp.vec3(joint_qd[d + 0], joint_qd[d + 1], joint_qd[d + 2])
    acc = wp.vec3(0.0, 0.0, gravity)
    if reset_only == 0:
        acc = acc + (vel - base_vel_prev[w]) * inv_dt
    body = wp.quat_rotate_inv(rot, acc)
    for k in range(3):
        imu_acc[w, k] = body[k]
    base_vel_prev[w] = vel


def launch_imu(joint_q, joint_qd, coords_per_world: int, dofs_per_world: int, step_dt: float, gravity: float,
               world_mask, base_vel_prev, imu_acc, *, reset_only: bool = False) -> None:
    """Update ``imu_acc`` (worlds, 3) and ``base_vel_prev`` (worlds,) vec3 after a control step of ``step_dt`` [s]
    (or, with ``reset_only``, for the worlds flagged in ``world_mask``); see ``imu_kernel``."""
    wp.launch(
        imu_kernel,
        dim=imu_acc.shape[0],
        inputs=[joint_q, joint_qd, int(coords_per_world), int(dofs_per_world), 1.0 / float(step_dt), float(gravity),
                world_mask, int(reset_only)],
        outputs=[base_vel_prev, imu_acc],
        device=imu_acc.device,
    )
