"""The substep recording's lowest-point kernels against a NumPy reference: a tilted foot's lowest point is its
striking edge, below the sole centre (the touchdown speed is read off it)."""

import numpy as np
import pytest
import warp as wp
from scipy.spatial.transform import Rotation

from quietwalk_warp.kernels.substeps import launch_record_sole_z_mujoco, launch_record_sole_z_newton

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


def _case(rng, worlds=3, bodies=4, spheres=4):
    pos = rng.normal(0.0, 0.1, (worlds * bodies, 3)) + [0, 0, 0.05]
    rot = Rotation.from_rotvec(rng.normal(0.0, 0.4, (worlds * bodies, 3)))  # tilted feet
    table = np.zeros((worlds, 2, spheres, 4), np.float32)
    table[..., 0] = rng.uniform(-0.05, 0.12, (worlds, 2, spheres))  # heel to toe
    table[..., 1] = rng.uniform(-0.03, 0.03, (worlds, 2, spheres))
    table[..., 2] = -0.03
    table[..., 3] = 0.005
    foot_body = np.array([1, 3], np.int32)
    want = np.zeros((worlds, 2))
    for w in range(worlds):
        for f in range(2):
            b = w * bodies + foot_body[f]
            centres = pos[b] + rot[b].apply(table[w, f, :, :3])
            want[w, f] = np.min(centres[:, 2] - table[w, f, :, 3])
    return pos, rot, table, foot_body, want


@pytest.mark.parametrize("device", DEVICES)
def test_lowest_point_matches_numpy_in_both_substep_modes(device):
    rng = np.random.default_rng(0)
    worlds, bodies = 3, 4
    pos, rot, table, foot_body, want = _case(rng, worlds, bodies)
    spheres = wp.array(table, dtype=wp.vec4, device=device)
    out = wp.zeros((worlds, 2, 2), dtype=float, device=device)
    body_q = np.concatenate([pos, rot.as_quat()], axis=1).astype(np.float32)  # xyzw, Warp's order
    launch_record_sole_z_newton(wp.array(body_q, dtype=wp.transform, device=device),
                                wp.array(foot_body, dtype=int, device=device), bodies, spheres, 1, out)  # fmt: skip
    xpos = pos.reshape(worlds, bodies, 3).astype(np.float32)
    xmat = rot.as_matrix().reshape(worlds, bodies, 3, 3).astype(np.float32)
    launch_record_sole_z_mujoco(wp.array(xpos, dtype=wp.vec3, device=device),
                                wp.array(xmat, dtype=wp.mat33, device=device),
                                wp.array(foot_body % bodies, dtype=int, device=device), spheres, 0, out)  # fmt: skip
    got = out.numpy()
    np.testing.assert_allclose(got[:, 1], want, atol=1e-5)  # Newton, slot 1
    np.testing.assert_allclose(got[:, 0], want, atol=1e-5)  # MuJoCo, slot 0
    # the striking edge of a tilted foot lies below its sole centre (the centre sits among the spheres)
    centre = np.array([[pos[w * bodies + b][2] + rot[w * bodies + b].apply([0.035, 0.0, -0.035])[2]
                        for b in foot_body] for w in range(worlds)])  # fmt: skip
    assert np.all(got[:, 1] < centre)


@pytest.mark.parametrize("device", DEVICES)
def test_sole_state_gives_the_lowest_points_vertical_velocity(device):
    """strike_vz: the vertical velocity of the lowest sphere's bottom, v_com + omega x (point - com), against NumPy
    (sole_vel, the sole centre's, alongside)."""
    from quietwalk_warp.kernels.observations import launch_sole_state

    rng = np.random.default_rng(1)
    worlds, bodies = 3, 4
    pos, rot, table, foot_body, want_low = _case(rng, worlds, bodies)
    n = worlds * bodies
    com_local = rng.normal(0.0, 0.02, (n, 3))
    v, omega = rng.normal(0.0, 0.3, (n, 3)), rng.normal(0.0, 3.0, (n, 3))
    sole_point = np.tile([0.035, 0.0, -0.035], (worlds, 2, 1))
    body_q = np.concatenate([pos, rot.as_quat()], axis=1).astype(np.float32)
    arr = lambda a, t: wp.array(np.asarray(a, np.float32), dtype=t, device=device)  # noqa: E731
    out = [wp.zeros((worlds, 2), dtype=t, device=device) for t in (wp.vec3, wp.vec3, wp.vec3, float)]
    launch_sole_state(arr(body_q, wp.transform), arr(np.concatenate([v, omega], 1), wp.spatial_vector),
                      arr(com_local, wp.vec3), wp.array(foot_body, dtype=int, device=device), bodies,
                      arr(sole_point, wp.vec3), arr(table, wp.vec4), *out)  # fmt: skip
    _, sole_vel, _, strike = (o.numpy() for o in out)
    for w in range(worlds):
        for f in range(2):
            b = w * bodies + foot_body[f]
            com = pos[b] + rot[b].apply(com_local[b])
            bottoms = pos[b] + rot[b].apply(table[w, f, :, :3]) - [0.0, 0.0, 0.005]
            low = bottoms[np.argmin(bottoms[:, 2])]
            assert low[2] == pytest.approx(want_low[w, f], abs=1e-5)
            assert strike[w, f] == pytest.approx((v[b] + np.cross(omega[b], low - com))[2], abs=1e-4)
            centre = pos[b] + rot[b].apply(sole_point[w, f])
            np.testing.assert_allclose(sole_vel[w, f], v[b] + np.cross(omega[b], centre - com), atol=1e-4)
