"""The impact term's critic, composed of frozen GRF predictors: ``env -> (N, 2)`` [N] per-foot forces.

``build_critic`` makes the critic ``quietwalk train --grf-predictor`` trains against (one model, or several as one
pessimistic critic; the step-mean head, the landing-peak head, or the peak above the step mean; floored at the pelvis
IMU's momentum balance), the providers here are its parts. A critic built of both heads (the floored peak, the
overshoot) reads them from one forward of each model (``GRFPredictor(output="both")``, ``HEADS``), so it costs one
network pass a step, as a single-head critic does. Each provider says which true force it stands for
(``provider.estimates``) so the env logs the like-for-like truth beside the penalised forces.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence

import torch

HEADS = "grf_mean+grf_max"
"""``provider.estimates`` of a two-head provider: ``env -> (N, 2, 2)`` [N], the last axis (step mean, within-step
peak). Not a critic by itself (the env logs no truth for it): ``peak_floor_provider`` and ``overshoot_provider``
make one of it."""

PROVIDER_TRUTHS = ("grf_mean", "grf_max", "grf_overshoot")
"""The env's true forces a GRF provider can stand for (``G1Env.grf_mean``: the step mean; ``grf_max``: the peak over
the step's substeps; ``grf_overshoot``: the peak above the mean), named on the provider as ``provider.estimates``."""


def with_estimates(provider: Callable, estimates: str) -> Callable:
    """``provider`` with ``provider.estimates`` set: which of the env's true forces it predicts, so that the env logs
    the like-for-like truth beside the penalised forces (the critic-exploitation check compares the two)."""
    if estimates not in PROVIDER_TRUTHS + (HEADS,):
        raise ValueError(f"estimates: expected one of {PROVIDER_TRUTHS + (HEADS,)}, got {estimates!r}")
    provider.estimates = estimates
    return provider


def pessimistic_provider(providers: Sequence[Callable], kappa: float = 1.0) -> Callable:
    """One critic from several frozen ones: ``env -> mean + kappa * std`` over the members' forces (N, 2) [N], or
    two-head readings (N, 2, 2) head by head (the unbiased std over M >= 2 members). A policy that finds states
    where one member under-predicts meets the others' disagreement there, which the penalty then prices (an upper
    confidence bound on the force, the pessimism of model-based RL against model exploitation); ``kappa`` = 0 is the
    plain ensemble mean.

    Raises:
        ValueError: fewer than two members, or ``kappa`` negative or not finite.
    """
    providers = list(providers)
    if len(providers) < 2:
        raise ValueError(f"pessimistic_provider: needs >= 2 members, got {len(providers)}")
    if not (math.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"pessimistic_provider: kappa must be finite and >= 0, got {kappa}")

    def provide(env) -> torch.Tensor:
        forces = torch.stack([p(env) for p in providers])  # (M, N, 2)
        return forces.mean(0) + float(kappa) * forces.std(0)

    truths = {getattr(p, "estimates", None) for p in providers}
    return with_estimates(provide, truths.pop()) if len(truths) == 1 and None not in truths else provide


def momentum_floor_provider(provider: Callable, *, eps_n: float = 1.0) -> Callable:
    """``provider`` (a step-mean critic) whose per-foot forces never sum to less than the floating base's momentum
    balance read off the pelvis IMU: total = m * f_up, with f_up = -imu_acc . projected_gravity the pelvis
    accelerometer's vertical specific force (step mean, ``G1Env.imu_acc``) [m/s^2] and m the lightest world's mass
    (the robot and its footwear; no payload: a floor, not an estimate). Where the critic's total is below it, its
    left/right split is kept and scaled to that total; elsewhere its forces pass unchanged.

    Why: a frozen critic invites the policy to find states where it under-reads, and the cheapest such state is one
    where it reads less than the body weight in total, which no gait can do (over a step the feet carry m (g + a_z)).
    The floor closes that direction with the one force balance the critic's own inputs fix (the IMU is proprioception:
    no ground-truth force enters); the split between the feet is still the critic's. Measured offline
    (``tools/critic_total_check.py``, ``docs/results/d2_round4_2026-12-22.md``): unchanged on D1's held-out walking
    (RMSE 9.9 / 12.3 N vs 9.8 / 12.1), while on a policy that had exploited c1_imu (predicted f^2 0.08x the truth)
    the floored critic reads 0.86x.

    Args:
        provider: ``env -> (N, 2)`` [N] step-mean forces (``provider.estimates == "grf_mean"`` where set).
        eps_n: [N] added to each foot's force in the split, so that a critic reading 0 on both feet splits evenly.

    Raises:
        ValueError: a provider of the within-step peak (the balance holds for the step mean only).
    """
    estimates = getattr(provider, "estimates", "grf_mean")
    if estimates != "grf_mean":
        raise ValueError(f"momentum floor: the critic estimates {estimates!r}; the momentum balance bounds the "
                         "step-mean force only (--grf-output mean)")

    def provide(env) -> torch.Tensor:
        return _floored(provider(env), env, eps_n)

    return with_estimates(provide, "grf_mean")


def peak_floor_provider(heads: Callable) -> Callable:
    """A landing-peak critic that never reads a foot below its floored step mean: ``heads`` (``env -> (N, 2, 2)``
    [N], a two-head provider, ``HEADS``) gives each foot's (step mean, within-step peak); the critic is
    ``max(peak, momentum_floor(mean))`` (N, 2) [N]. A foot's maximum over the substeps is at least its mean over
    them, so the momentum balance bounds the peak from below too.

    Why: the step-mean term lowers a landing's step force but not the 500 Hz spike inside the step
    (``docs/results/d2_round5_2026-12-22.md``: -24 % landing force, +8 % peak); a peak head prices that spike, and
    this floor keeps it from being fooled in the direction the unfloored critics were (reading less than the body
    carries). Both heads come from one forward of the same models; no ground-truth force enters.
    """
    _check_heads(heads, "peak floor")

    def provide(env) -> torch.Tensor:
        both = heads(env)
        return torch.maximum(both[..., 1], _floored(both[..., 0], env))

    return with_estimates(provide, "grf_max")


def overshoot_provider(heads: Callable, *, imu_floor: bool = True) -> Callable:
    """The landing transient alone: each foot's within-step peak above its step mean, ``max(peak - mean, 0)`` (N, 2)
    [N], from a two-head provider (``heads``: ``env -> (N, 2, 2)`` [N], (mean, peak) on the last axis, ``HEADS``);
    with ``imu_floor`` the mean floored at the IMU's momentum balance (``momentum_floor_provider``) and the peak at
    least that mean (``peak_floor_provider``), so the overshoot is ``peak_floor - floored_mean``. Stands for
    ``G1Env.grf_overshoot``.

    Why: r_impact = -alpha f^2 on a step force (mean or peak) is mostly a stance-load term (a single stance carries the
    body weight every step: ~370 N peak, ~165 N mean); its avoidable part is the landing's rise above that load, and
    pricing the load too taxes weight bearing itself (the heavier alphas of ``docs/results/d2_round6_2026-12-22.md``
    lost tracking). The overshoot reads ~0 in loaded stance and the collision's spike at a touchdown: a landing-only
    term that needs no contact detector (no ground-truth contact gates it). A variant of the paper's, reported as one.
    Measured (``docs/results/d2_round7_2026-12-24.md``): exploited at once, as a difference of two heads invites (the
    predicted overshoot fell to 0.34x the truth while the true one rose 32 %, and tracking halved at alpha 3e-5).
    """
    _check_heads(heads, "overshoot")

    def provide(env) -> torch.Tensor:
        both = heads(env)
        mean = _floored(both[..., 0], env) if imu_floor else both[..., 0]
        return (both[..., 1] - mean).clamp_min(0.0)  # = max(peak, floored mean) - floored mean

    return with_estimates(provide, "grf_overshoot")


def _check_heads(heads: Callable, what: str) -> None:
    got = getattr(heads, "estimates", HEADS)
    if got != HEADS:
        raise ValueError(f"{what}: expected a two-head provider (mean, peak; GRFPredictor output='both'), got one "
                         f"that estimates {got!r}")


def _floored(mean: torch.Tensor, env, eps_n: float = 1.0) -> torch.Tensor:
    """``mean`` (N, 2) [N] floored at ``env``'s IMU momentum balance (``momentum_floor_provider``)."""
    mass = float(env.sim.world_mass.min())  # host array: no device copy inside a captured step
    return momentum_floor(mean, env.imu_acc, env.projected_gravity, mass, eps_n=eps_n)


def imu_total_force(imu_acc: torch.Tensor, gravity_dir: torch.Tensor, mass_kg: float) -> torch.Tensor:
    """(N,) [N] ``mass_kg`` x the pelvis's vertical specific force: ``imu_acc`` (N, 3) [m/s^2] and the unit gravity
    direction (N, 3), both in the pelvis frame; standing still this is m g, in free fall 0."""
    return (mass_kg * -(imu_acc * gravity_dir).sum(-1)).clamp_min(0.0)


def momentum_floor(forces: torch.Tensor, imu_acc: torch.Tensor, gravity_dir: torch.Tensor, mass_kg: float, *,
                   eps_n: float = 1.0) -> torch.Tensor:
    """``forces`` (N, 2) [N] where they sum to at least ``imu_total_force``, else their left/right split (each foot
    + ``eps_n``) scaled to that total (``momentum_floor_provider``)."""
    total = imu_total_force(imu_acc, gravity_dir, mass_kg).unsqueeze(-1)
    summed = forces.clamp_min(0.0).sum(-1, keepdim=True)
    return torch.where(summed >= total, forces, foot_split(forces, eps_n) * total)


def foot_split(forces: torch.Tensor, eps_n: float = 1.0) -> torch.Tensor:
    """(N, 2) each foot's share of ``forces`` (N, 2) [N] (negative forces read as 0, each foot + ``eps_n`` [N], so
    that a reading of 0 on both feet splits evenly); the rows sum to 1."""
    raw = forces.clamp_min(0.0)
    return (raw + eps_n) / (raw.sum(-1, keepdim=True) + 2.0 * eps_n)


CRITIC_OUTPUTS = ("auto", "mean", "peak", "overshoot")


def build_critic(names: Sequence[str], device: str, *, output: str = "auto", imu_floor: bool = False,
                 kappa: float = 1.0, compile: bool = False) -> tuple[Callable, dict]:
    """The frozen critic of the impact term, as ``quietwalk train --grf-predictor`` builds it.

    Args:
        names: shipped model names (``c1``, ``c1_imu``) or checkpoint paths; several make one pessimistic critic
            (their mean + ``kappa`` x their std, ``pessimistic_provider``).
        device: where the models run (the env's device).
        output: "mean" (the step-mean head, the paper's), "peak" (the landing-peak head), "overshoot" (the peak
            above the step mean, ``overshoot_provider``) or "auto" (peak where every model has the head, else mean).
        imu_floor: floor the step mean at the IMU's momentum balance (``momentum_floor_provider``); a peak critic:
            each foot at least its floored step mean (``peak_floor_provider``).
        compile: ``torch.compile`` each model's forward (``GRFPredictor``).

    Returns:
        (critic ``env -> (N, 2)`` [N], its record for a run's checkpoints: the models' paths and SHA-256, the head,
        the floor and kappa, and ``how``: the critic in words).

    Raises:
        ValueError: an unknown ``output``, a peak or overshoot critic from a model without the peak head, or models
            that disagree on having it under "auto".
    """
    from ..models import grf_model_path
    from .predictor import GRFPredictor
    from .train import load_checkpoint

    if output not in CRITIC_OUTPUTS:
        raise ValueError(f"critic output: expected one of {CRITIC_OUTPUTS}, got {output!r}")
    names = list(names)
    paths = [grf_model_path(name) for name in names]
    models = [load_checkpoint(path, device)[0] for path in paths]
    # the oracle penalises the 500 Hz peak (grf_max): a model with the landing-peak head feeds its peak, so that
    # D2 and D2-oracle differ in force sensing only; a step-mean model feeds the step mean (the paper's)
    if output in ("peak", "overshoot") and not all(m.config.peak_head for m in models):
        raise ValueError(f"--grf-output {output}: needs models with the landing-peak head (peak_head); "
                         f"{' '.join(n for n, m in zip(names, models) if not m.config.peak_head)} has none")
    outputs = {output if output != "auto" else ("peak" if m.config.peak_head else "mean") for m in models}
    if len(outputs) > 1:
        raise ValueError(f"--grf-predictor {' '.join(names)}: some have the landing-peak head and some not; pass "
                         "--grf-output mean (every model has the step mean)")  # fmt: skip
    output = outputs.pop()

    def head(out: str) -> Callable:  # the models' ``out`` reading as one provider
        providers = [GRFPredictor(m, compile=compile, output=out).grf_provider() for m in models]
        return providers[0] if len(providers) == 1 else pessimistic_provider(providers, kappa)

    how = names[0] if len(names) == 1 else f"{' + '.join(names)} (mean + {kappa:g} std)"
    if output == "overshoot":  # the landing transient alone: the peak head above the step mean
        critic = overshoot_provider(head("both"), imu_floor=imu_floor)
        how += ", its peak above its step mean" + (" floored at the IMU's momentum balance" if imu_floor else "")
    elif imu_floor and output == "mean":
        critic = momentum_floor_provider(head("mean"))
        how += ", floored at the IMU's momentum balance"
    elif imu_floor:  # the peak head, never below the same models' floored step mean (a foot's max >= its mean)
        critic = peak_floor_provider(head("both"))
        how += ", each foot at least its step mean floored at the IMU's momentum balance"
    else:
        critic = head(output)
    record = {"models": [str(p) for p in paths], "sha256": [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths],
              "output": output, "imu_floor": bool(imu_floor), "kappa": kappa if len(names) > 1 else None,
              "how": f"{how} ({output} force)"}  # fmt: skip
    return critic, record
