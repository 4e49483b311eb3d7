"""The vectorized G1 env: physics invariants, observation layout, determinism, resets, errors."""

import math

import numpy as np
import pytest
import torch

from quietwalk_warp.envs.config import G1EnvConfig, g1_flat, g1_stand
from quietwalk_warp.envs.g1 import G1Env
from conftest import DEVICES

pytestmark = pytest.mark.slow  # builds G1 envs


G = 9.81


def total_mass(env) -> float:
    return float(env.sim.model.body_mass.numpy().sum() / env.num_envs)


def test_standing_grf_equals_weight(stand_env):
    env = stand_env
    env.reset()
    z0 = env.base_pos[:, 2].clone()
    zeros = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    sums, heights = [], []
    for _ in range(100):  # 2 s at 50 Hz
        _, _, dones, _ = env.step(zeros)
        assert not dones.any()
        sums.append(env.grf_mean.sum(1).clone())
        heights.append(env.base_pos[:, 2].clone())
    assert env.contact.all(), "both feet of every world must be in contact"
    ratio = torch.stack(sums[50:]).mean(0) / (total_mass(env) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio
    # both feet carry load, roughly evenly (symmetric pose)
    share = env.grf_mean[:, 0] / env.grf_mean.sum(1)
    assert torch.all((share - 0.5).abs() < 0.1), share
    h = torch.stack(heights)
    assert (h[-1] - z0).abs().max() < 0.02 and h[50:].std(0).max() < 2e-3, "pelvis height must stay steady"
    # standing still: the accelerometer reads -g in the pelvis frame, the step-mean torque equals the last substep's
    torch.testing.assert_close(env.imu_acc, -G * env.projected_gravity, atol=0.2, rtol=0.0)
    torch.testing.assert_close(env.torque_mean, env.torque, atol=0.5, rtol=0.0)


def test_observation_groups_and_shapes(stand_env):
    env = stand_env
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "privileged"}
    assert obs["policy"].shape == (4, 6 * (29 + 29 + 3 + 3 + 3 + 29 + 2))  # ... last action, gait clock
    assert obs["privileged"].shape == (4, 3 + 2 + 2 + 2)
    obs2, rew, dones, extras = env.step(torch.zeros(4, 29, device=env.device))
    assert rew.shape == (4,) and dones.shape == (4,)
    assert extras["time_outs"].shape == (4,)
    assert all(k.startswith(("Episode_Reward/", "Episode_Termination/", "Metrics/")) for k in extras["log"])
    # the newest frame sits last in the history; the oldest frame is dropped
    frame = obs2["policy"].view(4, 6, -1)
    torch.testing.assert_close(frame[:, -1, :29], env.q - env.default_q)
    torch.testing.assert_close(frame[:, -2], obs["policy"].view(4, 6, -1)[:, -1])
    # the gait clock: [sin, cos] of the phase of each world's episode time (unit length)
    torch.testing.assert_close(frame[:, -1, -2:].norm(dim=1), torch.ones(4, device=frame.device))
    # proprio history for the GRF predictor: [q, qd, qdd, ang vel, gravity]
    assert env.proprio_history.shape == (4, 6, 93)
    # standing upright: gravity points down in the pelvis frame
    assert torch.all(env.projected_gravity[:, 2] < -0.99)


def test_subset_reset_touches_only_chosen_worlds(stand_env):
    env = stand_env
    env.reset()
    for _ in range(5):
        env.step(0.5 * torch.ones(4, 29, device=env.device))
    before = env._joint_q.clone()
    ep_before = env.episode_length_buf.clone()
    mask = torch.tensor([False, True, False, True], device=env.device)
    env.reset_worlds(mask)
    after = env._joint_q
    torch.testing.assert_close(after[~mask], before[~mask])
    assert torch.equal(env.episode_length_buf[~mask], ep_before[~mask])
    assert torch.all(env.episode_length_buf[mask] == 0)
    assert not torch.allclose(after[mask], before[mask])
    with pytest.raises(ValueError, match="mask"):
        env.reset_worlds(torch.ones(3, dtype=torch.bool, device=env.device))


def test_nan_world_is_reset_alone(stand_env):
    env = stand_env
    env.reset()
    env.step(torch.zeros(4, 29, device=env.device))
    healthy = env._joint_q[[0, 1, 3]].clone()
    env._joint_qd[2, 8] = float("nan")
    count = int(env.non_finite_resets)
    obs, rew, dones, extras = env.step(torch.zeros(4, 29, device=env.device))
    assert dones.tolist() == [0, 0, 1, 0]
    assert int(env.non_finite_resets) == count + 1
    assert torch.isfinite(rew).all() and torch.isfinite(obs["policy"]).all()
    assert torch.isfinite(env._joint_q).all()
    # the healthy worlds moved on normally (tiny motion under the hold), not reset
    assert (env._joint_q[[0, 1, 3]] - healthy).abs().max() < 0.05
    obs, rew, dones, _ = env.step(torch.zeros(4, 29, device=env.device))
    assert not dones.any()


def test_actions_with_nan_are_sanitised(stand_env):
    env = stand_env
    env.reset()
    a = torch.zeros(4, 29, device=env.device)
    a[1, 3] = float("nan")
    a[2, 0] = float("inf")
    before = env.non_finite_actions.clone()
    _, rew, dones, extras = env.step(a)
    assert torch.isfinite(rew).all() and not dones.any()
    assert (env.non_finite_actions - before).tolist() == [0, 1, 1, 0]  # counted per world, not silently zeroed
    assert float(extras["log"]["Metrics/non_finite_actions"]) == 2
    _, _, _, extras = env.step(torch.zeros(4, 29, device=env.device))
    assert float(extras["log"]["Metrics/non_finite_actions"]) == 0
    with pytest.raises(ValueError, match="actions"):
        env.step(torch.zeros(4, 28, device=env.device))


def test_determinism_under_seed():
    def run(seed):
        cfg = g1_flat(num_envs=2, device="cpu", seed=seed)
        env = G1Env(cfg)
        gen = torch.Generator().manual_seed(123)
        for _ in range(15):
            obs, rew, _, _ = env.step(0.5 * torch.randn(2, 29, generator=gen))
        return obs["policy"].clone(), rew.clone(), env.commands.clone()

    a, b, c = run(7), run(7), run(8)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1]) and torch.equal(a[2], b[2])
    assert not torch.equal(a[2], c[2])


def test_solver_options_keep_standing_physics_and_quiet_iteration_warnings(stand_env):
    from mujoco_warp import OverflowType

    warn = int(stand_env.sim.solver.mjw_model.opt.warn_overflow)
    assert not warn & (OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS), "routine iteration limits must not print"
    assert warn & OverflowType.NEFC, "constraint-capacity overflows must still print"
    env = G1Env(g1_stand(num_envs=2, device=str(stand_env.device), solver_integrator="euler", solver_jacobian="sparse"))
    env.reset()
    zeros = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    sums = []
    for _ in range(50):  # 1 s
        _, _, dones, _ = env.step(zeros)
        assert not dones.any()
        sums.append(env.grf_mean.sum(1).clone())
    ratio = torch.stack(sums[25:]).mean(0) / (total_mass(env) * G)
    assert torch.all((ratio - 1).abs() < 0.03), ratio


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("num_envs", 0, "num_envs"),
        ("sim_dt", -0.002, "sim_dt"),
        ("decimation", 3, "decimation"),
        ("action_mode", "torque", "action_mode"),
        ("gains", "floppy", "gains"),
        ("footwear", (), "footwear"),
        ("solver_integrator", "rk4", "solver_integrator"),
        ("solver_jacobian", "banded", "solver_jacobian"),
    ],
)
def test_invalid_config_names_the_field(field, value, match):
    cfg = G1EnvConfig(**{field: value})
    with pytest.raises(ValueError, match=match):
        cfg.validate()


def test_invalid_nested_config_and_device():
    cfg = G1EnvConfig()
    cfg.rewards.weights["no_such_term"] = 1.0
    with pytest.raises(ValueError, match="rewards.weights"):
        cfg.validate()
    cfg = G1EnvConfig()
    cfg.commands.lin_vel_x = (1.0, -1.0)
    with pytest.raises(ValueError, match="commands.lin_vel_x"):
        cfg.validate()
    for bad in ("gpu", "cuda:x", "cuda:99"):
        with pytest.raises(ValueError, match="device"):
            G1Env(G1EnvConfig(num_envs=1, device=bad))


def test_command_sampling_has_standing_and_single_axis_shares():
    env = G1Env(g1_flat(num_envs=8, device="cpu", seed=3))
    c = env.cfg.commands
    samples = []
    for _ in range(300):
        env._command_timer.zero_()  # every world due
        env._resample_commands()
        samples.append(env.commands.clone())
    cmd = torch.cat(samples)  # (2400, 3)
    lo = torch.tensor([c.lin_vel_x[0], c.lin_vel_y[0], c.ang_vel_z[0]])
    hi = torch.tensor([c.lin_vel_x[1], c.lin_vel_y[1], c.ang_vel_z[1]])
    assert ((cmd >= lo) & (cmd <= hi)).all()
    nonzero = cmd != 0
    standing = (~nonzero).all(1).float().mean()
    single = nonzero.sum(1) == 1
    assert abs(standing - c.standing_fraction) < 0.03, standing
    expected_single = (1 - c.standing_fraction) * c.single_axis_fraction
    assert abs(single.float().mean() - expected_single) < 0.03, single.float().mean()
    per_axis = nonzero[single].float().mean(0)  # each axis about a third of the single-axis commands
    assert ((per_axis - 1 / 3).abs() < 0.08).all(), per_axis


def test_posture_terms_split_hips_from_waist_and_arms():
    from quietwalk_warp.envs.rewards import hip_deviation, joint_deviation

    env = G1Env(g1_flat(num_envs=2, device="cpu", seed=1))
    env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        env.step(0.5 * torch.randn(2, 29, generator=gen))
    dev = (env.q - env.default_q).abs()
    hips = [1, 2, 7, 8]  # left/right hip roll and yaw
    rest = [12, 13, 14] + list(range(15, 29))  # waist, arms
    torch.testing.assert_close(hip_deviation(env), dev[:, hips].sum(1))
    torch.testing.assert_close(joint_deviation(env), dev[:, rest].sum(1))
    assert env.cfg.rewards.weights["hip_deviation"] > env.cfg.rewards.weights["joint_deviation"]  # lighter penalty


def test_config_dict_round_trip():
    cfg = g1_flat(num_envs=8, device="cpu")
    cfg.commands.fixed = (1.2, 0.0, 0.0)
    back = G1EnvConfig.from_dict(cfg.to_dict())
    assert back == cfg
    with pytest.raises(ValueError, match="unknown"):
        G1EnvConfig.from_dict({**cfg.to_dict(), "bogus": 1})


def test_cpu_device_never_touches_cuda(stand_env):
    if stand_env.cfg.device != "cpu":
        pytest.skip("the CPU case")
    assert stand_env.device.type == "cpu"
    assert stand_env.sim.model.device.is_cpu
    assert math.isclose(stand_env.dt, 0.02)


def test_impact_reward_per_world_alpha_ground_truth_and_provider(stand_env):
    """r_impact = -alpha_w (f_L^2 + f_R^2): on the ground truth (computed inside the captured step) and on the forces
    of a plugged-in GRF provider (Warp kernel), alpha per world."""
    env = stand_env
    env.reset()
    env.impact_alpha.copy_(torch.tensor([0.0, 1e-5, 2e-5, 4e-5], device=env.device))
    env.step(torch.zeros(4, 29, device=env.device))
    expected = -env.impact_alpha * (env.grf_max**2).sum(1)
    torch.testing.assert_close(env.impact_reward(), expected, rtol=1e-5, atol=1e-9)
    assert env.impact_reward()[0] == 0.0 and torch.all(env.impact_reward()[1:] < 0)
    forces = torch.tensor([[100.0, 50.0], [10.0, 0.0], [0.0, 0.0], [300.0, 400.0]], device=env.device)
    env.grf_provider = lambda e: forces
    try:
        torch.testing.assert_close(env.impact_reward(), -env.impact_alpha * (forces**2).sum(1))
    finally:
        env.grf_provider = None
        env.impact_alpha.zero_()


def test_impact_scope_touchdown_prices_only_the_landing_steps(stand_env):
    """rewards.impact_scope="touchdown": per foot, only the step it touched down in and the one after are priced.
    Standing worlds touch down in the first step after a reset (contact starts False), then stand: priced in steps 1
    and 2, free from step 3 on; the same mask applies to a plugged-in provider's forces."""
    env = stand_env
    env.reset()
    env.impact_alpha.fill_(1e-5)
    env.cfg.rewards.impact_scope = "touchdown"
    zeros = torch.zeros(4, 29, device=env.device)
    try:
        for k in range(1, 4):
            env.step(zeros)
            window = env.touchdown_window
            assert torch.all(window == (1.0 if k < 3 else 0.0)), (k, window)
            torch.testing.assert_close(env.impact_reward(), -env.impact_alpha * ((env.grf_max * window) ** 2).sum(1))
        assert torch.all(env.impact_reward() == 0.0) and torch.all(env.grf_max.sum(1) > 0)  # standing is free
        env.grf_provider = lambda e: torch.full((4, 2), 300.0, device=env.device)
        assert torch.all(env.impact_reward() == 0.0)
    finally:
        env.grf_provider = None
        env.cfg.rewards.impact_scope = "all"
        env.impact_alpha.zero_()
    cfg = g1_flat(num_envs=2, device="cpu")
    cfg.rewards.impact_scope = "landing"
    with pytest.raises(ValueError, match="impact_scope"):
        cfg.validate()


def test_grf_provider_sees_this_steps_frame(stand_env):
    """The impact term judges the step just simulated: when the rewards run, the predictor's histories already end in
    this step's q and torques (the frame its training windows end at), not the previous step's."""
    env = stand_env
    env.reset()
    seen = {}

    def provider(e):
        seen["q"] = e.proprio_history[:, -1, :29].clone()
        seen["tau"] = e.input_history[:, -1, :29].clone()
        return torch.zeros(e.num_envs, 2, device=e.device)

    env.grf_provider = provider
    try:
        actions = 0.3 * torch.ones(4, 29, device=env.device)
        for _ in range(2):
            env.step(actions)
            torch.testing.assert_close(seen["q"], env.q)
            torch.testing.assert_close(seen["tau"], env.torque)
    finally:
        env.grf_provider = None


def test_foot_clearance_term():
    """Only swing feet count; a moving foot at the target height costs nothing; low, fast swing feet cost most."""
    from types import SimpleNamespace

    from quietwalk_warp.envs.config import RewardConfig
    from quietwalk_warp.envs.rewards import foot_clearance

    env = SimpleNamespace(cfg=SimpleNamespace(rewards=RewardConfig()))
    env.sole_pos = torch.tensor([[[0.0, 0.0, 0.1], [0.0, 0.0, 0.0]], [[0.0, 0.0, 0.02], [0.0, 0.0, 0.02]]])
    env.sole_vel = torch.tensor([[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    env.contact = torch.tensor([[False, True], [False, False]])
    value = foot_clearance(env)
    torch.testing.assert_close(value, torch.tensor([0.0, 0.08**2 * math.tanh(2.0)]))


def _rotate_into(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Reference: world vectors v (..., 3) into the frames of the quaternions q (..., 4) (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q_xyzw.reshape(-1, 4)).inv().apply(v.reshape(-1, 3)).reshape(v.shape)


@pytest.mark.parametrize("device", DEVICES)
def test_pelvis_and_foot_frame_vectors_match_reference(device):
    """The in-graph kernel's base_lin_vel / base_ang_vel / projected_gravity / foot_gravity equal the rotation of
    the state's world vectors by the pelvis (foot) quaternions, after steps with random actions and after resets."""
    env = G1Env(g1_flat(num_envs=3, device=device))
    env.reset()
    gen = torch.Generator().manual_seed(1)
    for i in range(12):
        env.step((torch.rand(3, 29, generator=gen) * 2 - 1).to(device))
        if i == 6:
            env.reset_worlds(torch.tensor([True, False, True], device=device))
        jq, jqd = env._joint_q.cpu().numpy(), env._joint_qd.cpu().numpy()
        quat = jq[:, 3:7]
        np.testing.assert_allclose(env.base_lin_vel.cpu().numpy(), _rotate_into(quat, jqd[:, :3]), atol=1e-4)
        np.testing.assert_allclose(env.base_ang_vel.cpu().numpy(), _rotate_into(quat, jqd[:, 3:6]), atol=1e-4)
        down = np.tile([0.0, 0.0, -1.0], (3, 1))
        np.testing.assert_allclose(env.projected_gravity.cpu().numpy(), _rotate_into(quat, down), atol=1e-5)
        foot_q = env._body_q[:, env.sim.foot_body, 3:7].cpu().numpy()
        np.testing.assert_allclose(
            env.foot_gravity.cpu().numpy(), _rotate_into(foot_q, np.tile([0.0, 0.0, -1.0], (3, 2, 1))), atol=1e-5
        )


def test_compiled_rewards_equal_eager():
    """cfg.compile_rewards: the same rewards and per-term sums as the eager terms, step by step."""
    envs = [G1Env(g1_flat(num_envs=2, device="cpu", compile_rewards=c)) for c in (False, True)]
    for env in envs:
        env.reset()
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        a = torch.rand(2, 29, generator=gen) * 2 - 1
        (_, r0, _, _), (_, r1, _, _) = (env.step(a) for env in envs)
        torch.testing.assert_close(r1, r0, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(envs[1].episode_sums, envs[0].episode_sums, rtol=1e-5, atol=1e-6)


def test_snapshot_from_before_torque_history_still_loads():
    """Env snapshots written before ``torque_history`` existed load (the field is left as it is)."""
    env = G1Env(g1_stand(num_envs=2, device="cpu"))
    env.reset()
    for _ in range(3):
        env.step(torch.zeros(2, 29))
    snap = env.state_dict()
    assert "torque_history" in snap and torch.equal(snap["torque_history"][:, -1], env.torque.cpu())
    old = {k: v for k, v in snap.items() if k != "torque_history"}
    env.step(torch.zeros(2, 29))
    env.load_state_dict(old)
    torch.testing.assert_close(env._joint_q.cpu(), snap["_joint_q"])


def test_accelerometer_reads_zero_in_free_fall_and_g_at_rest():
    """imu_acc is the specific force a - g: ~0 for a robot falling freely, -g (pelvis frame) standing still."""
    env = G1Env(g1_stand(num_envs=2, device="cpu"))
    env.reset()
    zeros = torch.zeros(2, 29)
    for _ in range(100):  # settle onto the ground (2 s)
        env.step(zeros)
    torch.testing.assert_close(env.imu_acc, -G * env.projected_gravity, atol=0.5, rtol=0.0)
    env._joint_q[1, 2] += 1.0  # world 1: lifted 1 m, at rest; world 0 stays on the ground
    env._joint_qd.zero_()
    env._world_mask.copy_(torch.tensor([False, True, False]))
    env.sim.reset_worlds()
    torch.testing.assert_close(env.imu_acc[1], -G * env.projected_gravity[1], atol=1e-4, rtol=0.0)  # reset: at rest
    env.step(zeros)
    assert env.contact[0].all() and not env.contact[1].any()
    # free fall: the centre of mass falls at g; the pelvis feels only what the PD-held joints push it with
    assert env.imu_acc[1].norm() < 1.0, env.imu_acc[1]
    assert (env.imu_acc[0] + G * env.projected_gravity[0]).norm() < 1.0, env.imu_acc[0]  # world 0 still stands


def test_observation_noise_is_uniform_within_each_channels_half_width():
    """The policy frame's noise: within +-half-width per channel, spread over it, none where the width is 0."""
    from quietwalk_warp.envs.config import NoiseConfig

    cfg = g1_stand(num_envs=64, device="cpu")
    cfg.noise = NoiseConfig(enabled=True, joint_pos=0.01, joint_vel=0.0, ang_vel=0.2, gravity=0.05)
    env = G1Env(cfg)
    env.reset()
    obs, *_ = env.step(torch.zeros(64, 29))
    frame = obs["policy"][:, -98:]  # the newest frame: 96 + the gait clock
    clean = torch.cat([env.q - env.default_q, env.qd, env.base_ang_vel, env.projected_gravity], dim=1)
    noise = frame[:, :64] - clean
    for part, width in ((slice(0, 29), 0.01), (slice(29, 58), 0.0), (slice(58, 61), 0.2), (slice(61, 64), 0.05)):
        n = noise[:, part]
        assert n.abs().max() <= width + 1e-5, (part, n.abs().max())
        if width > 0:
            assert n.abs().max() > 0.8 * width and abs(float(n.mean())) < 0.1 * width, (part, n.abs().max(), n.mean())
    torch.testing.assert_close(frame[:, 64:67], env.commands)  # commands and the last action carry no noise


def test_input_history_layout_is_the_predictors():
    """G1Env.input_history holds, per frame, the fields of grf.data.EXTRA_INPUT_FIELDS in that order (the GRF
    predictor's env provider slices it by that layout)."""
    from quietwalk_warp.grf.data import EXTRA_INPUT_FIELDS, field_slices

    env = G1Env(g1_stand(num_envs=2, device="cpu"))
    env.reset()
    env.step(torch.zeros(2, 29))
    slices = field_slices(EXTRA_INPUT_FIELDS)
    newest = env.input_history[:, -1]
    assert newest.shape[1] == max(s.stop for s in slices.values())
    for name, value in (("tau", env.torque), ("tau_mean", env.torque_mean), ("imu_acc", env.imu_acc)):
        torch.testing.assert_close(newest[:, slices[name]], value)


def test_touchdown_metrics_are_means_over_touchdowns_and_hold_without_any(stand_env):
    """Metrics/landing_force and Metrics/touchdown_speed: means over this step's touchdown feet (one masked pass
    for both); with no touchdown the previous values stay."""
    env = stand_env
    saved = [t.clone() for t in (env.first_contact, env.landing_force, env._touchdown_speed)]
    try:
        n = env.num_envs
        env.first_contact.zero_()
        env.first_contact[0, 1] = env.first_contact[n - 1, 0] = 1.0
        env.landing_force.copy_(torch.arange(2 * n, dtype=torch.float32, device=env.device).reshape(n, 2))
        env._touchdown_speed.copy_(0.1 * env.landing_force)
        env._log_contacts()
        expected = 0.5 * (float(env.landing_force[0, 1]) + float(env.landing_force[n - 1, 0]))
        assert float(env._log["Metrics/landing_force"]) == pytest.approx(expected)
        assert float(env._log["Metrics/touchdown_speed"]) == pytest.approx(0.1 * expected)
        env.first_contact.zero_()
        env.landing_force.fill_(1e3)
        env._log_contacts()
        assert float(env._log["Metrics/landing_force"]) == pytest.approx(expected)  # held
    finally:
        for t, v in zip((env.first_contact, env.landing_force, env._touchdown_speed), saved):
            t.copy_(v)


def test_compiled_step_equals_eager():
    """cfg.compile_step (opt-in): torch.compile over the torch side of the step, the Warp physics and reset kernels
    as graph breaks, gives the eager step's observations, rewards and dones, resets included."""
    runs = []
    for compile_step in (False, True):
        env = G1Env(g1_flat(num_envs=4, device="cpu", seed=3, compile_step=compile_step))
        env.reset()
        gen = torch.Generator().manual_seed(0)
        out = []
        for _ in range(40):
            obs, reward, dones, _ = env.step(0.5 * torch.randn(4, env.num_actions, generator=gen))
            out.append((obs["policy"].clone(), reward.clone(), dones.clone()))
        runs.append(out)
    assert sum(int(d.sum()) for _, _, d in runs[0]) > 0  # resets happened
    for (o1, r1, d1), (o2, r2, d2) in zip(*runs):
        assert torch.equal(d1, d2)
        torch.testing.assert_close(r2, r1, atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(o2, o1, atol=1e-4, rtol=1e-4)
