"""PPO training of the G1 with rsl-rl's OnPolicyRunner, in resumable pieces.

A run is a chain of pieces: each piece loads the latest checkpoint (if any), trains until its iteration or wall-time
budget ends, and writes atomic checkpoints every ``checkpoint_every_s`` seconds / ``checkpoint_every_iterations``
iterations. A checkpoint holds the PPO state (actor, critic, optimiser, normaliser), the iteration, the curriculum
stage, the full env state and every RNG state, so ``--resume`` continues exactly where the run stopped.
"""

from __future__ import annotations

import contextlib
import io
import math
import random
import time
from pathlib import Path

import numpy as np
import torch

from ..envs.gait import sync_phase
from ..io import UnsafeFileError, atomic_torch_save, atomic_write_json, git_revision, previous_path, safe_torch_load
from .config import TrainConfig
from .curriculum import Curriculum

CHECKPOINT_FORMAT, CHECKPOINT_VERSION = "quietwalk-ppo-checkpoint", 1


TRACKING_WINDOW = 10
"""Iterations the curriculum's tracking gate averages over (``Trainer.gate_tracking``)."""


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _rng_state() -> dict:
    s = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        s["cuda"] = torch.cuda.get_rng_state_all()
    return s


def _set_rng_state(s: dict) -> None:
    random.setstate(s["python"])
    np.random.set_state(s["numpy"])
    torch.set_rng_state(s["torch"])
    if "cuda" in s and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(s["cuda"])


def read_checkpoint(path: str | Path) -> dict:
    """Load and check a checkpoint (never running code from it); a corrupted or foreign file raises ValueError naming
    the problem (and the previous generation, ``checkpoint.prev.pt``, where there is one)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        ckpt = safe_torch_load(path)
    except UnsafeFileError:
        raise
    except ValueError as e:
        prev = previous_path(path)
        hint = f"; the previous checkpoint is {prev}" if prev.is_file() and prev != path else ""
        raise ValueError(f"checkpoint {e}{hint}") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {path}: not a QuietWalk PPO checkpoint")
    if int(ckpt.get("version", 0)) > CHECKPOINT_VERSION:
        raise ValueError(f"checkpoint {path}: version {ckpt.get('version')} is newer than this library supports")
    return ckpt


def compact_checkpoint(ckpt: dict) -> dict:
    """A checkpoint small enough to keep in git (< 10 MB at the D1 network sizes): no env state (a resume starts from
    freshly reset worlds) and the Adam moments in bfloat16 (torch casts them back to the parameters' float32 when the
    optimiser loads them: the moments lose precision, never range). Networks, iteration, curriculum stage and history
    stay exact."""
    out = {k: v for k, v in ckpt.items() if k != "env_state"}
    alg = dict(out["alg"])
    opt = alg.get("optimizer_state_dict")
    if opt is not None:
        state = {i: {k: v.to(torch.bfloat16) if torch.is_tensor(v) and v.is_floating_point() and v.dim() > 0 else v
                     for k, v in s.items()} for i, s in opt["state"].items()}  # fmt: skip
        alg["optimizer_state_dict"] = {**opt, "state": state}
    out["alg"] = alg
    return out


def actor_checkpoint(ckpt: dict, dtype: torch.dtype = torch.float16) -> dict:
    """The policy of a checkpoint and its record, ~1 MB at the D1 network sizes (a compact one is ~7.6 MB): the actor's
    weights in ``dtype`` (``load_policy`` casts them back to float32), train config, iteration, git, curriculum and
    history; no critic, optimiser or env state, so it rolls out (eval, collect) but does not resume or warm-start."""
    actor = ckpt["alg"]["actor_state_dict"]
    out = {k: v for k, v in ckpt.items() if k not in ("alg", "env_state", "rng")}
    out["alg"] = {"actor_state_dict": {k: v.to(dtype) if v.is_floating_point() else v for k, v in actor.items()}}
    return out


class Trainer:
    """Env + OnPolicyRunner + curriculum + checkpoints."""

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, *, grf_provider=None, quiet: bool = False):
        from ..envs.g1 import G1Env
        from .distributed import QuietWalkRunner, rank_info

        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.quiet = quiet
        seed_everything(cfg.seed)
        cfg.env.seed = cfg.seed
        self.env = G1Env(cfg.env, grf_provider=grf_provider)
        self.rsl_cfg = cfg.ppo.to_rsl_rl()
        with contextlib.redirect_stdout(io.StringIO()):
            self.rank = rank_info()["rank"]
            log_dir = str(self.run_dir / "tb") if self.rank == 0 else None
            self.runner = QuietWalkRunner(self.env, self.rsl_cfg, log_dir=log_dir, device=cfg.env.device)
        self.curriculum = Curriculum(cfg.curriculum)
        self.curriculum.update(0, self.env, 0.0)
        self.iteration = 0
        self.total_steps = 0
        self.train_time_s = 0.0
        self.history: list[dict] = []
        self.tracking_window: list[float] = []  # the last iterations' rollout-mean tracking (gate_tracking)
        self._started = False
        self.on_iteration = None  # callable(row, end_iteration) after each iteration (a progress bar) instead of prints
        self.reward_critic: dict | None = None  # the frozen GRF critic feeding the impact term (models, SHA-256, head)

    # ------------------------------------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path | None = None, *, light: bool = False) -> Path:
        """Write the checkpoint atomically. ``light`` leaves out the env state (a few MB per 1k worlds): a run resumed
        from it continues with the same networks, optimiser, iteration and stage but freshly reset worlds."""
        path = Path(path) if path else self.run_dir / "checkpoint.pt"
        ckpt = {
            "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "iteration": self.iteration,
            "total_steps": self.total_steps, "train_time_s": self.train_time_s, "alg": self.runner.alg.save(),
            "train_config": self.cfg.to_dict(), "curriculum": self.curriculum.state_dict(),
            "env_state": self.env.state_dict(), "rng": _rng_state(), "git": git_revision(), "history": self.history,
            "obs_dims": {k: int(v.shape[-1]) for k, v in self.env.get_observations().items()},
            "init_source": getattr(self, "init_source", None), "tracking_window": list(self.tracking_window),
            "reward_critic": self.reward_critic,
        }  # fmt: skip
        if light:
            del ckpt["env_state"]
        atomic_torch_save(path, ckpt, keep_previous=True)
        atomic_write_json(self.run_dir / "config.json", self.cfg.to_dict())
        return path

    def load(self, path: str | Path) -> None:
        ckpt = read_checkpoint(path)
        dims = {k: int(v.shape[-1]) for k, v in self.env.get_observations().items()}
        if ckpt.get("obs_dims") != dims:
            raise ValueError(f"checkpoint {path}: observation sizes {ckpt.get('obs_dims')} differ from this env's {dims}")
        saved_envs = ckpt["train_config"]["env"]["num_envs"]
        try:
            self.runner.alg.load(ckpt["alg"], None, strict=True)
        except RuntimeError as e:
            raise ValueError(f"checkpoint {path}: network does not match this config ({e})") from e
        exact = saved_envs == self.env.num_envs and "env_state" in ckpt
        if exact:
            self.env.load_state_dict(ckpt["env_state"])
        self.curriculum.load_state_dict(ckpt["curriculum"], self.env)
        self.iteration = int(ckpt["iteration"])
        self.total_steps = int(ckpt["total_steps"])
        self.train_time_s = float(ckpt["train_time_s"])
        self.history = list(ckpt.get("history", []))
        self.tracking_window = [float(v) for v in ckpt.get("tracking_window", [])]
        if ckpt.get("init_source"):
            self.init_source = ckpt["init_source"]
        self.reward_critic = ckpt.get("reward_critic")
        _set_rng_state(ckpt["rng"])
        self._started = exact  # the same worlds continue: no random episode-length init

    def init_from(self, path: str | Path, *, optimizer: bool = False) -> None:
        """Warm start: the actor, critic and observation normalisers of another run's checkpoint (e.g. D1 for D2);
        iteration, curriculum and worlds start fresh, and so does the optimiser unless ``optimizer``: then its Adam
        moments and PPO's adaptive learning rate carry over, so that a continuation refines where the run left off
        instead of restarting at the configured rate. Its observation sizes must equal this env's."""
        ckpt = read_checkpoint(path)
        dims = {k: int(v.shape[-1]) for k, v in self.env.get_observations().items()}
        if ckpt.get("obs_dims") != dims:
            raise ValueError(f"--init {path}: observation sizes {ckpt.get('obs_dims')} differ from this env's {dims}")
        if optimizer and not ckpt["alg"].get("optimizer_state_dict"):
            raise ValueError(f"--init-optimizer: {path} holds no optimiser state")
        try:
            self.runner.alg.load(ckpt["alg"], {"actor": True, "critic": True, "optimizer": optimizer}, strict=True)
        except RuntimeError as e:
            raise ValueError(f"--init {path}: network does not match this config ({e})") from e
        self.init_source = {"path": str(path), "iteration": int(ckpt["iteration"]), "git": ckpt.get("git"),
                            "optimizer": bool(optimizer)}

    # ------------------------------------------------------------------------------------------------ training
    def tracking(self) -> float:
        """Mean linear-velocity tracking reward per second of the last finished episodes, normalised to [0, 1]."""
        w = self.cfg.env.rewards.weights.get("track_lin_vel_xy", 0.0)
        v = self.env.log.get("Episode_Reward/track_lin_vel_xy")
        return float(v) / w if w and v is not None else 0.0

    def gate_tracking(self, rollout_sum: torch.Tensor | None, steps: int) -> float:
        """The tracking the curriculum's ``min_tracking`` gates compare: ``tracking()`` averaged over the rollout's
        steps (``rollout_sum``: the sum of the logged value, summed on the device) and then over the last
        ``TRACKING_WINDOW`` iterations. The logged value is the mean of the few episodes that ended at one step: gated
        on it alone, a lucky step let a policy that marched in place widen its commands."""
        w = self.cfg.env.rewards.weights.get("track_lin_vel_xy", 0.0)
        value = float(rollout_sum) / steps / w if w and rollout_sum is not None else self.tracking()
        self.tracking_window = (self.tracking_window + [value])[-TRACKING_WINDOW:]
        return sum(self.tracking_window) / len(self.tracking_window)

    def train(self, iterations: int | None = None, time_budget_s: float | None = None) -> dict:
        """Train until ``max_iterations`` (or ``iterations`` more) or the wall-time budget; checkpoint as we go."""
        runner, alg, env, cfg = self.runner, self.runner.alg, self.env, self.cfg
        end = cfg.max_iterations if iterations is None else min(cfg.max_iterations, self.iteration + iterations)
        if not self._started and cfg.init_at_random_ep_len:
            env.episode_length_buf.copy_(torch.randint_like(env.episode_length_buf, high=int(env.max_episode_length)))
            sync_phase(env)  # the gait clock at the random episode times
        self._started = True
        runner.logger.init_logging_writer()
        alg.train_mode()
        if runner.is_distributed:
            alg.broadcast_parameters()
        obs = env.get_observations().to(runner.device)
        steps_per_it = cfg.ppo.num_steps_per_env * env.num_envs
        wall0 = last_ckpt = time.perf_counter()
        piece_start = self.iteration
        while self.iteration < end:
            t0 = time.perf_counter()
            track_sum = None
            with torch.inference_mode():
                for _ in range(cfg.ppo.num_steps_per_env):
                    actions = alg.act(obs)
                    obs, rewards, dones, extras = env.step(actions.to(env.device))
                    alg.process_env_step(obs, rewards, dones, extras)
                    runner.logger.process_env_step(rewards, dones, extras, None)
                    logged = extras["log"].get("Episode_Reward/track_lin_vel_xy")
                    if logged is not None:  # summed on the device: no host sync per step
                        track_sum = logged.clone() if track_sum is None else track_sum + logged
                if runner.is_distributed and track_sum is not None:  # every rank gates on the same value: one stage
                    torch.distributed.all_reduce(track_sum)
                    track_sum /= torch.distributed.get_world_size()
                collect = time.perf_counter() - t0
                alg.compute_returns(obs)
            t1 = time.perf_counter()
            losses = alg.update()
            learn = time.perf_counter() - t1
            bad = [k for k, v in losses.items() if not math.isfinite(float(v))]
            if bad:
                raise FloatingPointError(f"iteration {self.iteration}: non-finite losses {bad}; last checkpoint kept")
            with contextlib.redirect_stdout(io.StringIO()):
                runner.logger.log(it=self.iteration, start_it=piece_start, total_it=end, collect_time=collect,
                                  learn_time=learn, loss_dict=losses, learning_rate=alg.learning_rate,
                                  action_std=alg.get_policy().output_std, rnd_weight=None)  # fmt: skip
            self.iteration += 1
            self.total_steps += steps_per_it
            self.train_time_s += collect + learn
            track = self.gate_tracking(track_sum, cfg.ppo.num_steps_per_env)
            if self.curriculum.update(self.iteration, env, track) and not self.quiet:
                print(f"  curriculum: entering stage {self.curriculum.stage_name!r} at iteration {self.iteration}")
            row = self._progress(collect, learn, steps_per_it, track, end, wall0, piece_start, time_budget_s)
            now = time.perf_counter()
            budget_over = time_budget_s is not None and now - wall0 > time_budget_s
            if (now - last_ckpt > cfg.checkpoint_every_s or self.iteration % cfg.checkpoint_every_iterations == 0
                    or self.iteration >= end or budget_over):  # fmt: skip
                self.history.append(row)
                if self.rank == 0:
                    self.save()
                last_ckpt = now
            if budget_over:
                if not self.quiet:
                    print(f"  time budget of {time_budget_s:.0f} s reached at iteration {self.iteration}; checkpointed")
                break
        if runner.is_distributed:
            from .distributed import parameters_in_sync

            if not parameters_in_sync(alg.get_policy()):
                raise RuntimeError("distributed: ranks hold different policy parameters after training")
        return self.history[-1] if self.history else {}

    def _progress(self, collect, learn, steps_per_it, track, end, wall0, piece_start, budget_s=None) -> dict:
        log = self.env.log
        rew = float(np.mean(self.runner.logger.rewbuffer)) if len(self.runner.logger.rewbuffer) else float("nan")
        ep_len = float(np.mean(self.runner.logger.lenbuffer)) if len(self.runner.logger.lenbuffer) else float("nan")
        sps = steps_per_it / (collect + learn)
        done_its = self.iteration - piece_start
        elapsed = time.perf_counter() - wall0
        eta = elapsed / max(done_its, 1) * (end - self.iteration)
        if budget_s is not None:  # this piece stops at its time budget
            eta = min(eta, max(budget_s - elapsed, 0.0))
        row = {
            "iteration": self.iteration, "steps": self.total_steps, "steps_per_s": round(sps, 1),
            "collect_s": round(collect, 3), "learn_s": round(learn, 3), "mean_reward": round(rew, 3),
            "mean_episode_length": round(ep_len, 1), "tracking": round(track, 3),
            "fall_rate": round(float(log["Episode_Termination/fall"]), 5), "stage": self.curriculum.stage_name,
            "landing_force_N": round(float(log["Metrics/landing_force"]), 1), "train_time_s": round(self.train_time_s, 1),
            # the critic-exploitation check: the impact term's forces as the reward saw them vs the truth [N^2]
            "impact_f2_reward": round(float(log["Metrics/impact_f2_reward"]), 1),
            "impact_f2_true_mean": round(float(log["Metrics/impact_f2_true_mean"]), 1),
            "impact_f2_true_peak": round(float(log["Metrics/impact_f2_true_peak"]), 1),
            "impact_f2_true_like": round(float(log["Metrics/impact_f2_true_like"]), 1),
            "grf_max_N": round(float(log["Metrics/grf_max"]), 1),
            # the optimiser's state, for a warm start that drifts: PPO's adaptive learning rate and the policy's mean
            # action noise std (a continuation of D1 whose std grows is exploring again, not refining)
            "learning_rate": float(self.runner.alg.learning_rate),
            "action_std": round(float(self.runner.alg.get_policy().output_std.detach().mean()), 4),
            # each reward term's episode sum per second as the env logs it: which term moves when tracking does
            "rewards": {k.split("/", 1)[1]: round(float(v), 4) for k, v in log.items()
                        if k.startswith("Episode_Reward/")},
        }  # fmt: skip
        if self.on_iteration is not None and self.rank == 0:
            self.on_iteration(row, end)
        elif not self.quiet and self.rank == 0 and (self.iteration % 10 == 0 or self.iteration == end or done_its <= 2):
            print(f"it {self.iteration:5d}/{end} | {sps / 1e3:7.1f} k steps/s | reward {rew:8.3f} | ep len {ep_len:6.1f}"
                  f" | track {track:.3f} | falls/step {row['fall_rate']:.4f} | stage {row['stage']} | ETA {eta / 60:5.1f} min",
                  flush=True)  # fmt: skip
        return row
