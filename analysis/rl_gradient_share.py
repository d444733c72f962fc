"""How large the student's RL term's gradient is beside its imitation loss's: the scale of ``student.rl_coef``.

Run:  python analysis/rl_gradient_share.py --checkpoint results/students/recipe/vmts_student_even_s2/model_1120.pt \
          [--num-envs 128] [--rollouts 4] [--seed 0] [--out results/students/recipe/rl_gradient_share.json]

The student of the checkpoint collects rollouts in its own training env (its teacher's worlds, its
camera with the D435i artifacts, randomized physics; ``--num-envs`` robots), as distillation does,
with the RL term's critic started from its teacher's (``vmts.algorithms.student_rl``). On each
rollout the distillation's update is run twice without a step of the optimizer, once with
``rl_coef`` 0 and once with 1; the first gives the imitation gradient g_I (action MSE and Barlow
Twins), their difference the RL term's g_RL (the loss is linear in ``rl_coef``). Printed and
written: per rollout ||g_I||, ||g_RL||, their ratio and cosine, and their means. With ``rl_coef`` =
c the RL term adds a gradient of c ||g_RL|| beside ||g_I|| (before the update's clipping at
``student.max_grad_norm``, which the sum of both passes through). The student and the critic are
not changed.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import torch

from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_train_cfg
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text
from vmts.training.build import build_algorithm_for
from vmts.training.checkpoint import load_checkpoint
from vmts.training.methods import get_method, observed_groups


def _gradient(alg: Any, rl_coef: float) -> torch.Tensor:
    """[P] the summed gradient of the distillation's update on the stored rollout, with ``rl_coef``; nothing steps.

    The update's side effects are held off for the measurement: the optimizer's step (each window's
    gradient is added up instead), the storage's clearing, the normalizer's update and the critic's
    update. The hidden state it leaves for the next rollout is the caller's to restore.
    """
    params = [p for p in alg.student.parameters()]
    total = [torch.zeros_like(p) for p in params]

    def accumulate(loss: torch.Tensor) -> None:
        grads = torch.autograd.grad(loss, params, allow_unused=True)
        for t, g in zip(total, grads, strict=True):
            if g is not None:
                t += g
        alg.student.detach_hidden_state()

    saved = (alg._step, alg.storage.clear, alg.student.update_normalization, alg.returns.update_critic, alg.rl_coef)
    alg._step, alg.storage.clear = accumulate, lambda: None
    alg.student.update_normalization, alg.returns.update_critic = (lambda obs: None), (lambda obs: 0.0)
    alg.rl_coef = rl_coef
    try:
        alg.update()
    finally:
        alg._step, alg.storage.clear, alg.student.update_normalization, alg.returns.update_critic, alg.rl_coef = saved
    return torch.cat([t.flatten() for t in total])


def measure(checkpoint: str, num_envs: int, rollouts: int, seed: int) -> dict:
    """Per rollout and on average: ||g_I||, ||g_RL||, ||g_RL|| / ||g_I|| and cos(g_I, g_RL)."""
    cfg, data = load_train_cfg(checkpoint)
    if not get_method(cfg.method).is_student:
        raise SystemExit(f"{checkpoint!r} is a {cfg.method!r} checkpoint; the RL term is a student's")
    cfg.student.rl_coef = 1.0
    teacher_cfg, _ = load_train_cfg(cfg.teacher_checkpoint)  # the critic starts from the teacher's: its sizes
    cfg.critic_hidden_dims, cfg.ppo = teacher_cfg.critic_hidden_dims, teacher_cfg.ppo
    cfg.env.num_envs, cfg.env.seed = num_envs, seed
    torch.manual_seed(seed)
    env = LocomotionEnv(cfg.env, observed_groups=observed_groups(cfg))
    alg = build_algorithm_for(env, cfg)
    alg.load(data, {"student": True, "teacher": True}, strict=True)
    alg.init_critic_from(load_checkpoint(cfg.teacher_checkpoint))
    obs = env.get_observations()
    rows = []
    for _ in range(rollouts):
        with torch.inference_mode():
            for _ in range(cfg.num_steps_per_env):
                obs, rewards, dones, extras = env.step(alg.act(obs))
                alg.process_env_step(obs, rewards, dones, extras)
            alg.compute_returns(obs)
        start = alg.last_hidden_states  # both passes start from the rollout's first hidden state
        g_i = _gradient(alg, 0.0)
        alg.last_hidden_states = start
        g_rl = _gradient(alg, 1.0) - g_i
        alg.storage.clear()
        alg.returns.step = 0
        n_i, n_rl = float(g_i.norm()), float(g_rl.norm())
        cos = float(torch.dot(g_i, g_rl) / max(n_i * n_rl, 1e-12))
        rows.append({"imitation_norm": n_i, "rl_norm": n_rl, "ratio": n_rl / n_i, "cosine": cos})
        print(f"rollout {len(rows)}: |g_I| {n_i:.3f}  |g_RL| {n_rl:.3f}  ratio {n_rl / n_i:.2f}  cos {cos:+.3f}")
    env.close()
    mean = {k: sum(r[k] for r in rows) / len(rows) for k in rows[0]}
    spread = {k: math.sqrt(sum((r[k] - mean[k]) ** 2 for r in rows) / max(len(rows) - 1, 1)) for k in rows[0]}
    return {"rollouts": rows, "mean": mean, "std": spread}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True, help="a student checkpoint (model_*.pt)")
    p.add_argument("--num-envs", type=int, default=128, help="robots per rollout")
    p.add_argument("--rollouts", type=int, default=4, help="rollouts measured")
    p.add_argument("--seed", type=int, default=0, help="the env's and torch's seed")
    p.add_argument("--out", default="", help="a JSON file for the figures (none: print only)")
    a = p.parse_args()
    if a.num_envs < 1 or a.rollouts < 1:
        raise SystemExit(f"--num-envs and --rollouts must be >= 1, got {a.num_envs} and {a.rollouts}")
    start = time.time()
    result = measure(a.checkpoint, a.num_envs, a.rollouts, a.seed)
    m, s = result["mean"], result["std"]
    print(
        f"mean over {a.rollouts} rollouts of {a.num_envs} robots: |g_I| {m['imitation_norm']:.3f} +- "
        f"{s['imitation_norm']:.3f}, |g_RL| {m['rl_norm']:.3f} +- {s['rl_norm']:.3f}, ratio {m['ratio']:.2f} +- "
        f"{s['ratio']:.2f}, cosine {m['cosine']:+.3f} +- {s['cosine']:.3f}"
    )
    settings = {"checkpoint": a.checkpoint, "num_envs": a.num_envs, "rollouts": a.rollouts, "seed": a.seed}
    out = {"settings": settings, **result, "seconds": round(time.time() - start, 1), "machine": machine_info()}
    print(f"{out['seconds']} s on {out['machine']}")
    if a.out:
        atomic_write_text(Path(a.out), json.dumps(out, indent=2) + "\n")
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
