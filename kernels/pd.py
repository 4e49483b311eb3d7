"""Explicit joint PD law, evaluated every physics substep: tau = clip(Kp (q_des - q) - Kd qd, -tau_max, tau_max).

Joints run in Newton's EFFORT mode; the torques go to ``control.joint_f`` (DOF layout). An explicit PD in our own
kernel matches what runs on the robot (no implicit-PD mismatch).
"""

from __future__ import annotations

import numpy as np
import warp as wp


@wp.kernel
def pd_torque_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    q_des: wp.array2d[float],
    kp: wp.array[float],
    kd: wp.array[float],
    effort_limit: wp.array[float],
    coords_per_world: int,
    dofs_per_world: int,
    coord_offset: int,
    dof_offset: int,
    substep: int,
    inv_substeps: float,
    joint_f: wp.array[float],
    torque: wp.array2d[float],
    torque_mean: wp.array2d[float],
):
    """One thread per (world, joint). joint_q/qd: flat Newton layouts; q_des, torque, torque_mean: (worlds, joints).

    ``torque_mean`` accumulates tau * inv_substeps, reset at substep 0 (the mean over a control step's substeps, the
    torque consistent with the step's mean GRF and finite-difference accelerations); inv_substeps 0 leaves it alone.
    """
    w, j = wp.tid()
    q = joint_q[w * coords_per_world + coord_offset + j]
    qd = joint_qd[w * dofs_per_world + dof_offset + j]
    tau = kp[j] * (q_des[w, j] - q) - kd[j] * qd
    tau = wp.clamp(tau, -effort_limit[j], effort_limit[j])
    joint_f[w * dofs_per_world + dof_offset + j] = tau
    torque[w, j] = tau
    if inv_substeps > 0.0:
        if substep == 0:
            torque_mean[w, j] = tau * inv_substeps
        else:
            torque_mean[w, j] = torque_mean[w, j] + tau * inv_substeps


def launch_pd(
    joint_q: wp.array,
    joint_qd: wp.array,
    q_des: wp.array,
    kp: wp.array,
    kd: wp.array,
    effort_limit: wp.array,
    joint_f: wp.array,
    torque: wp.array,
    *,
    torque_mean: wp.array | None = None,
    substep: int = 0,
    substeps: int = 1,
    coords_per_world: int = 36,
    dofs_per_world: int = 35,
    coord_offset: int = 7,
    dof_offset: int = 6,
) -> None:
    """Write PD torques [N m] for all worlds into ``joint_f`` (and ``torque``, shape (worlds, joints)).

    With ``torque_mean`` (worlds, joints), also accumulate the mean over ``substeps`` substeps (this is ``substep``).
    """
    worlds, joints = q_des.shape
    if torque_mean is not None and not 0 <= substep < substeps:
        raise ValueError(f"launch_pd: substep {substep} outside [0, {substeps})")
    inv = 1.0 / substeps if torque_mean is not None else 0.0
    wp.launch(
        pd_torque_kernel,
        dim=(worlds, joints),
        inputs=[joint_q, joint_qd, q_des, kp, kd, effort_limit, coords_per_world, dofs_per_world, coord_offset, dof_offset,
                substep, inv],
        outputs=[joint_f, torque, torque if torque_mean is None else torque_mean],
        device=q_des.device,
    )


def pd_torque_reference(q, qd, q_des, kp, kd, effort_limit) -> np.ndarray:
    """NumPy reference: all arrays broadcast to (worlds, joints)."""
    return np.clip(kp * (q_des - q) - kd * qd, -effort_limit, effort_limit)
