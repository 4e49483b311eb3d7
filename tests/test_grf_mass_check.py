"""The M(q) check's reference: newton.eval_mass_matrix joint block vs MuJoCo's mj_fullM (the model's nominal M)."""

import numpy as np

from quietwalk_warp.envs.g1_model import DEFAULT_POSE
from quietwalk_warp.grf.dynamics import nominal_mass_matrix
from quietwalk_warp.grf.mass_check import simulator_mass_matrices


def test_newton_mass_matrix_matches_mujoco_and_is_spd():
    rng = np.random.default_rng(0)
    q = np.stack([DEFAULT_POSE, DEFAULT_POSE + rng.uniform(-0.3, 0.3, 29).astype(np.float32)])
    M = simulator_mass_matrices(q)
    assert M.shape == (2, 29, 29)
    np.testing.assert_allclose(M[0], nominal_mass_matrix(pose=DEFAULT_POSE), rtol=1e-4, atol=1e-5)
    for m in M:
        np.testing.assert_allclose(m, m.T, atol=1e-6)
        assert np.linalg.eigvalsh(m).min() > 0
    assert np.linalg.norm(M[1] - M[0]) / np.linalg.norm(M[0]) > 1e-3  # M depends on the pose
