"""Data-parallel training over several processes (``torchrun --nproc_per_node=N vmts train ...``).

Each process (rank) simulates its own robots with its own seed (the run's seed + rank) and holds a
copy of the networks; rsl_rl's algorithms average the gradients of every update over the ranks
(``reduce_parameters``), keep the adaptive learning rate the same on every rank, and its running
observation normalizers all-reduce their statistics. The networks start equal (broadcast from rank
0 after construction or loading). Only rank 0 writes the run folder (config, metrics, tensorboard,
checkpoints) and prints progress. The process group is NCCL on CUDA (one GPU per rank:
``cuda:<LOCAL_RANK>``) and gloo on the CPU (tests, laptops).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch

from vmts.errors import ConfigError


@dataclass(frozen=True)
class DistInfo:
    """The place of one process in a data-parallel run."""

    rank: int
    local_rank: int
    world_size: int

    @property
    def is_main(self) -> bool:
        """Rank 0 writes and prints."""
        return self.rank == 0

    def rsl_rl_cfg(self) -> dict:
        """rsl_rl's ``multi_gpu`` config block."""
        return {"global_rank": self.rank, "local_rank": self.local_rank, "world_size": self.world_size}


def from_environment() -> DistInfo | None:
    """The rank, local rank and world size torchrun sets (None when not launched by torchrun with N > 1).

    Raises:
        ConfigError: inconsistent values (a rank outside the world).
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return None
    rank, local = int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0"))
    if not (0 <= rank < world and 0 <= local < world):
        raise ConfigError(f"RANK {rank} and LOCAL_RANK {local} must be in [0, WORLD_SIZE = {world})")
    return DistInfo(rank, local, world)


def setup(info: DistInfo | None, device: str) -> str:
    """Join the process group (once) and return this rank's device ("cuda" becomes ``cuda:<LOCAL_RANK>``)."""
    if info is None:
        return device
    if device.startswith("cuda"):
        device = f"cuda:{info.local_rank}"
        torch.cuda.set_device(info.local_rank)
    if not torch.distributed.is_initialized():
        backend = "nccl" if device.startswith("cuda") else "gloo"
        torch.distributed.init_process_group(backend=backend, rank=info.rank, world_size=info.world_size)
    return device
