"""Snapshots of a ``G1Env``: everything a resumed training run needs to continue exactly (physics state, MuJoCo's
warm start, the env's buffers and histories, its RNG, the domain randomization draws, the observation-latency frame).

Part of the env package (it reads the env's own buffers); ``G1Env.state_dict`` / ``load_state_dict`` call it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
import warp as wp

from .gait import sync_phase

if TYPE_CHECKING:  # pragma: no cover
    from .g1 import G1Env

SNAPSHOT = ("_joint_q", "_joint_qd", "_body_q", "q_des", "torque", "grf", "grf_max", "grf_mean", "sole_pos",
            "sole_vel", "actions", "last_actions", "qdd", "_qd_prev", "commands", "_command_timer", "contact",
            "first_contact", "feet_air_time", "last_air_time", "landing_force", "_touchdown_speed",
            "episode_length_buf", "impact_alpha", "proprio_history", "non_finite_resets")  # fmt: skip
"""Env buffers every snapshot holds."""
SNAPSHOT_SINCE_V2 = ("torque_history", "input_history", "imu_acc", "_base_vel_world_prev", "_q_des_hist",
                     "_sole_vz_prev", "touchdown_window", "gait_phase")
"""Buffers absent from (or shaped otherwise in) snapshots written before they existed: left as they are."""


def env_state_dict(env: G1Env) -> dict:
    """The snapshot of ``env`` (CPU tensors)."""
    d = {k: getattr(env, k).detach().clone().cpu() for k in SNAPSHOT + SNAPSHOT_SINCE_V2}
    d["_body_qd"] = wp.to_torch(env.sim.state_0.body_qd).clone().cpu()
    d["_qacc_warmstart"] = wp.to_torch(env.sim.solver.mjw_data.qacc_warmstart).clone().cpu()
    d["_policy_hist"] = env._policy_hist.clone().cpu()
    d["episode_sums"] = env.episode_sums.clone().cpu()
    d["reward_terms"] = list(env._reward_terms)
    d["log"] = {k: v.clone().cpu() for k, v in env._log.items()}
    d["generator"] = env.generator.get_state()
    d["num_envs"] = env.num_envs
    d["footwear"] = list(env.footwear)
    d["domain_rand"] = env.domain_rand.state_dict()
    if env._sensed_prev is not None:  # the frame a lagging world sees next (observation latency)
        d["_sensed_prev"] = env._sensed_prev.clone().cpu()
    return d


def load_env_state(env: G1Env, d: dict) -> None:
    """Write snapshot ``d`` into ``env`` (re-dressing worlds whose footwear differs; the step graph captured again).

    Raises:
        ValueError: the snapshot was saved for another number of worlds.
    """
    dev = env.device
    if d.get("num_envs") != env.num_envs:
        raise ValueError(f"env state: saved for {d.get('num_envs')} worlds, this env has {env.num_envs}")
    if d.get("footwear", env.footwear) != list(env.footwear):  # re-dress the worlds as they were saved
        env.sim.request_footwear(list(d["footwear"]))
        env._switch_footwear(torch.ones(env.num_envs, dtype=torch.bool, device=dev))
    for k in SNAPSHOT:
        getattr(env, k).copy_(d[k].to(dev))
    for k in SNAPSHOT_SINCE_V2:
        if k in d and tuple(d[k].shape) == tuple(getattr(env, k).shape):
            getattr(env, k).copy_(d[k].to(dev))
    if "gait_phase" not in d:  # saved before the clock had a phase of its own: from the episode time
        sync_phase(env)
    env.domain_rand.load_state_dict(d.get("domain_rand", {}))
    prev = d.get("_sensed_prev")
    if prev is not None and env._sensed_prev is not None and prev.shape == env._sensed_prev.shape:
        env._sensed_prev.copy_(prev.to(dev))
    wp.to_torch(env.sim.state_0.body_qd).copy_(d["_body_qd"].to(dev))
    wp.to_torch(env.sim.solver.mjw_data.qacc_warmstart).copy_(d["_qacc_warmstart"].to(dev))
    env._policy_hist.copy_(d["_policy_hist"].to(dev))
    if d.get("reward_terms") == list(env._reward_terms):
        env.episode_sums.copy_(d["episode_sums"].to(dev))
    for k, v in d["log"].items():
        if k in env._log:
            env._log[k].copy_(v.to(dev))
    env.generator.set_state(d["generator"])
    if env._step_graph is not None:  # captured again with the restored generator
        env._step_graph.invalidate()
    env._read_state()
    env._wrap_observations(*env._observation_tensors())
