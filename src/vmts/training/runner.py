"""The PPO training loop: rsl_rl's PPO, our run folder, progress line, logs and checkpoints."""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from datetime import datetime
from pathlib import Path

import torch
from rsl_rl.algorithms import PPO
from torch.utils.tensorboard import SummaryWriter

from vmts.envs.locomotion import LocomotionEnv
from vmts.training.checkpoint import load_checkpoint, save_checkpoint
from vmts.training.config import TrainCfg, validate_train_cfg


def rsl_rl_cfg(cfg: TrainCfg) -> dict:
    """The dict rsl_rl's ``PPO.construct_algorithm`` expects."""
    gaussian = {"class_name": "GaussianDistribution", "init_std": cfg.init_noise_std}
    return {
        "algorithm": {"class_name": "PPO", **vars(cfg.ppo)},
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.actor_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
            "distribution_cfg": gaussian,
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": "elu",
            "obs_normalization": cfg.obs_normalization,
        },
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "num_steps_per_env": cfg.num_steps_per_env,
        "multi_gpu": None,
    }


def build_ppo(env: LocomotionEnv, cfg: TrainCfg) -> PPO:
    """Construct rsl_rl's PPO (actor, critic, storage) for the env."""
    with _Quiet():
        return PPO.construct_algorithm(env.get_observations(), env, rsl_rl_cfg(cfg), cfg.device)


class _Quiet:  # rsl_rl prints whole model reprs while constructing
    def __enter__(self) -> None:
        self._stdout = sys.stdout
        sys.stdout = open("/dev/null", "w")  # noqa: SIM115

    def __exit__(self, *exc: object) -> None:
        sys.stdout.close()
        sys.stdout = self._stdout


class Trainer:
    """Runs PPO on a :class:`LocomotionEnv`, writing everything into one run folder.

    The run folder holds ``config.json``, ``metrics.csv`` (one row per iteration), tensorboard
    events and ``model_<it>.pt`` checkpoints.
    """

    def __init__(self, cfg: TrainCfg, run_dir: str | Path | None = None) -> None:
        self.cfg = validate_train_cfg(cfg)
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.env.seed)
        stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        self.run_dir = Path(run_dir) if run_dir else Path(cfg.log_root) / cfg.experiment / stamp
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.env = LocomotionEnv(cfg.env, device=cfg.device)
        self.alg = build_ppo(self.env, cfg)
        self.iteration = 0
        if cfg.resume:
            self.load(cfg.resume)
        (self.run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
        self.writer = SummaryWriter(str(self.run_dir))
        self._csv_file = open(self.run_dir / "metrics.csv", "a", newline="")  # noqa: SIM115
        self._csv: csv.DictWriter | None = None

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_payload(self) -> dict:
        """Everything needed to resume or evaluate: networks, optimizer, iteration, config."""
        payload = self.alg.save()
        payload["iter"] = self.iteration
        payload["train_cfg"] = self.cfg.to_dict()
        return payload

    def save(self, path: str | Path | None = None) -> Path:
        """Write a checkpoint (default ``model_<it>.pt`` in the run folder)."""
        path = Path(path) if path else self.run_dir / f"model_{self.iteration}.pt"
        save_checkpoint(path, self.checkpoint_payload())
        return path

    def load(self, path: str | Path) -> None:
        """Restore networks, optimizer and iteration from a checkpoint."""
        data = load_checkpoint(path, map_location=self.cfg.device)
        self.alg.load(data, None, strict=True)
        self.iteration = int(data["iter"])

    # ------------------------------------------------------------------ loop
    def learn(self) -> Path:
        """Train until ``max_iterations`` or ``max_minutes``; returns the last checkpoint.

        Ctrl-C (or any exception) saves a checkpoint of the current networks before leaving.
        """
        cfg, env, alg = self.cfg, self.env, self.alg
        end_it = self.iteration + cfg.max_iterations
        start_wall = time.time()
        obs = env.get_observations()
        alg.train_mode()
        ep_return = torch.zeros(env.num_envs, device=env.device)
        ep_len = torch.zeros(env.num_envs, device=env.device)
        finished_returns: list[float] = []
        finished_lengths: list[float] = []
        try:
            while self.iteration < end_it:
                t0 = time.time()
                logs: dict[str, list[float]] = {}
                with torch.inference_mode():
                    for _ in range(cfg.num_steps_per_env):
                        actions = alg.act(obs)
                        obs, rewards, dones, extras = env.step(actions)
                        alg.process_env_step(obs, rewards, dones, extras)
                        ep_return += rewards
                        ep_len += 1
                        done_ids = dones.nonzero(as_tuple=False).flatten()
                        if len(done_ids):
                            finished_returns += ep_return[done_ids].tolist()
                            finished_lengths += (ep_len[done_ids] * env.dt).tolist()
                            ep_return[done_ids] = 0.0
                            ep_len[done_ids] = 0.0
                        for k, v in extras.get("log", {}).items():
                            logs.setdefault(k, []).append(float(v))
                    alg.compute_returns(obs)
                t1 = time.time()
                losses = alg.update()
                t2 = time.time()
                self.iteration += 1
                finished_returns = finished_returns[-200:]
                finished_lengths = finished_lengths[-200:]
                self._log(t1 - t0, t2 - t1, losses, logs, finished_returns, finished_lengths, start_wall, end_it)
                if self.iteration % cfg.save_interval == 0:
                    self.save()
                if cfg.max_minutes > 0 and time.time() - start_wall > 60.0 * cfg.max_minutes:
                    print(f"\nreached max_minutes={cfg.max_minutes}; stopping", flush=True)
                    break
        except KeyboardInterrupt:
            print("\ninterrupted; saving a checkpoint", flush=True)
        finally:
            last = self.save()
            self.writer.flush()
            self._csv_file.flush()
        return last

    def _log(
        self,
        collect_s: float,
        learn_s: float,
        losses: dict[str, float],
        logs: dict[str, list[float]],
        returns: list[float],
        lengths: list[float],
        start_wall: float,
        end_it: int,
    ) -> None:
        it, n = self.iteration, self.env.num_envs * self.cfg.num_steps_per_env
        row: dict[str, float] = {
            "iteration": it,
            "wall_s": round(time.time() - start_wall, 2),
            "samples_per_s": n / (collect_s + learn_s),
            "collect_s": collect_s,
            "learn_s": learn_s,
            "mean_reward": sum(returns) / len(returns) if returns else math.nan,
            "mean_episode_length_s": sum(lengths) / len(lengths) if lengths else math.nan,
            "learning_rate": self.alg.learning_rate,
            "action_std": float(self.alg.get_policy().output_std.detach().mean()),
        }
        row.update({f"loss/{k}": float(v) for k, v in losses.items()})
        row.update({k: sum(v) / len(v) for k, v in logs.items()})
        for k, v in row.items():
            if k != "iteration" and not (isinstance(v, float) and math.isnan(v)):
                self.writer.add_scalar(k if "/" in k else f"Train/{k}", v, it)
        if self._csv is None:
            self._csv = csv.DictWriter(self._csv_file, fieldnames=list(row), extrasaction="ignore")
            if self._csv_file.tell() == 0:
                self._csv.writeheader()
        self._csv.writerow(row)
        self._csv_file.flush()
        elapsed = time.time() - start_wall
        done = it - (end_it - self.cfg.max_iterations)
        eta = elapsed / max(done, 1) * (end_it - it)
        if self.cfg.max_minutes > 0:
            eta = min(eta, max(0.0, 60 * self.cfg.max_minutes - elapsed))
        print(
            f"it {it:5d}/{end_it} | {row['samples_per_s']:7.0f} steps/s "
            f"(collect {collect_s:4.2f}s, learn {learn_s:4.2f}s) | reward {row['mean_reward']:7.3f} | "
            f"ep len {row['mean_episode_length_s']:5.2f}s | elapsed {elapsed / 60:5.1f} min | "
            f"ETA {eta / 60:5.1f} min",
            flush=True,
        )

    def close(self) -> None:
        """Close logs and physics threads."""
        self.writer.close()
        self._csv_file.close()
        self.env.close()
