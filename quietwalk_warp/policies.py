"""One loader for every policy artifact: a TorchScript or ONNX export (with its layout JSON) or a training checkpoint.

    pol = load_policy("quietwalk_warp/models/d1_policy.pt")
    actions = pol(obs)              # obs (N, obs_size) float -> actions (N, 29), on obs' device
    cfg = pol.env_config(num_envs=16, device="cpu")   # the env the policy was made for (frame layout, gains, clock)

Sits below ``rl/`` and ``grf/`` (it imports only the robot facts, the env config, ``io`` and rsl-rl), so both and
``eval/`` read policies the same way. Checkpoints load through ``io.safe_torch_load`` (no pickle code runs); a
TorchScript file is checked to be a zip archive before ``torch.jit.load`` sees it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch

from . import robot
from .io import safe_torch_load

CHECKPOINT_FORMAT = "quietwalk-ppo-checkpoint"
"""``format`` of a training checkpoint (``rl.train``)."""
FRAME_WITHOUT_CLOCK = 2 * robot.NUM_JOINTS + 9 + robot.NUM_JOINTS
"""Entries of one policy frame without the gait clock: q - q0, qd, base ang vel, gravity, command, last action (96)."""
CLOCK_SIZE = 2
"""[sin, cos] of the gait phase, appended to each frame when the env's gait clock is on."""
_ZIP_MAGIC = b"PK\x03\x04"


@dataclass
class Policy:
    """A loaded policy: ``act(obs (N, obs_size)) -> actions (N, 29)`` plus what the env must look like for it.

    Attributes:
        act: the callable (no grad; returns actions on the observations' device).
        kind: "torchscript", "onnx" or "checkpoint".
        name: the file's stem, or TASK@ITERATION for a file named checkpoint*.pt (tables and plots label policies by it).
        path: the file.
        layout: the export's layout JSON (``rl.export.policy_layout``); for a checkpoint, one built from its config.
        base_env: the env config the policy was trained or exported for (G1EnvConfig).
    """

    act: Callable[[torch.Tensor], torch.Tensor]
    kind: str
    name: str
    path: Path
    layout: dict
    base_env: Any
    meta: dict = field(default_factory=dict)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return self.act(obs)

    def env_config(self, **overrides):
        """A fresh copy of ``base_env`` with evaluation settings overridden (``num_envs``, ``device``, ...)."""
        import copy

        cfg = copy.deepcopy(self.base_env)
        return dataclasses.replace(cfg, **overrides)


def env_config_from_layout(layout: dict):
    """The G1EnvConfig a layout JSON describes: action mode/clip/scale, gains, rates, history length and the gait
    clock (on iff the frame holds a ``gait_clock`` entry or has 2 entries beyond the 96 of a clock-free frame).

    Raises:
        ValueError: a frame size that matches neither layout, or an inconsistent size.
    """
    from .envs.config import G1EnvConfig, GaitConfig

    obs = layout.get("obs", {})
    frame = int(obs.get("frame_size", FRAME_WITHOUT_CLOCK))
    names = [e.get("name") for e in obs.get("frame", [])]
    if frame not in (FRAME_WITHOUT_CLOCK, FRAME_WITHOUT_CLOCK + CLOCK_SIZE):
        raise ValueError(f"policy layout: frame_size {frame} is neither {FRAME_WITHOUT_CLOCK} (no gait clock) nor "
                         f"{FRAME_WITHOUT_CLOCK + CLOCK_SIZE} (with it)")  # fmt: skip
    clock = "gait_clock" in names or frame == FRAME_WITHOUT_CLOCK + CLOCK_SIZE
    history = int(obs.get("history_length", 6))
    if "size" in obs and int(obs["size"]) != frame * history:
        raise ValueError(f"policy layout: obs.size {obs['size']} != frame_size {frame} x history_length {history}")
    gait = GaitConfig(**layout["gait"]) if isinstance(layout.get("gait"), dict) else GaitConfig()
    gait = dataclasses.replace(gait, enabled=clock)
    sim_dt = float(layout.get("sim_dt", 0.002))
    action = layout.get("action", {})
    scale = str(action.get("scale", "1.0")).split("*")[0].strip()
    cfg = G1EnvConfig(
        sim_dt=sim_dt, decimation=int(round(float(layout.get("control_dt", 0.02)) / sim_dt)), history_length=history,
        action_mode=layout.get("action_mode", action.get("mode", "delta")), action_clip=float(action.get("clip", 5.0)),
        action_scale=float(scale), gains=layout.get("gains", "quietwalk"), gait=gait,
        foot_collision=layout.get("foot_collision", "auto"),  # the feet it trained on (older exports: not recorded)
    )  # fmt: skip
    return cfg.validate()


def load_policy(path: str | Path, device: str = "cpu") -> Policy:
    """Load ``path`` by its contents: a zip archive is TorchScript, ``.onnx`` is ONNX, anything else must be a
    training checkpoint. A checkpoint's actor runs on ``device``; exports run on the CPU.

    Raises:
        FileNotFoundError: no such file. ValueError: a file of none of the three kinds (named), or a bad layout.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy not found: {path}")
    with open(path, "rb") as f:
        head = f.read(4)
    if path.suffix == ".onnx":
        return _load_onnx(path)
    if head == _ZIP_MAGIC:
        if _is_torchscript(path):  # (torch.load would hand a TorchScript archive to torch.jit.load itself)
            return _load_torchscript(path)
        try:
            ckpt = safe_torch_load(path)
        except ValueError:
            ckpt = None
        if isinstance(ckpt, dict) and ckpt.get("format") == CHECKPOINT_FORMAT:
            return _load_checkpoint(path, ckpt, device)
        return _load_torchscript(path)
    raise ValueError(f"policy {path}: neither a TorchScript export, an ONNX file nor a QuietWalk checkpoint")


def _is_torchscript(path: Path) -> bool:
    """A TorchScript archive holds its code (``<name>/code/...``); a ``torch.save`` archive does not."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return any("/code/" in n for n in z.namelist())
    except zipfile.BadZipFile:
        return False


def read_layout(path: Path) -> dict:
    """The layout JSON beside an export (``policy.pt`` -> ``policy.json``); {} when there is none."""
    js = path.with_suffix(".json")
    if not js.is_file():
        return {}
    try:
        return json.loads(js.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"policy layout {js}: not valid JSON ({e})") from None


def _checked(fn: Callable[[torch.Tensor], torch.Tensor], size: int | None, name: str):
    def act(obs: torch.Tensor) -> torch.Tensor:
        if size is not None and obs.shape[-1] != size:
            raise ValueError(f"policy {name}: expects observations of size {size}, got {obs.shape[-1]}")
        with torch.no_grad():
            return fn(obs)

    return act


def _load_torchscript(path: Path) -> Policy:
    layout = read_layout(path)
    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as e:
        raise ValueError(f"policy {path}: not a TorchScript file ({type(e).__name__})") from None
    module.eval()
    size = layout.get("obs", {}).get("size")
    act = _checked(lambda obs: module(obs.to("cpu", torch.float32)).to(obs.device), size, path.name)
    return Policy(act, "torchscript", path.stem, path, layout, env_config_from_layout(layout))


def _load_onnx(path: Path) -> Policy:
    """ONNX through onnxruntime when installed, else onnx's reference evaluator (exact, slower; fine for an MLP)."""
    import numpy as np

    layout = read_layout(path)
    try:
        import onnxruntime as ort  # noqa: F401

        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        in_name = sess.get_inputs()[0].name
        run = lambda x: sess.run(None, {in_name: x})[0]  # noqa: E731
    except ImportError:
        import onnx
        from onnx.reference import ReferenceEvaluator

        try:
            model = onnx.load(str(path))
        except Exception as e:
            raise ValueError(f"policy {path}: not an ONNX file ({type(e).__name__})") from None
        ref = ReferenceEvaluator(model)
        in_name = model.graph.input[0].name
        run = lambda x: ref.run(None, {in_name: x})[0]  # noqa: E731
    size = layout.get("obs", {}).get("size")

    def fn(obs: torch.Tensor) -> torch.Tensor:
        x = obs.detach().to("cpu", torch.float32).numpy()
        return torch.as_tensor(np.asarray(run(x), dtype=np.float32)).to(obs.device)

    return Policy(_checked(fn, size, path.name), "onnx", path.stem, path, layout, env_config_from_layout(layout))


def _load_checkpoint(path: Path, ckpt: dict, device: str) -> Policy:
    """The actor of a training checkpoint, rebuilt as rsl-rl's MLPModel from the checkpoint's own PPO settings
    (``rl.config.PPOConfig.to_rsl_rl``'s actor) without building an env."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from .envs.config import G1EnvConfig

    tc = ckpt.get("train_config") or {}
    try:
        env_cfg = G1EnvConfig.from_dict(tc["env"])
        ppo = tc["ppo"]
        size = int(ckpt["obs_dims"]["policy"])
        actor = MLPModel(
            TensorDict({"policy": torch.zeros(1, size)}, batch_size=[1]), {"actor": ["policy"]}, "actor",
            robot.NUM_JOINTS, hidden_dims=list(ppo["actor_hidden_dims"]), activation=ppo["activation"],
            obs_normalization=ppo["obs_normalization"],
            distribution_cfg={"class_name": "rsl_rl.modules.distribution.GaussianDistribution",
                              "init_std": ppo["init_noise_std"]},
        ).to(device)  # fmt: skip
        actor.load_state_dict(ckpt["alg"]["actor_state_dict"], strict=True)
    except (KeyError, TypeError, RuntimeError) as e:
        raise ValueError(f"checkpoint {path}: cannot rebuild its actor ({type(e).__name__}: {e})") from None
    actor.eval()

    def fn(obs: torch.Tensor) -> torch.Tensor:
        return actor(TensorDict({"policy": obs.to(device, torch.float32)}, batch_size=[obs.shape[0]])).to(obs.device)

    meta = {k: ckpt.get(k) for k in ("iteration", "total_steps", "git")}
    layout = {"obs": {"size": size, "history_length": env_cfg.history_length,
                      "frame_size": size // env_cfg.history_length}, "action_mode": env_cfg.action_mode}  # fmt: skip
    # "checkpoint" names every training checkpoint alike: label it by its task and iteration (g1-flat@482)
    name = f"{tc.get('task', path.stem)}@{ckpt.get('iteration', '?')}" if path.stem.startswith("checkpoint") else path.stem
    return Policy(_checked(fn, size, path.name), "checkpoint", name, path, layout, env_cfg, meta)
