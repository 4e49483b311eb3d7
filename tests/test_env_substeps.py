"""The env's per-substep recording (``record_substeps``) and the 500 Hz touchdown windows cut from it."""

import numpy as np
import pytest
import torch

from quietwalk_warp.acoustics import measure_rollout
from quietwalk_warp.acoustics.rollout import load_rollout
from quietwalk_warp.acoustics.windows import TouchdownWindows, touchdown_windows
from quietwalk_warp.envs.config import g1_stand
from quietwalk_warp.envs.g1 import G1Env
from quietwalk_warp.eval.rollout import RolloutRecorder

LIFT_M = 0.03


def test_record_substeps_is_validated_and_off_by_default():
    assert g1_stand(num_envs=1).record_substeps is False
    with pytest.raises(ValueError, match="record_substeps: expected a bool"):
        g1_stand(num_envs=1, record_substeps=1).validate()
    with pytest.raises(ValueError, match="needs grf_every_substep"):
        g1_stand(num_envs=1, record_substeps=True, grf_every_substep=False).validate()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["mujoco", "newton"])
def test_touchdown_windows_match_the_envs_substep_forces(mode):
    """World 1 dropped from 3 cm lands on both feet: the windows built from the env's substep buffers hold the forces
    whose max / mean per step are env.grf_max / env.grf_mean, the last substep's sole height is env.sole_pos's, and
    the touchdown speed read off the windows is the fall's (~sqrt(2 g h)). The rollout recorded alongside carries the
    same windows (td_*), and the noise measure reads its touchdowns off them."""
    env = G1Env(g1_stand(num_envs=2, device="cpu", record_substeps=True, substep_mode=mode))
    s = env.cfg.decimation
    assert env.grf_substeps.shape == (2, s, 2) and env.sole_z_substeps.shape == (2, s, 2)
    zeros = torch.zeros(2, 29)
    for _ in range(25):  # settle onto the ground (0.5 s)
        env.step(zeros)
    env._joint_q[1, 2] += LIFT_M
    env._joint_qd.zero_()
    env._world_mask.copy_(torch.tensor([False, True, False]))
    env.sim.reset_worlds()
    grf, sole_z, contact, grf_max, grf_mean, sole_end = [], [], [], [], [], []
    rec = RolloutRecorder(env)
    for _ in range(12):
        env.step(zeros)
        rec.record()
        grf.append(env.grf_substeps.clone().permute(0, 2, 1))  # (N, 2, S)
        sole_z.append(env.sole_z_substeps.clone().permute(0, 2, 1))
        contact.append(env.contact.clone())
        grf_max.append(env.grf_max.clone())
        grf_mean.append(env.grf_mean.clone())
        sole_end.append(env.sole_pos[:, :, 2].clone())
    grf, sole_z, contact = torch.stack(grf).numpy(), torch.stack(sole_z).numpy(), torch.stack(contact).numpy()
    grf_max, grf_mean, sole_end = (torch.stack(x).numpy() for x in (grf_max, grf_mean, sole_end))
    np.testing.assert_allclose(grf.max(-1), grf_max, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(grf.mean(-1), grf_mean, rtol=1e-5, atol=1e-3)
    # the recorded height is the foot's lowest point (its lowest sphere's bottom): a flat foot's is the sole plane's
    np.testing.assert_allclose(sole_z[..., -1], sole_end, atol=2e-3)
    assert contact[:, 0].all() and not contact[0, 1].any()  # world 0 stands, world 1 starts in the air
    td = touchdown_windows(grf, sole_z, contact)
    k, w, f = td["td_index"].T
    assert sorted(zip(w.tolist(), f.tolist())) == [(1, 0), (1, 1)]  # world 1's two feet, once each
    for row in range(k.shape[0]):
        win = td["td_grf"][row].reshape(3, s)  # steps k-1, k, k+1
        steps = k[row] + np.arange(-1, 2)
        np.testing.assert_allclose(win.max(1), grf_max[steps, w[row], f[row]], rtol=1e-6, atol=1e-4)
        np.testing.assert_allclose(win.mean(1), grf_mean[steps, w[row], f[row]], rtol=1e-5, atol=1e-3)
        assert win[0].max() <= env.cfg.contact_threshold < win[1].max()  # the force rises in step k
    speed, instant, impulse, _ = TouchdownWindows(td["td_index"], td["td_grf"], td["td_sole_z"],
                                                  env.cfg.sim_dt).touchdown_states(np.arange(k.shape[0]), env.dt,
                                                                                   0.02)  # fmt: skip
    v_fall = np.sqrt(2.0 * 9.81 * LIFT_M)
    assert np.all(np.abs(speed - v_fall) < 0.35 * v_fall), (speed, v_fall)
    assert np.all(impulse > 0.0)
    assert np.all((instant > (k - 1) * env.dt) & (instant <= k * env.dt))
    # a PD-held robot landing on both feet: each foot arrests more than its own links, less than half the robot
    arrested = TouchdownWindows(td["td_index"], td["td_grf"], td["td_sole_z"], env.cfg.sim_dt).arrested_mass_kg(
        np.arange(k.shape[0]))
    half = 0.5 * float(env.world_mass_kg[1])
    assert np.all((arrested > 0.68) & (arrested < half)), (arrested, half)
    # the rollout's own 500 Hz windows are these: the env's substep forces and sole heights around each touchdown
    arrays = rec.arrays()
    for key in ("td_index", "td_grf", "td_sole_z"):
        np.testing.assert_array_equal(arrays[key], td[key])
    r = load_rollout(arrays)
    assert r["windows"].sim_dt == env.cfg.sim_dt and len(r["windows"]) == 2
    for row in range(k.shape[0]):  # the windows' per-step max / mean are the rollout's own grf_max / grf_mean
        win = arrays["td_grf"][row].reshape(3, s)
        steps = k[row] + np.arange(-1, 2)
        np.testing.assert_allclose(win.max(1), arrays["grf_max"][steps, w[row], f[row]], rtol=1e-6, atol=1e-4)
        np.testing.assert_allclose(win.mean(1), arrays["grf_mean"][steps, w[row], f[row]], rtol=1e-5, atol=1e-3)
    noise = measure_rollout(arrays, surface="concrete")
    assert noise.diagnostics["windows_500hz"] == 2 and np.all(np.isfinite(noise.mnl_db[1]))
