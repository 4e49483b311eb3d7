"""Where does a frozen GRF critic over-read in *training* conditions? The critic-exploitation check (``d2 critic``)
compares the predicted impact term with the true one over a run's training rollouts, where the shipped critics read
their f^2 at 3-4x the truth early on; on the paper protocol's flat 1.2 m/s walk they read landings within ~40 N.
This rolls a policy out in a training run's own env (its checkpoint's env config: the footwear, floors, commands,
domain randomisation, latency and pushes it trained under), feeds the impact term's critic exactly as ``train`` builds
it, and splits the predicted and the true sum of f_L^2 + f_R^2 by condition: steps since a reset, footwear, contact
phase, command speed, added mass and action latency.

    python tools/critic_training_check.py POLICY --config-from RUN_CHECKPOINT --grf-predictor c1_imu \
        [--grf-output peak] [--grf-imu-floor] [--num-envs 32] [--seconds 12] [--action-std 0.45] [--json out.json]

Per bucket: its share of steps, predicted / true f^2 (the ratio ``d2 critic`` reports, restricted to the bucket) and
its share of the excess (predicted minus true f^2, summed): where the over-read a policy can escape lives.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict

import torch

from quietwalk_warp.envs.g1 import G1Env
from quietwalk_warp.eval.collect import exploring
from quietwalk_warp.eval.rollout import rollout
from quietwalk_warp.grf.critic import build_critic
from quietwalk_warp.policies import load_policy


def buckets(env: G1Env, since_reset: torch.Tensor, truth: torch.Tensor) -> dict[str, list[str]]:
    """Per world, the bucket of each condition (names in the report)."""
    n = env.num_envs
    speed = env.commands[:, :2].norm(dim=1)
    contact = truth > env.cfg.contact_threshold  # (N, 2)
    first = env.first_contact > 0
    phase = ["touchdown" if bool(first[i].any()) else
             "double stance" if bool(contact[i].all()) else
             "single stance" if bool(contact[i].any()) else "flight" for i in range(n)]  # fmt: skip
    dr = env.domain_rand
    latency_ms = dr.action_latency.float() * env.cfg.sim_dt * 1e3 if dr.enabled else torch.zeros(n)
    added_mass = dr.added_mass.tolist()
    return {
        "steps since reset": ["0-4" if s < 5 else "5-49" if s < 50 else ">=50" for s in since_reset.tolist()],
        "footwear": list(env.footwear),
        "surface": list(env.surface),
        "phase": phase,
        "command speed [m/s]": ["<0.3" if v < 0.3 else "0.3-0.9" if v < 0.9 else ">=0.9" for v in speed.tolist()],
        "added mass [kg]": ["<0" if m < 0 else "0-2.5" if m < 2.5 else ">=2.5" for m in added_mass],
        "action latency [ms]": ["<10" if t < 10 else "10-25" if t < 25 else ">=25" for t in latency_ms.tolist()],
    }


class BucketSums:
    """Rollout observer: per (condition, bucket), the predicted and true f_L^2 + f_R^2 summed and the world-steps."""

    def start(self, env, steps: int) -> None:
        self.sums: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])

    def observe(self, env, info) -> None:
        pred = env._impact_forces_used.square().sum(1)
        true = env._impact_truth_used.square().sum(1)
        for cond, names in buckets(env, env.episode_length_buf, env.grf_max).items():
            for i, name in enumerate(names):
                s = self.sums[(cond, name)]
                s[0] += float(pred[i]); s[1] += float(true[i]); s[2] += 1  # noqa: E702
        s = self.sums[("all", "all")]
        s[0] += float(pred.sum()); s[1] += float(true.sum()); s[2] += env.num_envs  # noqa: E702


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="the policy rolled out (D1 as a D2 run starts from it, or a D2)")
    ap.add_argument("--config-from", required=True, help="a training checkpoint whose env config is used")
    ap.add_argument("--grf-predictor", nargs="+", required=True)
    ap.add_argument("--grf-output", default="peak", choices=("auto", "mean", "peak", "overshoot"))
    ap.add_argument("--grf-imu-floor", action="store_true")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--action-std", type=float, default=0.0,
                    help="Gaussian noise on the policy's actions, as PPO samples them in training (its action_std)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cfg = load_policy(args.config_from).env_config()  # a copy of the run's env config
    cfg.num_envs, cfg.device, cfg.seed = args.num_envs, args.device, args.seed
    cfg.rewards.impact_alpha = max(cfg.rewards.impact_alpha, 1e-12)  # the term runs (its value is not used here)
    critic, record = build_critic(args.grf_predictor, args.device, output=args.grf_output, imu_floor=args.grf_imu_floor)
    env = G1Env(cfg, grf_provider=critic)
    policy = load_policy(args.policy, args.device)
    if args.action_std > 0:  # PPO's exploration: the rollouts a training iteration prices
        policy = exploring(policy, args.action_std, args.seed, env.device)
    env.reset()
    sums = BucketSums()
    rollout(env, policy, int(round(args.seconds / env.dt)), [sums])
    sums = sums.sums
    total_steps = sums[("all", "all")][2]
    excess = sums[("all", "all")][0] - sums[("all", "all")][1]
    report = {"policy": args.policy, "config_from": args.config_from, "critic": record, "num_envs": args.num_envs,
              "seconds": args.seconds, "action_std": args.action_std, "buckets": {}}  # fmt: skip
    for (cond, name), (p, t, k) in sorted(sums.items()):
        report["buckets"].setdefault(cond, {})[name] = {
            "share_of_steps": k / total_steps, "predicted_over_true_f2": p / t if t > 0 else None,
            "share_of_excess": (p - t) / excess if excess else None, "predicted_f2": p / k, "true_f2": t / k}
    for cond, rows in report["buckets"].items():
        print(f"{cond}:", file=sys.stderr)
        for name, r in rows.items():
            ratio = "-" if r["predicted_over_true_f2"] is None else f"{r['predicted_over_true_f2']:.2f}"
            share = "-" if r["share_of_excess"] is None else f"{100 * r['share_of_excess']:+.0f} %"
            print(f"  {name:14s} steps {100 * r['share_of_steps']:5.1f} %  pred/true f^2 {ratio:>6s}  excess {share}",
                  file=sys.stderr)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
