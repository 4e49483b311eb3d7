"""Export a trained policy for deployment: TorchScript + ONNX + a JSON of the observation/action layout."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch

from .. import robot
from ..envs.sim_build import resolve_foot_collision
from ..io import atomic_write, atomic_write_json

OBS_LAYOUT = [
    ("q - q0", robot.NUM_JOINTS, "rad, joint order of quietwalk_warp.robot.JOINT_NAMES"),
    ("qd", robot.NUM_JOINTS, "rad/s"),
    ("base_ang_vel", 3, "rad/s, pelvis frame"),
    ("projected_gravity", 3, "unit gravity vector in the pelvis frame"),
    ("command", 3, "vx [m/s], vy [m/s], yaw rate [rad/s]"),
    ("last_action", robot.NUM_JOINTS, "the previous policy output (after clipping)"),
]


GAIT_CLOCK = ("gait_clock", 2, "[sin, cos](2 pi phi), phi = frac(t / period), t the time since the episode start [s]")


def policy_layout(env_cfg) -> dict:
    """What a deployment needs to build the policy input and use its output (``policies.env_config_from_layout``
    reads it back)."""
    layout = OBS_LAYOUT + ([GAIT_CLOCK] if env_cfg.gait.enabled else [])
    frame = sum(n for _, n, _ in layout)
    return {
        "obs": {"history_length": env_cfg.history_length, "frame_size": frame,
                "size": frame * env_cfg.history_length, "order": "oldest frame first",
                "frame": [{"name": n, "size": k, "unit": u} for n, k, u in layout]},
        "gait": dataclasses.asdict(env_cfg.gait),
        "action": {"size": robot.NUM_JOINTS, "mode": env_cfg.action_mode, "clip": env_cfg.action_clip,
                   "scale": f"{env_cfg.action_scale} * effort_limit / Kp per joint",
                   "target": "q_des = q_cur + scale*a" if env_cfg.action_mode == "delta" else "q_des = q0 + scale*a"},
        "control_dt": env_cfg.control_dt, "sim_dt": env_cfg.sim_dt, "gains": env_cfg.gains,
        "gains_table": robot.GAIN_PRESETS[env_cfg.gains], "default_pose": robot.DEFAULT_POSE.tolist(),
        "joint_names": list(robot.JOINT_NAMES), "action_mode": env_cfg.action_mode,
        "foot_collision": resolve_foot_collision(env_cfg),
    }  # fmt: skip


def build_actor_from_checkpoint(ckpt_path: str | Path, device: str = "cpu"):
    """The trained actor (rsl-rl MLPModel on ``device``, eval mode) and the checkpoint's training config.

    A one-world env on ``device`` gives the observation layout (on a GPU machine pass its CUDA device)."""
    from rsl_rl.algorithms import PPO

    from ..envs.g1 import G1Env
    from .config import TrainConfig
    from .train import read_checkpoint

    ckpt = read_checkpoint(ckpt_path)
    cfg = TrainConfig.from_dict(ckpt["train_config"])
    env_cfg = dataclasses.replace(cfg.env, num_envs=1, device=device)
    env = G1Env(env_cfg)
    rsl = cfg.ppo.to_rsl_rl()
    rsl["multi_gpu"] = None
    alg = PPO.construct_algorithm(env.get_observations(), env, rsl, device)
    alg.load(ckpt["alg"], {"actor": True}, strict=True)
    actor = alg.get_policy()
    actor.eval()
    return actor, cfg, ckpt


def export_checkpoint(ckpt_path: str | Path, out_dir: str | Path) -> dict[str, Path]:
    actor, cfg, ckpt = build_actor_from_checkpoint(ckpt_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jit = torch.jit.script(actor.as_jit().to("cpu"))
    pt = atomic_write(out / "policy.pt", lambda tmp: jit.save(tmp))
    onnx_model = actor.as_onnx(verbose=False).to("cpu").eval()

    def _onnx(tmp: str) -> None:
        torch.onnx.export(onnx_model, onnx_model.get_dummy_inputs(), tmp, export_params=True, opset_version=18,
                          input_names=onnx_model.input_names, output_names=onnx_model.output_names,
                          dynamo=False)  # fmt: skip

    onnx = atomic_write(out / "policy.onnx", _onnx)
    meta = policy_layout(cfg.env)
    meta.update(task=cfg.task, iteration=ckpt["iteration"], total_steps=ckpt["total_steps"],
                train_time_s=ckpt["train_time_s"], git=ckpt.get("git"),
                metrics=(ckpt.get("history") or [{}])[-1])  # fmt: skip
    js = atomic_write_json(out / "policy.json", meta)
    return {"torchscript": pt, "onnx": onnx, "layout": js}


def env_config_from_layout(meta: dict, num_envs: int = 1, device: str = "cpu"):
    """The env config an exported policy expects, from its layout JSON (``policies.env_config_from_layout``: action
    mode, history, gains, rates and the gait clock: an export whose frames carry no ``gait_clock`` was trained
    without one)."""
    from ..policies import env_config_from_layout as from_layout

    return dataclasses.replace(from_layout(meta), num_envs=num_envs, device=device)


def load_exported_policy(path: str | Path):
    """(callable obs[N, size] -> actions[N, 29], layout dict) from a TorchScript export and its JSON
    (``policies.load_policy`` reads every artifact kind)."""
    from ..policies import load_policy

    pol = load_policy(path)
    return pol.act, pol.layout
