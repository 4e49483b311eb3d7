"""Multi-GPU training through torchrun and rsl-rl's data-parallel PPO (gradients and KL all-reduced).

    torchrun --nproc_per_node=N -m quietwalk_warp.cli train --distributed --preset g1-flat --num-envs 4096

Each rank simulates ``--num-envs`` worlds on ``cuda:LOCAL_RANK`` with its own seed (seed + rank); rank 0 writes
logs and checkpoints. On CPU (tests, CI) the same path runs with the gloo backend.
"""

from __future__ import annotations

import os

import torch
from rsl_rl.runners import OnPolicyRunner


def rank_info() -> dict:
    """WORLD_SIZE / RANK / LOCAL_RANK as torchrun sets them (1 / 0 / 0 without torchrun)."""
    return {
        "world_size": int(os.environ.get("WORLD_SIZE", "1")),
        "rank": int(os.environ.get("RANK", "0")),
        "local_rank": int(os.environ.get("LOCAL_RANK", "0")),
    }


def setup_distributed(cfg) -> dict:
    """Adapt a TrainConfig to this rank: device cuda:LOCAL_RANK (unless the config asks for cpu), seed + rank."""
    info = rank_info()
    if info["world_size"] < 1 or not 0 <= info["rank"] < info["world_size"]:
        raise ValueError(f"distributed: inconsistent torchrun environment {info}")
    if cfg.env.device != "cpu":
        cfg.env.device = f"cuda:{info['local_rank']}"
        if torch.cuda.is_available():
            torch.cuda.set_device(info["local_rank"])
    cfg.seed = cfg.seed + info["rank"]
    return info


def teardown_distributed() -> None:
    """Wait for every rank, then destroy the process group, so no rank exits while gloo/NCCL threads still talk to it
    (without it a CPU gloo run sometimes ended with "terminate called without an active exception", SIGABRT)."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()


class QuietWalkRunner(OnPolicyRunner):
    """rsl-rl's OnPolicyRunner; multi-process also on CPU (gloo), NCCL on CUDA as upstream."""

    def _configure_multi_gpu(self) -> None:
        info = rank_info()
        if info["world_size"] <= 1 or str(self.device) != "cpu":
            return super()._configure_multi_gpu()
        self.gpu_world_size, self.is_distributed = info["world_size"], True
        self.gpu_local_rank, self.gpu_global_rank = info["local_rank"], info["rank"]
        self.cfg["multi_gpu"] = {"global_rank": info["rank"], "local_rank": info["local_rank"],
                                 "world_size": info["world_size"]}  # fmt: skip
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="gloo", rank=info["rank"], world_size=info["world_size"])


def parameters_in_sync(module: torch.nn.Module) -> bool:
    """True when every rank holds the same parameters (a checksum all-gathered; call on every rank)."""
    if not torch.distributed.is_initialized():
        return True
    flat = torch.cat([p.detach().reshape(-1).double() for p in module.parameters()])
    checksum = torch.stack([flat.sum(), (flat * torch.arange(flat.numel(), device=flat.device) % 7919).sum()])
    gathered = [torch.zeros_like(checksum) for _ in range(torch.distributed.get_world_size())]
    torch.distributed.all_gather(gathered, checksum)
    return all(torch.allclose(g, gathered[0], rtol=0, atol=1e-9 * max(1.0, float(gathered[0].abs().max()))) for g in gathered)
