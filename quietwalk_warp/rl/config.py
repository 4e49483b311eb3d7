"""PPO training configuration: dataclasses with named presets, converted to rsl-rl's nested dict once, at the runner.

rsl-rl-lib is pinned (5.5.1): its dict keys changed across releases.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from ..envs.config import G1EnvConfig, g1_flat


@dataclass
class PPOConfig:
    """rsl-rl PPO + actor/critic MLPs (mjlab G1 velocity defaults)."""

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    init_noise_std: float = 0.5  # unit actions ask for the full static effort: 1.0 makes robots fall at once
    obs_normalization: bool = True
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    # rsl-rl's symmetry augmentation: every mini-batch doubled with its left-right mirror (rl.symmetry)
    symmetry: bool = False

    def to_rsl_rl(self) -> dict:
        """The nested dict OnPolicyRunner (rsl-rl-lib 5.5.1) takes."""
        model = lambda dims: {  # noqa: E731
            "class_name": "rsl_rl.models.MLPModel", "hidden_dims": list(dims), "activation": self.activation,
            "obs_normalization": self.obs_normalization,
        }  # fmt: skip
        actor = model(self.actor_hidden_dims)
        actor["distribution_cfg"] = {"class_name": "rsl_rl.modules.distribution.GaussianDistribution",
                                     "init_std": self.init_noise_std}  # fmt: skip
        return {
            "algorithm": {
                "class_name": "rsl_rl.algorithms.PPO", "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches, "clip_param": self.clip_param, "gamma": self.gamma,
                "lam": self.lam, "value_loss_coef": self.value_loss_coef, "entropy_coef": self.entropy_coef,
                "learning_rate": self.learning_rate, "max_grad_norm": self.max_grad_norm, "schedule": self.schedule,
                "desired_kl": self.desired_kl,
                "symmetry_cfg": {"use_data_augmentation": True, "use_mirror_loss": False,
                                 "data_augmentation_func": "quietwalk_warp.rl.symmetry:mirror_batch"}
                if self.symmetry else None,
            },
            "actor": actor,
            "critic": model(self.critic_hidden_dims),
            "obs_groups": {"actor": ["policy"], "critic": ["policy", "privileged"]},
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": 10**9,  # we write our own atomic checkpoints
            "logger": "tensorboard",
            "check_for_nan": True,
        }  # fmt: skip


@dataclass
class CurriculumStage:
    """One stage: applied when training reaches ``start_iteration`` (or, if ``min_tracking`` is set, once the
    linear-velocity tracking reward (per second, normalised to [0, 1]) stays above it after that iteration), and not
    before ``after_previous`` iterations in the stage before it (so that gated stages cannot open together)."""

    name: str
    start_iteration: int = 0
    min_tracking: float | None = None
    after_previous: int = 0
    lin_vel_x: tuple[float, float] | None = None  # [m/s]
    lin_vel_y: tuple[float, float] | None = None
    ang_vel_z: tuple[float, float] | None = None
    impact_alpha: float | None = None  # [1/N^2 per s]
    footwear: tuple[str, ...] | None = None
    reward_weights: dict[str, float] = field(default_factory=dict)


@dataclass
class TrainConfig:
    task: str = "g1-flat"
    env: G1EnvConfig = field(default_factory=lambda: g1_flat(num_envs=4096, device="cuda:0", action_mode="offset"))
    ppo: PPOConfig = field(default_factory=PPOConfig)
    curriculum: list[CurriculumStage] = field(default_factory=list)
    max_iterations: int = 1500
    seed: int = 1
    checkpoint_every_s: float = 120.0  # [s] wall time between atomic checkpoints
    checkpoint_every_iterations: int = 100
    init_at_random_ep_len: bool = True

    def validate(self) -> TrainConfig:
        self.env.validate()
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"max_iterations: expected a positive int, got {self.max_iterations!r}")
        if self.checkpoint_every_s <= 0 or self.checkpoint_every_iterations < 1:
            raise ValueError("checkpoint_every_s / checkpoint_every_iterations: must be positive")
        p = self.ppo
        for name in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches"):
            v = getattr(p, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"ppo.{name}: expected a positive int, got {v!r}")
        for name in ("learning_rate", "init_noise_std", "clip_param", "desired_kl"):
            v = getattr(p, name)
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"ppo.{name}: expected a positive number, got {v!r}")
        if not 0 < p.gamma <= 1 or not 0 < p.lam <= 1:
            raise ValueError("ppo.gamma / ppo.lam: must lie in (0, 1]")
        if (self.env.num_envs * p.num_steps_per_env) % p.num_mini_batches:
            raise ValueError("ppo.num_mini_batches: must divide num_envs * num_steps_per_env")
        if any(s.footwear and set(s.footwear) != {"barefoot"} for s in self.curriculum) and \
                self.env.foot_collision == "menagerie":  # fmt: skip
            raise ValueError("env.foot_collision: 'menagerie' feet cannot wear the curriculum's shoes; use 'spheres'")
        last = -1
        for s in self.curriculum:
            if not isinstance(s.after_previous, int) or s.after_previous < 0:
                raise ValueError(f"curriculum: stage {s.name!r} after_previous must be an int >= 0, got "
                                 f"{s.after_previous!r}")  # fmt: skip
            if s.start_iteration < last:
                raise ValueError(f"curriculum: stage {s.name!r} starts before the previous one")
            last = s.start_iteration
        return self

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        known = {f.name for f in dataclasses.fields(cls)}
        if set(d) - known:
            raise ValueError(f"train config: unknown fields {sorted(set(d) - known)}")
        if isinstance(d.get("env"), dict):
            d["env"] = G1EnvConfig.from_dict(d["env"])
        if isinstance(d.get("ppo"), dict):
            d["ppo"] = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d["ppo"].items()})
        if isinstance(d.get("curriculum"), list):
            d["curriculum"] = [
                CurriculumStage(**{k: tuple(v) if isinstance(v, list) else v for k, v in s.items()})
                if isinstance(s, dict) else s for s in d["curriculum"]
            ]  # fmt: skip
        return cls(**d)


# ----------------------------------------------------------------------------------------------------- presets
D1_FLOORS = ("concrete", "wood", "carpet", "yoga_mat")
"""The floor presets D1 trains and is judged on (per world, cycled): not MuJoCo's soft default ground."""
ALL_FOOTWEAR = ("barefoot", "skate_shoe", "sneaker", "high_heel")
D1_PERIOD_FAST = 0.65
"""[s] D1's stride period from ``gait.speeds[1]`` (1.5 m/s) on (``GaitConfig.period_fast``)."""
D1_LEG_CLEARANCE_WEIGHT = -2000.0
"""D1's ``leg_clearance`` reward weight: it costs 0.8 per second for a swing foot touching the other shank, 1.15 at
4 mm deep (the term's margin: 2 cm)."""
GATE_TRACKING = 0.75
"""The tracking reward (rollout mean, normalised to [0, 1]) a gated curriculum stage waits for: at the tracking std
0.5 a policy stepping in place under D1's commands already scores ~0.6 (~0.45 at 0.35), a walk within 0.2 m/s ~0.85."""


def preset_g1_flat(num_envs: int = 4096, device: str = "cuda:0") -> TrainConfig:
    """D1: the baseline walking policy (no impact term), offset actions, on the four floor presets.

    A walk, not a shuffle: the gait clock (0.8 s stride up to 1 m/s, shortening to 0.65 s at 1.5 m/s, 55 % stance,
    8 cm swing reference; unitree_rl_gym's G1 scheme) in the observation with its contact-schedule and swing-height
    rewards, and a penalty on a swing foot near the other shank; domain randomization and 0-40 ms action latency on
    from the start; left-right symmetry augmentation. Commands widen in two stages (stand and step before running at
    1.5 m/s); then the worlds put on all four footwear (``foot_collision='spheres'`` from the start: one model every
    shoe can be written into).
    """
    env = g1_flat(num_envs=num_envs, device=device, action_mode="offset", surface=D1_FLOORS, foot_collision="spheres")
    env.domain_rand.enabled = True
    # the shipped D1's two terms (docs/results/d1_gait.md): a stride that shortens with speed (0.8 s up to 1.0 m/s,
    # 0.65 s from 1.5 m/s: at a fixed 0.8 s the D1 broke into a 2.4 Hz tap at 1.5 m/s) and a penalty on a swing foot
    # within 2 cm of the other shank (the D1 before it passed through the shank at 1.2 m/s). D2 and its controls
    # inherit both, so they walk the clock their warm start learned.
    env.gait.period_fast = D1_PERIOD_FAST
    env.rewards.weights["leg_clearance"] = D1_LEG_CLEARANCE_WEIGHT
    # the anchors' tracking std (mjlab, Isaac Lab and unitree_rl_gym's G1: 0.5 m/s): at 0.35 a policy stepping in place
    # under a 1 m/s command earns exp(-0.86^2 / 0.35^2) = 0.002 of the tracking reward and ~10x less gradient towards
    # walking than at 0.5; the gait-clock run held 0.35 for its first 482 iterations and did not move forward (0.00 m/s
    # at 0.3 commanded, 0.07 at 0.6)
    env.rewards.tracking_sigma = 0.5
    env.commands.lin_vel_x = (-0.5, 1.0)
    stages = [
        CurriculumStage("walk", 0, lin_vel_x=(-0.5, 1.0), lin_vel_y=(-0.3, 0.3), ang_vel_z=(-0.8, 0.8)),
        CurriculumStage("fast", 300, min_tracking=GATE_TRACKING, lin_vel_x=(-0.8, 1.6), lin_vel_y=(-0.5, 0.5),
                        ang_vel_z=(-1.1, 1.1)),  # fmt: skip
        # the shoes come 300 iterations into the fast commands at the earliest: at one gate, both opened together
        CurriculumStage("footwear", 600, min_tracking=GATE_TRACKING, after_previous=300, footwear=ALL_FOOTWEAR),
    ]
    ppo = PPOConfig(symmetry=True)
    return TrainConfig(task="g1-flat", env=env, ppo=ppo, curriculum=stages, max_iterations=3000)


D2_ALPHA = 1e-5
"""[1/N^2 per s] the final impact weight of D2: -alpha (f_L^2 + f_R^2) is ~3 per second for a 1.2 m/s walk (step-mean
forces of ~550 N in single stance), beside the 4 per second of velocity tracking."""
D2_CONTACT_VELOCITY = -50.0
"""[per s] the contact-velocity control's final weight on (v_touchdown)^2: with ~2.5 touchdowns per second at
~0.5 m/s it costs about as much per second as the impact term at ``D2_ALPHA``."""


def quiet_stages(*, alpha: float = 0.0, contact_velocity: float = 0.0) -> list[CurriculumStage]:
    """The quiet curriculum that D2 and its controls share (paper Sec. III-C), from a warm start on D1: the penalty
    raised in three stages while tracking holds, barefoot first, then skate shoes and sneakers, then every footwear
    sampled jointly. ``alpha`` is the impact term's final weight (0: no impact term), ``contact_velocity`` the
    contact-velocity term's (0: none); the stages are the same for both, scaled 0.2, 0.5, 1.

    The stages open on a fixed schedule, not at a tracking gate: a gate lets each run enter a stage at its own
    iteration (a penalised run later than its control), which confounds the comparison, and at D1's widest commands
    with footwear no run reaches ``GATE_TRACKING`` (D1 itself ends at 0.73): gated, every run stayed in quiet-1."""
    def stage(name, it, frac, footwear=None):  # noqa: ANN001
        weights = {"contact_velocity": frac * contact_velocity} if contact_velocity else {}
        return CurriculumStage(name, it, min_tracking=None, impact_alpha=frac * alpha,
                               footwear=footwear, reward_weights=weights)  # fmt: skip

    return [
        stage("quiet-1", 0, 0.2, footwear=("barefoot",)),
        stage("quiet-2", 100, 0.5),
        stage("shoes", 200, 1.0, footwear=("barefoot", "skate_shoe", "sneaker")),
        stage("all-footwear", 300, 1.0, footwear=ALL_FOOTWEAR),
    ]


def _quiet_family(task: str, num_envs: int, device: str, **stages) -> TrainConfig:
    """D1's task (gait, floors, DR, latency) at its widest commands, then ``quiet_stages(**stages)``; 500
    iterations from a warm start on D1 (``quietwalk train --init D1_CHECKPOINT``)."""
    cfg = preset_g1_flat(num_envs, device)
    cfg.task = task
    widest = [s for s in cfg.curriculum if s.lin_vel_x is not None][-1]
    for name in ("lin_vel_x", "lin_vel_y", "ang_vel_z"):
        setattr(cfg.env.commands, name, tuple(getattr(widest, name)))
    cfg.curriculum = quiet_stages(**stages)
    cfg.max_iterations = 500
    return cfg


def preset_g1_quiet(num_envs: int = 4096, device: str = "cuda:0") -> TrainConfig:
    """D2 (QuietWalk): r_impact = -alpha (f_L^2 + f_R^2) on the frozen GRF predictor's forces (``quietwalk train
    --grf-predictor``, required), alpha and footwear staged (``quiet_stages``)."""
    return _quiet_family("g1-quiet", num_envs, device, alpha=D2_ALPHA)


def preset_g1_quiet_oracle(num_envs: int = 4096, device: str = "cuda:0") -> TrainConfig:
    """D2-oracle: D2 with the impact term on the simulator's true GRF (what the learned critic costs against perfect
    force sensing); no predictor."""
    return _quiet_family("g1-quiet-oracle", num_envs, device, alpha=D2_ALPHA)


def preset_g1_d1_continued(num_envs: int = 4096, device: str = "cuda:0") -> TrainConfig:
    """D1-continued: the quiet curriculum with alpha = 0 (as many further iterations and the same footwear stages as
    D2, so a gain of D2 is not just more training)."""
    return _quiet_family("g1-d1-continued", num_envs, device)


def preset_g1_contact_velocity(num_envs: int = 4096, device: str = "cuda:0") -> TrainConfig:
    """The contact-velocity baseline (our open stand-in for the paper's closed D3): the quiet curriculum with a
    penalty on the feet's vertical speed at touchdown instead of the force critic."""
    return _quiet_family("g1-contact-velocity", num_envs, device, contact_velocity=D2_CONTACT_VELOCITY)


ALPHA_SWEEP = (3e-6, 1e-5, 3e-5)
"""[1/N^2 per s] the final alphas of the sweep D2 is picked from (``quietwalk train --preset g1-quiet --alpha A``):
half-decade steps around ``D2_ALPHA``, from an impact term ~3x lighter than tracking to ~3x heavier."""


def with_alpha(cfg: TrainConfig, alpha: float) -> TrainConfig:
    """``cfg`` with the impact term's final weight set to ``alpha`` [1/N^2 per s]: every stage's ``impact_alpha``
    scaled by alpha / the final one, so the stage fractions (0.2, 0.5, 1 in ``quiet_stages``), iterations, seed and
    footwear stages stay as they were and a sweep differs in alpha alone. In place; returns ``cfg``.

    Raises:
        ValueError: alpha not finite and > 0, or a config whose curriculum has no impact term (D1, D1-continued and
            the contact-velocity control: an alpha there would be another experiment, not a point of the sweep).
    """
    if not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and alpha > 0):
        raise ValueError(f"--alpha: expected a finite alpha > 0 [1/N^2 per s], got {alpha!r}")
    final = max((s.impact_alpha or 0.0 for s in cfg.curriculum), default=0.0)
    if not final > 0:
        raise ValueError(f"--alpha: preset {cfg.task!r} has no impact term in its curriculum; the alpha sweep runs on "
                         "g1-quiet (and g1-quiet-oracle)")  # fmt: skip
    for s in cfg.curriculum:
        if s.impact_alpha is not None:
            s.impact_alpha = s.impact_alpha / final * float(alpha)
    return cfg


def with_contact_velocity(cfg: TrainConfig, weight: float) -> TrainConfig:
    """``cfg`` with the contact-velocity term's final weight set to ``weight`` [per s, < 0], every stage's weight
    scaled by weight / the final one (as ``with_alpha`` does for the impact term), so the control's own trade-off
    curve differs in that weight alone. In place; returns ``cfg``.

    Raises:
        ValueError: weight not finite and < 0, or a config whose curriculum has no contact-velocity term.
    """
    if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight < 0):
        raise ValueError(f"--contact-velocity: expected a finite weight < 0 [per s], got {weight!r}")
    final = min((s.reward_weights.get("contact_velocity", 0.0) for s in cfg.curriculum if s.reward_weights),
                default=0.0)  # fmt: skip
    if not final < 0:
        raise ValueError(f"--contact-velocity: preset {cfg.task!r} has no contact-velocity term in its curriculum; "
                         "it runs on g1-contact-velocity")  # fmt: skip
    for s in cfg.curriculum:
        if s.reward_weights and "contact_velocity" in s.reward_weights:
            s.reward_weights["contact_velocity"] = s.reward_weights["contact_velocity"] / final * float(weight)
    return cfg


def final_alpha(cfg: TrainConfig | dict) -> float:
    """[1/N^2 per s] the largest impact alpha a config's curriculum reaches (0: no impact term); a ``TrainConfig``
    or its ``to_dict()`` (a checkpoint's ``train_config``)."""
    stages = cfg["curriculum"] if isinstance(cfg, dict) else [dataclasses.asdict(s) for s in cfg.curriculum]
    return max((float(s.get("impact_alpha") or 0.0) for s in stages), default=0.0)


NEEDS_GRF_PREDICTOR = ("g1-quiet",)
"""Presets whose impact term must be fed by a frozen GRF predictor (never by the ground truth)."""


def preset_tiny(num_envs: int = 4, device: str = "cpu") -> TrainConfig:
    """A few-world, short-rollout config for CPU tests and smoke runs."""
    cfg = preset_g1_flat(num_envs, device)
    cfg.task = "tiny"
    cfg.ppo = dataclasses.replace(cfg.ppo, actor_hidden_dims=(32, 32), critic_hidden_dims=(32, 32),
                                  num_steps_per_env=8, num_learning_epochs=1, num_mini_batches=2)  # fmt: skip
    cfg.max_iterations = 3
    cfg.checkpoint_every_iterations = 1
    return cfg


PRESETS = {"g1-flat": preset_g1_flat, "g1-quiet": preset_g1_quiet, "g1-quiet-oracle": preset_g1_quiet_oracle,
           "g1-d1-continued": preset_g1_d1_continued, "g1-contact-velocity": preset_g1_contact_velocity,
           "tiny": preset_tiny}
