"""The training loop: any algorithm of the method registry, our run folder, progress line, logs, checkpoints."""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import torch
from torch.utils.tensorboard import SummaryWriter

from vmts.envs.locomotion import LocomotionEnv
from vmts.errors import ConfigError
from vmts.terrain import TERRAIN_TYPES
from vmts.training import distributed
from vmts.training.build import build_algorithm_for
from vmts.training.checkpoint import (
    RESUME_OVERRIDES,
    CheckpointError,
    check_compatible,
    checkpoint_method,
    config_differences,
    describe_differences,
    load_checkpoint,
    observation_layout,
    save_checkpoint,
    train_cfg_of,
)
from vmts.training.code_state import record_code_state
from vmts.training.config import TrainCfg, validate_train_cfg
from vmts.training.gate_stats import GateStats
from vmts.training.lr_schedule import scheduled_learning_rate
from vmts.training.methods import apply_method, get_method, observed_groups
from vmts.training.metrics_csv import MetricsCsv, metrics_file
from vmts.training.students import load_teacher

if TYPE_CHECKING:
    from vmts.algorithms.distillation import BarlowTwinsDistillation

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Signals after which training saves a checkpoint, flushes its logs and stops (Ctrl-C, preemption)."""

SUMMED_LOGS = frozenset({"Episode/nan_resets"})
"""Env log entries summed over an iteration's steps (the others are averaged)."""


class Trainer:
    """Trains a method of the registry on a :class:`LocomotionEnv`, writing everything into one run folder.

    The loop knows the algorithm only through rsl_rl's interface (act, process_env_step,
    compute_returns, update). The run folder holds ``config.json``, ``git/vmts.diff`` (the code that
    ran: commit, status and diff, as rsl_rl records it), ``metrics.csv`` (one row per iteration),
    tensorboard events and ``model_<it>.pt`` checkpoints; a mixture-of-experts actor
    adds its gate's entropy and mean weights per terrain type to the logs.

    Under ``torchrun --nproc_per_node=N`` the run is data-parallel (``vmts.training.distributed``):
    every rank simulates its own robots with seed + rank, gradients and normalizer statistics are
    averaged over the ranks, and only rank 0 writes the run folder and prints.
    """

    def __init__(self, cfg: TrainCfg, run_dir: str | Path | None = None) -> None:
        self.cfg = validate_train_cfg(apply_method(cfg))
        self.dist = distributed.from_environment()
        self.is_main = self.dist is None or self.dist.is_main
        cfg.device = distributed.setup(self.dist, cfg.device)
        rank = 0 if self.dist is None else self.dist.rank
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        # Subnormal floats cost x86 CPUs tens of cycles an operation; late in training the update's
        # activations and gradients hold enough of them to double its time (benchmarks/denormals.py).
        torch.set_flush_denormal(True)
        torch.manual_seed(cfg.env.seed + rank)
        stamp = datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        if run_dir:
            self.run_dir = Path(run_dir)
        elif cfg.resume:
            self.run_dir = Path(cfg.resume).parent  # a resumed run goes on in its own folder
        else:
            self.run_dir = Path(cfg.log_root) / cfg.experiment_name / stamp
        self.method = get_method(cfg.method)
        metrics = metrics_file(self.run_dir)
        if not cfg.resume and metrics is not None and metrics.stat().st_size > 0:
            raise ConfigError(
                f"run folder {str(self.run_dir)!r} already holds a run's metrics.csv; resume from one of its "
                "checkpoints (--resume) or train into another folder"
            )
        # Everything that can be refused is checked before the env is built and the run folder made.
        resume_data = self._resume_checkpoint(cfg.resume) if cfg.resume else None
        init_data = self._checkpoint_of_method(cfg.init_from) if cfg.init_from and not cfg.resume else None
        env_cfg = cfg.env if rank == 0 else dataclasses.replace(cfg.env, seed=cfg.env.seed + rank)
        self.env = LocomotionEnv(env_cfg, device=cfg.device, observed_groups=observed_groups(cfg))
        self.alg = build_algorithm_for(self.env, cfg, self.dist)
        self.iteration = 0
        if resume_data is not None:
            self.load(cfg.resume, resume_data)
        elif init_data is not None:
            self.init_networks(cfg.init_from, init_data)
        elif self.method.is_student:
            load_teacher(self.alg, self.env, cfg)
        if self.dist is not None:  # every rank starts from rank 0's networks
            self.alg.broadcast_parameters()
        self.stop_signal: int | None = None
        """The signal that stopped :meth:`learn` early (``None``: it ran to its end)."""
        self.writer: SummaryWriter | None = None
        self._csv: MetricsCsv | None = None
        self.wall_offset_s = 0.0
        if self.is_main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            for leftover in self.run_dir.glob("*.tmp"):  # half-written files of a killed run
                leftover.unlink()
            (self.run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
            record_code_state(self.run_dir, self.iteration if cfg.resume else None)
            self.writer = SummaryWriter(str(self.run_dir))
            self._csv = MetricsCsv(self.run_dir / "metrics.csv")
            self.wall_offset_s = self._csv.truncate_after(self.iteration) if cfg.resume else 0.0
        policy = self.alg.get_policy()
        self._gate = GateStats(TERRAIN_TYPES, policy.num_experts) if hasattr(policy, "last_gate") else None

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_payload(self) -> dict:
        """Everything needed to resume or evaluate: networks, optimizer, iteration, config."""
        payload = self.alg.save()
        payload["iter"] = self.iteration
        payload["train_cfg"] = self.cfg.to_dict()
        payload["method"] = self.cfg.method
        payload["obs_layout"] = observation_layout(self.env)
        payload["rng_state"] = {"torch": torch.get_rng_state(), **self.env.rng.get_state()}
        levels = getattr(self.env.terrain, "levels", None)
        if levels is not None:  # the curriculum's state: a resumed run goes on from the same levels
            payload["terrain_levels"] = levels.detach().cpu().clone()
        return payload

    def save(self, path: str | Path | None = None) -> Path:
        """Write a checkpoint (default ``model_<it>.pt`` in the run folder; rank 0 only)."""
        path = Path(path) if path else self.run_dir / f"model_{self.iteration}.pt"
        if self.is_main:
            save_checkpoint(path, self.checkpoint_payload())
        return path

    def _resume_checkpoint(self, path: str | Path) -> dict:
        """Load the checkpoint to resume and refuse it if it trained other settings than this run.

        Raises:
            CheckpointError: unreadable, or settings other than :data:`RESUME_OVERRIDES` differ
                (each named with both values).
        """
        data = self._checkpoint_of_method(path)
        if data.get("slim"):
            raise CheckpointError(
                f"checkpoint {str(path)!r} was slimmed (no optimizer state): it evaluates, exports and plays, "
                "but a run cannot resume from it (--init-from starts a new run from its networks)"
            )
        theirs = train_cfg_of(data)
        mine_d, theirs_d = self.cfg.to_dict(), theirs.to_dict()
        changed = [d for d in config_differences(mine_d, theirs_d) if d not in RESUME_OVERRIDES]
        if changed:
            diffs = describe_differences(changed, theirs_d, mine_d, "in the checkpoint", "asked")
            raise CheckpointError(
                f"a resumed run trains what its checkpoint {str(path)!r} trained; these settings differ from it: "
                f"{diffs} (only {sorted(RESUME_OVERRIDES)} may change)"
            )
        return data

    def load(self, path: str | Path, data: dict | None = None) -> None:
        """Restore networks, optimizer and iteration from a checkpoint of the same method and layout.

        Args:
            path: The checkpoint.
            data: Its content, if already loaded.

        Raises:
            CheckpointError: another method, observation layout or network size (both named).
        """
        if data is None:
            data = load_checkpoint(path, map_location=self.cfg.device)
        self._load_networks(path, data, None)
        self.iteration = int(data["iter"])
        levels = data.get("terrain_levels")
        if levels is not None:
            self.env.set_terrain_levels(levels)
        rng = data.get("rng_state")
        if rng is not None:  # the random sequences go on where the checkpoint left them
            torch.set_rng_state(rng["torch"])
            self.env.rng.set_state(rng)

    def _checkpoint_of_method(self, path: str | Path) -> dict:
        """Load a checkpoint to resume or fine-tune, refusing one of another method before the env is built.

        Raises:
            CheckpointError: unreadable, or of another method (both named).
        """
        data = load_checkpoint(path, map_location=self.cfg.device)
        method = checkpoint_method(data)
        if method != self.cfg.method:
            raise CheckpointError(
                f"checkpoint {str(path)!r} is of method {method!r}, expected method {self.cfg.method!r}"
            )
        return data

    def init_networks(self, path: str | Path, data: dict | None = None) -> None:
        """Start from a checkpoint's networks (a fine-tune) and, where kept, its optimizer.

        A teacher's networks are its actor and critic; a student's are the student and the frozen
        teacher it distils (rsl_rl's distillation names its parts so). The iteration stays 0, and
        the curriculum, random state and run folder are this run's own.

        Args:
            path: The checkpoint.
            data: Its content, if already loaded.

        Raises:
            CheckpointError: unreadable, another method, observation layout or network size (named).
        """
        if data is None:
            data = self._checkpoint_of_method(path)
        networks = ("student", "teacher") if self.method.is_student else ("actor", "critic")
        parts = dict.fromkeys(networks, True)
        parts["optimizer"] = "optimizer_state_dict" in data  # a slimmed checkpoint has none: Adam starts afresh
        self._load_networks(path, data, parts)
        if self.method.is_student and self.cfg.student.rl_coef > 0 and "critic_state_dict" not in data:
            # a student distilled without the RL term: its critic starts from the teacher's
            cast("BarlowTwinsDistillation", self.alg).init_critic_from(load_checkpoint(self.cfg.teacher_checkpoint))

    def _load_networks(self, path: str | Path, data: dict, parts: dict[str, bool] | None) -> None:
        """Load ``parts`` of a checkpoint into the algorithm (rsl_rl's ``load_cfg``; None: every part).

        Raises:
            CheckpointError: another method, observation layout or network size (both named).
        """
        method = self.method
        check_compatible(data, path, self.cfg.method, self.env, method.actor_groups + method.critic_groups)
        try:
            self.alg.load(data, parts, strict=True)
        except RuntimeError as exc:
            raise CheckpointError(
                f"checkpoint {str(path)!r} does not fit this run's networks: {_first_line(exc)}"
            ) from exc

    # ------------------------------------------------------------------ loop
    def learn(self) -> Path:
        """Train until ``max_iterations`` or ``max_minutes``; returns the last checkpoint.

        SIGINT (Ctrl-C), SIGTERM and SIGHUP (preemption) stop the run at the next env step: the
        networks of the last finished iteration are saved, the logs flushed and ``stop_signal``
        set (a second signal interrupts at once). Any exception also saves a checkpoint.
        """
        cfg, env, alg = self.cfg, self.env, self.alg
        end_it = cfg.max_iterations
        start_it = self.iteration
        start_wall = time.time()
        obs = env.get_observations()
        alg.train_mode()
        ep_return = torch.zeros(env.num_envs, device=env.device)
        ep_len = torch.zeros(env.num_envs, device=env.device)
        finished_returns: list[float] = []
        finished_lengths: list[float] = []
        previous = self._catch_stop_signals()
        try:
            while self.iteration < end_it and self.stop_signal is None:
                t0 = time.time()
                logs: dict[str, list[float]] = {}
                with torch.inference_mode():
                    for _ in range(cfg.num_steps_per_env):
                        actions = alg.act(obs)
                        if self._gate is not None:
                            self._gate.add(alg.get_policy().last_gate, env.terrain.terrain_type())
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
                        if self.stop_signal is not None:
                            break
                    if self.stop_signal is not None:  # an unfinished rollout is dropped, not learned from
                        alg.storage.clear()
                        break
                    alg.compute_returns(obs)
                t1 = time.time()
                self._schedule_learning_rate()
                losses = alg.update()
                t2 = time.time()
                self.iteration += 1
                finished_returns = finished_returns[-200:]
                finished_lengths = finished_lengths[-200:]
                self._log(
                    t1 - t0, t2 - t1, losses, logs, finished_returns, finished_lengths, start_wall, start_it, end_it
                )
                if self.iteration % cfg.save_interval == 0:
                    self.save()
                if cfg.max_minutes > 0 and time.time() - start_wall > 60.0 * cfg.max_minutes:
                    print(f"\nreached max_minutes={cfg.max_minutes}; stopping", flush=True)
                    break
        except KeyboardInterrupt:
            self.stop_signal = self.stop_signal or signal.SIGINT
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            if self.stop_signal is not None:
                name = signal.Signals(self.stop_signal).name
                print(f"\n{name}: saving a checkpoint of iteration {self.iteration} and stopping", flush=True)
            last = self.save()
            if self.writer is not None:
                self.writer.flush()  # metrics.csv is flushed row by row
        return last

    def _catch_stop_signals(self) -> dict[int, Any]:
        """Install the stop handlers (main thread only); returns the handlers they replace."""
        if threading.current_thread() is not threading.main_thread():
            return {}

        def stop(signum: int, frame: object) -> None:
            if self.stop_signal is not None:  # second signal: stop now
                raise KeyboardInterrupt
            self.stop_signal = signum

        return {sig: signal.signal(sig, stop) for sig in STOP_SIGNALS}

    def _schedule_learning_rate(self) -> None:
        """Set a student's Adam rate for the coming update from ``student.lr_schedule`` (PPO keeps its own)."""
        st = self.cfg.student
        if not self.method.is_student or st.lr_schedule == "constant":
            return
        lr = scheduled_learning_rate(
            st.lr_schedule, st.learning_rate, st.final_learning_rate, self.iteration, st.lr_decay_iterations
        )
        self.alg.learning_rate = lr
        for group in self.alg.optimizer.param_groups:
            group["lr"] = lr

    def _action_std(self) -> float:
        """Mean std of the Gaussian the policy collected with (0: a student acting with its mean)."""
        if not getattr(self.alg, "rollout_noise", True):
            return 0.0
        return float(self.alg.get_policy().output_std.detach().mean())

    def _log(
        self,
        collect_s: float,
        learn_s: float,
        losses: dict[str, float],
        logs: dict[str, list[float]],
        returns: list[float],
        lengths: list[float],
        start_wall: float,
        start_it: int,
        end_it: int,
    ) -> None:
        it, n = self.iteration, self.env.num_envs * self.cfg.num_steps_per_env
        row: dict[str, float] = {
            "iteration": it,
            "wall_s": round(self.wall_offset_s + time.time() - start_wall, 2),
            "samples_per_s": n / (collect_s + learn_s),
            "collect_s": collect_s,
            "learn_s": learn_s,
            "mean_reward": sum(returns) / len(returns) if returns else math.nan,
            "mean_episode_length_s": sum(lengths) / len(lengths) if lengths else math.nan,
            "learning_rate": self.alg.learning_rate,
            "action_std": self._action_std(),
        }
        row.update({f"loss/{k}": float(v) for k, v in losses.items()})
        row.update({k: sum(v) if k in SUMMED_LOGS else sum(v) / len(v) for k, v in logs.items()})
        if self._gate is not None:
            row.update(self._gate.summary())
            policy = self.alg.get_policy()
            aux = (("last_balance_loss", "loss/load_balance"), ("last_routing_information", "loss/routing_mi"))
            for name, key in aux:
                value = getattr(policy, name, None)
                if value is not None:
                    row[key] = float(value)
        if self.writer is None or self._csv is None:  # not rank 0: nothing to write or print
            return
        for k, v in row.items():
            if k != "iteration" and not (isinstance(v, float) and math.isnan(v)):
                self.writer.add_scalar(k if "/" in k else f"Train/{k}", v, it)
        self._csv.write(row)
        elapsed = time.time() - start_wall
        done = it - start_it
        eta = elapsed / max(done, 1) * (end_it - it)
        if self.cfg.max_minutes > 0:
            eta = min(eta, max(0.0, 60 * self.cfg.max_minutes - elapsed))
        extra = ""
        if "behavior" in losses:  # a student: its losses
            extra += f" | behavior {losses['behavior']:.4f}"
            if "barlow_twins" in losses:
                on, off = losses["bt_on_diagonal"], losses["bt_off_diagonal"]
                extra += f" BT {losses['barlow_twins']:.3f} (on {on:.3f}, off {off:.2f})"
            if "height_map" in losses:
                extra += f" height map {losses['height_map']:.3f}"
            if "rl_surrogate" in losses:
                extra += f" RL value loss {losses['value_function']:.3f}"  # the surrogate is 0 at ratio 1
        if "Curriculum/terrain_level" in row:
            extra += f" | level {row['Curriculum/terrain_level']:4.2f}"
        ended = not math.isnan(row["mean_reward"])  # no episode ended yet (the first iterations, after --resume)
        reward = f"{row['mean_reward']:7.3f}" if ended else "      -"
        length = f"{row['mean_episode_length_s']:5.2f}s" if ended else "    - "
        print(
            f"it {it:5d}/{end_it} | {row['samples_per_s']:7.0f} steps/s "
            f"(collect {collect_s:4.2f}s, learn {learn_s:4.2f}s) | reward {reward} | "
            f"ep len {length}{extra} | elapsed {elapsed / 60:5.1f} min | "
            f"ETA {eta / 60:5.1f} min",
            flush=True,
        )

    def close(self) -> None:
        """Close logs and physics threads."""
        if self.writer is not None and self._csv is not None:
            self.writer.close()
            self._csv.close()
        self.env.close()
        if self.dist is not None and torch.distributed.is_initialized():
            torch.distributed.barrier()  # rank 0 has written its checkpoint; leave the group together
            torch.distributed.destroy_process_group()


def _first_line(exc: Exception) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    sizes = [ln for ln in lines if ln.startswith("size mismatch")]
    return (sizes or lines or [type(exc).__name__])[0]
