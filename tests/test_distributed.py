"""Data-parallel training on the CPU: 2 processes over gloo hold identical networks after an update."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from vmts.training.distributed import DistInfo, from_environment


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rank(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(
        {"WORLD_SIZE": str(world), "RANK": str(rank), "LOCAL_RANK": str(rank), "MASTER_ADDR": "127.0.0.1"}
    )
    os.environ["MASTER_PORT"] = str(port)
    torch.set_num_threads(1)
    from vmts.training.config import preset
    from vmts.training.runner import Trainer

    cfg = preset("smoke")
    cfg.env.nthread, cfg.max_iterations, cfg.env.num_envs = 1, 1, 8
    t = Trainer(cfg, run_dir=Path(out) / "run")
    first_obs = t.env.get_observations()["policy"].clone()
    t.learn()
    params = {k: v.detach().clone() for k, v in t.alg.get_policy().state_dict().items()}
    t.close()  # leaves the process group
    torch.save({"params": params, "obs": first_obs}, Path(out) / f"rank{rank}.pt")


@pytest.mark.slow  # two processes over gloo
def test_two_ranks_hold_identical_parameters_after_an_update(tmp_path):
    mp.spawn(_rank, args=(2, _free_port(), str(tmp_path)), nprocs=2, join=True)
    a, b = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in (0, 1))
    for k in a["params"]:
        torch.testing.assert_close(a["params"][k], b["params"][k], rtol=0, atol=0)
    assert not torch.equal(a["obs"], b["obs"])  # each rank simulates its own robots (seed + rank)
    # rank 0 alone writes the run folder: one config, one metrics.csv, one checkpoint
    run = tmp_path / "run"
    assert (run / "metrics.csv").read_text().count("\n") == 2 and [p.name for p in run.glob("model_*.pt")] == [
        "model_1.pt"
    ]


def test_environment_of_torchrun(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    assert from_environment() is None
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("RANK", "2")
    monkeypatch.setenv("LOCAL_RANK", "1")
    assert from_environment() == DistInfo(2, 1, 4)
    monkeypatch.setenv("RANK", "4")
    try:
        from_environment()
    except ValueError as exc:
        assert "RANK 4" in str(exc)
    else:
        raise AssertionError("a rank outside the world was accepted")
