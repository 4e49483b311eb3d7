"""The paper protocol's noise levels scored twice on the same rollouts: each touchdown's arrested mass (the measure's
default) and the fixed 1.5 kg leg (``impact_mass="fixed"``), per policy and floor, with the median arrested mass and
the 500 Hz peak GRF, and whether the levels follow the peak force across policies.

    python tools/noise_mass_compare.py NAME=POLICY ... [--trials 3] [--seconds 10] --json out/noise_mass.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy import stats

from quietwalk_warp.acoustics.measure import NoiseConfig, measure_rollout
from quietwalk_warp.acoustics.windows import touchdown_windows
from quietwalk_warp.eval import protocols
from quietwalk_warp.policies import load_policy


def _scorer(store: dict):
    def score(arrays: dict):
        arrays = dict(arrays)
        arrays.update(touchdown_windows(arrays.pop("substep_grf"), arrays.pop("substep_sole_z"), arrays["contact"]))
        for mode in ("fixed", "measured"):
            rep = measure_rollout(arrays, NoiseConfig(impact_mass=mode))
            store[mode] = tuple(np.nanmean(np.where(np.isfinite(x), x, np.nan), 1) for x in (rep.mnl_db, rep.pnl_db))
        store["mass_world"] = rep.impact_mass_kg  # the arrested mass (the measured run's), median per world
        return store["measured"][0], store["measured"][1], rep.touchdown_speed_mps

    return score


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policies", nargs="+", metavar="NAME=POLICY")
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--json", required=True)
    args = p.parse_args()
    rows, clock = {}, time.perf_counter()
    for spec in args.policies:
        name, _, path = spec.partition("=")
        store: dict = {}
        _, run = protocols.run_paper(load_policy(path, "cpu"), trials=args.trials, seconds=args.seconds,
                                         footwear=("barefoot",), noise=_scorer(store))  # fmt: skip
        floor = np.array([c.surface for c in run.cells for _ in range(run.trials)])
        fell = np.asarray(run.worlds["fell"], bool)
        per_floor = {}
        for f in protocols.FLOORS:
            keep = (floor == f) & ~fell
            per_floor[f] = {
                "mnl_measured": float(np.mean(store["measured"][0][keep])),
                "mnl_fixed": float(np.mean(store["fixed"][0][keep])),
                "pnl_measured": float(np.mean(store["measured"][1][keep])),
                "pnl_fixed": float(np.mean(store["fixed"][1][keep])),
                "arrested_mass_kg": float(np.nanmean(store["mass_world"][keep])),
                "peak_grf_max_bw": float(np.mean(np.asarray(run.worlds["peak_grf_max_bw"])[keep])),
            }
        rows[name] = per_floor
        print(name, {f: {k: round(v, 2) for k, v in d.items()} for f, d in per_floor.items()}, flush=True)
    # across policies, per floor: do the levels rank as the peak forces do?
    ranks = {}
    for f in protocols.FLOORS:
        peak = [rows[n][f]["peak_grf_max_bw"] for n in rows]
        ranks[f] = {mode: float(stats.spearmanr(peak, [rows[n][f][f"mnl_{mode}"] for n in rows]).statistic)
                    for mode in ("measured", "fixed")}  # fmt: skip
    result = {"rows": rows, "spearman_peak_grf_vs_mnl": ranks, "trials": args.trials, "seconds": args.seconds,
              "wall_s": round(time.perf_counter() - clock, 1)}  # fmt: skip
    with open(args.json, "w") as fh:
        json.dump(result, fh, indent=1)
    print(json.dumps(ranks))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
