"""Training throughput of a config: a short run in a scratch folder, the warm-up iteration left out."""

from __future__ import annotations

import tempfile
from pathlib import Path

from vmts.training.config import TrainCfg
from vmts.training.runner import Trainer


def timed_training(cfg: TrainCfg, iters: int) -> tuple[dict, Trainer]:
    """Train ``iters`` + 1 iterations; the mean collection and update seconds of the last ``iters`` and samples/s.

    Returns the figures and the (closed) trainer, whose networks can still be inspected.
    """
    cfg.max_iterations, cfg.save_interval, cfg.max_minutes = iters + 1, 10_000, 0.0
    with tempfile.TemporaryDirectory() as run:
        t = Trainer(cfg, run_dir=run)
        t.learn()
        t.close()
        rows = (Path(run) / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    data = [dict(zip(header, r.split(","), strict=False)) for r in rows[2:]]  # drop the warm-up iteration
    collect = sum(float(r["collect_s"]) for r in data) / len(data)
    update = sum(float(r["learn_s"]) for r in data) / len(data)
    samples = cfg.env.num_envs * cfg.num_steps_per_env
    return {
        "collect_s": round(collect, 3),
        "update_s": round(update, 3),
        "samples_per_s": round(samples / (collect + update)),
        "iterations_measured": len(data),
    }, t
