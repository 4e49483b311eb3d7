"""Where the env's holding step spends the time raw Newton does not (GPU; #2's last few per cent).

Both from the exact standing pose, at ``--num-envs`` worlds, timed interleaved as ``quietwalk bench`` does and profiled
per kernel (raw and the physics as their captured graphs, the step with ``capture_step`` off; session 8's JSON
profiled raw and the physics eagerly, the likely source of the solver kernels in its step-minus-physics list):
raw = PD + SolverMuJoCo.step x 10 (``bench.raw_substep``); physics = the env's ``sim._substeps()`` (PD with the
torque mean, the solver with contact-force observables, the contact sensor and the GRF accumulation, frames, IMU,
impact); step = the whole ``G1Env.step`` (zero action, offset mode). Prints per-control-step device time by kernel
for each, and the kernels the env adds or spends more on, and the graph-replayed timings of all three.

    python scripts/profile_env_gap.py --num-envs 4096 --json $OUT/gap.json
"""

from __future__ import annotations

import argparse
import collections
import json


def kernel_times(fn, steps: int, device) -> dict[str, float]:
    """Device microseconds per call of ``fn`` by kernel name (torch.profiler, CUDA activity)."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    fn()
    torch.cuda.synchronize(device)
    with profile(activities=[ProfilerActivity.CUDA]) as prof:
        for _ in range(steps):
            fn()
        torch.cuda.synchronize(device)
    out: collections.Counter = collections.Counter()
    for e in prof.key_averages():
        t = getattr(e, "self_device_time_total", 0.0)
        if t > 0:
            out[e.key] += t / steps
    return dict(out)


def main() -> int:
    import torch
    import warp as wp

    from quietwalk_warp.bench import _time_interleaved, device_name, raw_standing_state, raw_substep, versions
    from quietwalk_warp.envs.config import g1_flat
    from quietwalk_warp.envs.g1 import G1Env

    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    device = "cuda:0"
    env = G1Env(g1_flat(num_envs=args.num_envs, device=device, action_mode="offset", reset_joint_noise=0.0,
                        reset_yaw=False))  # fmt: skip
    env.reset()
    sim, cfg = env.sim, env.cfg
    raw = raw_standing_state(sim, args.num_envs, device)
    zeros = torch.zeros(args.num_envs, env.num_actions, device=env.device)

    def raw_substeps():
        for _ in range(cfg.decimation):
            raw_substep(sim, raw, cfg.sim_dt)

    with wp.ScopedDevice(device):
        raw_substeps()
        with wp.ScopedCapture(device=device, stream=env._stream) as cap:
            raw_substeps()
    raw_graph = cap.graph
    steps = {"raw": lambda: wp.capture_launch(raw_graph, stream=env._stream), "physics": sim.step,
             "env_step": lambda: env.step(zeros)}  # fmt: skip
    times = _time_interleaved(steps, device, 3.0)
    result = {"device_name": device_name(device), "versions": versions(), "num_envs": args.num_envs,
              "graph_ms": {k: 1e3 * v for k, v in times.items()}}
    # raw and the physics profiled as the env runs them, graph-replayed (the profiler sees the graphs' kernels)
    kernels = {"raw": kernel_times(steps["raw"], args.steps, device),
               "physics": kernel_times(steps["physics"], args.steps, device)}  # fmt: skip
    env.cfg.capture_step = False
    env._step_graph = None
    kernels["env_step_eager"] = kernel_times(lambda: env.step(zeros), args.steps, device)
    result["device_us_per_step"] = {k: round(sum(v.values()), 1) for k, v in kernels.items()}
    extra = {}
    for name, t in kernels["physics"].items():
        d = t - kernels["raw"].get(name, 0.0)
        if abs(d) > 2.0:
            extra[name] = round(d, 1)
    result["physics_minus_raw_us"] = dict(sorted(extra.items(), key=lambda kv: -abs(kv[1]))[:30])
    torch_side = {k: round(v - kernels["physics"].get(k, 0.0), 1) for k, v in kernels["env_step_eager"].items()
                  if v - kernels["physics"].get(k, 0.0) > 2.0}  # fmt: skip
    result["step_minus_physics_us"] = dict(sorted(torch_side.items(), key=lambda kv: -kv[1])[:30])
    top_raw = sorted(((k, round(v, 1)) for k, v in kernels["raw"].items()), key=lambda kv: -kv[1])
    result["top_raw_us"] = dict(top_raw[:25])
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
