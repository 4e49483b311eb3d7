"""The noise measure's speed check: a synthetic 4,096-world x 10 s walk with 500 Hz touchdown windows, the 16
footwear x floor pairings (barefoot, skate shoe, sneaker, high heel on concrete, wood, carpet, yoga mat) and striking
speeds spread uniformly over 0.3-1.2 m/s, scored in memory with each ``NoiseConfig.impact_mass`` mode.

    python -m quietwalk_warp.acoustics.benchmark [--worlds 4096] [--seconds 10] [--modes fixed measured]

With the fixed 1.5 kg the landings are light, so on carpet and the yoga mat most of the onset impulse is body-weight
loading through the contact: ~1,600 loaded collision shapes, the case that ``loaded`` keeps cheap.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .measure import NoiseConfig, measure_rollout
from .synthetic import synthetic_rollout

__all__ = ["varied_landings", "main"]

FOOTWEAR = ("barefoot", "skate_shoe", "sneaker", "high_heel")
SURFACES = ("concrete", "wood", "carpet", "yoga_mat")


def varied_landings(num_worlds: int = 4096, seconds: float = 10.0, seed: int = 1) -> dict:
    """Rollout arrays (``synthetic.synthetic_rollout``, 500 Hz windows): world i wears FOOTWEAR[i % 4] on
    SURFACES[(i // 4) % 4] and lands at a speed drawn uniformly from 0.3-1.2 m/s."""
    n = int(num_worlds)
    speeds = np.random.default_rng(seed).uniform(0.3, 1.2, n)
    return synthetic_rollout(n, seconds, footwear=[FOOTWEAR[i % 4] for i in range(n)],
                             surface=[SURFACES[(i // 4) % 4] for i in range(n)], touchdown_speed_mps=speeds,
                             include_bodies=False, windows=True)  # fmt: skip


def main(argv: list[str] | None = None) -> dict:
    """Build the rollout, score it once per mode (a fresh process has cold shape caches), print JSON seconds."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=4096)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--modes", nargs="+", default=["fixed", "measured"], choices=["fixed", "measured"])
    args = parser.parse_args(argv)
    clock = time.perf_counter()
    rollout = varied_landings(args.worlds, args.seconds)
    out = {"worlds": args.worlds, "seconds": args.seconds, "build_s": round(time.perf_counter() - clock, 2)}
    for mode in args.modes:
        clock = time.perf_counter()
        report = measure_rollout(rollout, NoiseConfig(impact_mass=mode))
        out[mode] = {"score_s": round(time.perf_counter() - clock, 2), "touchdowns": report.diagnostics["touchdowns"],
                     "mean_mnl_dba": [round(float(v), 3) for v in report.mean_mnl_db]}  # fmt: skip
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
