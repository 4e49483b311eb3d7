"""The gait clock's phase (envs.gait): exact frac(t / period) at one period; with ``period_fast`` a period that
follows the planar command speed, integrated so the phase stays continuous when the command changes; the env's
buffer through steps, resets and snapshots; sim2sim's own clock (written from the export's layout) agrees."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from quietwalk_warp.envs.config import G1EnvConfig, GaitConfig
from quietwalk_warp.envs.gait import advance_phase, stride_period, sync_phase

from quietwalk_warp.eval.sim2sim import MujocoG1

DT = 0.02
FAST = GaitConfig(period_fast=0.65)


def _commands(*speeds_xy) -> torch.Tensor:
    return torch.tensor([[vx, vy, 0.3] for vx, vy in speeds_xy], dtype=torch.float32)


def _fake_env(gait: GaitConfig, commands: torch.Tensor) -> SimpleNamespace:
    n = commands.shape[0]
    return SimpleNamespace(cfg=SimpleNamespace(gait=gait), dt=DT, commands=commands,
                           episode_length_buf=torch.zeros(n, dtype=torch.long), gait_phase=torch.zeros(n))  # fmt: skip


def test_stride_period_follows_the_planar_command_speed():
    cmd = _commands((0.0, 0.0), (1.0, 0.0), (1.25, 0.0), (0.0, 1.25), (1.5, 0.0), (2.0, 0.0), (-1.25, 0.0))
    np.testing.assert_allclose(stride_period(FAST, cmd).numpy(), [0.8, 0.8, 0.725, 0.725, 0.65, 0.65, 0.725],
                               rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(stride_period(GaitConfig(), cmd).numpy(), 0.8)  # off: one period


def test_one_period_is_exactly_the_episode_time_and_a_fast_clock_integrates_through_a_command_change():
    env = _fake_env(GaitConfig(), _commands((1.5, 0.0), (0.5, 0.0)))
    for k in range(1, 61):
        env.episode_length_buf += 1
        advance_phase(env)
    expected = torch.remainder(torch.full((2,), 60.0) * DT / 0.8, 1.0)
    assert torch.equal(env.gait_phase, expected)  # bit for bit the stateless clock the shipped D1 was trained on
    env = _fake_env(FAST, _commands((0.5, 0.0), (1.5, 0.0)))
    phase, trace = np.zeros(2), []
    for k in range(60):
        if k == 25:  # world 0's command speeds up mid-episode
            env.commands[0, 0] = 1.5
        env.episode_length_buf += 1
        advance_phase(env)
        periods = np.array([0.8 if k < 25 else 0.65, 0.65])
        phase = (phase + DT / periods) % 1.0
        trace.append(env.gait_phase.clone())
    np.testing.assert_allclose(env.gait_phase.numpy(), phase, atol=1e-5)
    steps = torch.remainder(torch.diff(torch.stack(trace), dim=0), 1.0)  # the phase never jumps
    assert float(steps.max()) < DT / 0.65 + 1e-5 and float(steps.min()) > DT / 0.8 - 1e-5
    sync_phase(env)  # random episode starts: as if the current command had held since the episode began
    np.testing.assert_allclose(env.gait_phase.numpy(), [(60 * DT / 0.65) % 1.0] * 2, atol=1e-5)


def test_sim2sim_clock_matches_the_env_clock():
    for gait in (GaitConfig(), FAST):
        env = _fake_env(gait, _commands((0.6, 0.0)))
        mj = SimpleNamespace(steps=0, phase=0.0, dt=DT, period=gait.period, period_fast=gait.period_fast,
                             speeds=gait.speeds, command=np.array([0.6, 0.0, 0.0]))  # fmt: skip
        for k in range(80):
            speed = 0.6 if k < 30 else 1.3
            env.commands[0, 0], mj.command = speed, np.array([speed, 0.0, 0.0])
            env.episode_length_buf += 1
            advance_phase(env)
            mj.steps += 1
            mj.phase = MujocoG1.clock_phase(mj)
            gap = abs(mj.phase - float(env.gait_phase[0]))
            assert min(gap, 1.0 - gap) < 1e-5, (gait.period_fast, k)  # the same angle (float32 may read 1 - 6e-8 for 0)


@pytest.mark.parametrize("bad, match", [({"period_fast": -0.1}, "period_fast"), ({"period_fast": float("nan")}, "period_fast"),
                                        ({"period_fast": 0.65, "speeds": (1.5, 1.5)}, "gait.speeds"),
                                        ({"period_fast": 0.65, "speeds": (-0.5, 1.0)}, "gait.speeds")])  # fmt: skip
def test_bad_speed_dependent_clock_is_named(bad, match):
    with pytest.raises(ValueError, match=match):
        G1EnvConfig(num_envs=1, device="cpu", gait=GaitConfig(**bad)).validate()


def test_env_phase_through_steps_resets_and_snapshots(stand_env):
    env = stand_env
    saved_gait = env.cfg.gait
    env.cfg.gait = dataclasses.replace(saved_gait, period_fast=0.65)
    if env._step_graph is not None:  # the captured step holds the one-period branch
        env._step_graph.invalidate()
    try:
        env.reset()
        env.commands.copy_(_commands((1.5, 0.0), (1.5, 0.0), (0.5, 0.0), (0.5, 0.0)).to(env.device))
        zero = torch.zeros(4, 29, device=env.device)
        for _ in range(10):
            env.step(zero)
        expected = torch.tensor([10 * DT / 0.65] * 2 + [10 * DT / 0.8] * 2)
        torch.testing.assert_close(env.gait_phase.cpu(), expected, atol=1e-5, rtol=0)
        snapshot = env.state_dict()
        for _ in range(3):
            env.step(zero)
        env.load_state_dict(snapshot)
        torch.testing.assert_close(env.gait_phase.cpu(), expected, atol=1e-6, rtol=0)
        mask = torch.tensor([True, False, True, False], device=env.device)
        env.reset_worlds(mask)
        assert torch.all(env.gait_phase[mask] == 0) and torch.all(env.gait_phase[~mask] > 0)
        # a snapshot written before the phase existed: set from the episode time
        del snapshot["gait_phase"]
        env.load_state_dict(snapshot)
        torch.testing.assert_close(env.gait_phase.cpu(), expected, atol=1e-5, rtol=0)
    finally:
        env.cfg.gait = saved_gait
        if env._step_graph is not None:
            env._step_graph.invalidate()
        env.reset()
