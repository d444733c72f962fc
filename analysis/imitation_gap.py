"""Where a student's actions leave its teacher's: the imitation gap per terrain type, and before falls.

Run:  python analysis/imitation_gap.py --checkpoint results/students/recipe/vmts_student/model_1742.pt \
          [--num-envs 128] [--duration-s 20] [--seed 1] [--driver student] \
          [--out results/students/recipe/imitation_gap.json]

The student drives the robots on the paper protocol's worlds (its camera with the D435i artifacts it
was trained with, physics randomized, as ``vmts eval --protocol paper``); at every step the frozen
teacher stored in the student's checkpoint labels the same state from its privileged observations,
as distillation does (``--driver teacher``: the teacher drives and the student answers the same
states, so the teacher's falls and where they happen compare with the student's). Per terrain type,
over the steps each robot is alive until its first fall:

- ``action_mse``: mean over steps and joints of (a_S - a_T)^2, the distillation's behaviour loss with
  the student's mean action (rad^2 of joint targets / action scale^2; training's figure uses the
  student's samples, so it is higher by about the action variance);
- ``action_mse_outside_falls``: the same without the run-ups to falls (below), where the teacher,
  asked about states it never met, answers with large actions;
- ``joint_rmse``: per joint, sqrt of the mean of (a_S - a_T)^2 outside the run-ups, joints in the
  P1's order (abad, hip, knee; left then right);
- ``action_mse_before_fall``: the same over the last ``--before-fall-s`` seconds before each fall
  (robots that fell only), beside ``action_mse_far_from_fall`` over their earlier steps;
- ``survival_time_s`` of the run (s of ``--duration-s``);
- for a student with a height-map decoder (``student.height_map_coef`` > 0), ``height_map_mse``: the
  mean squared error of the map it reconstructs from its memory against the privileged one, outside
  the run-ups to falls (the units of the teacher's height-map observation), beside
  ``height_map_flat_mse``, the error of a flat map at the right height (each map's own mean), and
  ``height_map_shape_mse``, the decoder's error with each map's mean taken out of both (its error on
  the terrain's shape alone; the flat map's is ``height_map_flat_mse``); and both over the map's
  points within 0.1 m of the base along its heading (``..._under``: the ground under the feet, which
  the camera lost from view, from 0.11 m ahead, before the robot reached it).

- ``edge_share``: the share of the alive steps outside the run-ups whose next footholds cross an edge
  of the ground (``vmts.sensors.height_map.foothold_edge_m`` of the clean map >= ``--edge-height-m``),
  with ``action_mse_at_edges`` and ``action_mse_off_edges`` over those steps and the others;
- ``by_command``: the same robots' alive steps split by the commanded forward speed v_x (base
  frame) of the step: ``forward`` (v_x > ``DIRECTION_MPS``: into the camera's view), ``backward``
  (v_x < -``DIRECTION_MPS``: onto ground the forward camera may never have seen, which the teacher's
  map, centred on the base, covers), ``other`` (turning, side steps, standing); per class its share
  of the robot-time, its action gap outside the run-ups, the falls whose last step had that command
  and the falls per robot-minute in it.

A gap that is large on one terrain type, or that grows before the falls, names where the student
does not do what its teacher would in its own states (the question distillation answers); a small
gap where the robots fall says the teacher's labels themselves do not hold the student up there.
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import torch

from vmts.evaluation.evaluate import EvalCfg, make_eval_env
from vmts.evaluation.policy import load_train_cfg
from vmts.measurements import machine_info
from vmts.outputs import atomic_write_text
from vmts.sensors.height_map import foothold_edge_m, grid_points
from vmts.training.build import build_algorithm_for
from vmts.training.methods import get_method

UNDER_M = 0.1
"""Height-map points within this distance of the base along its heading count as under the feet (m)."""
DIRECTION_MPS = 0.1
"""A step's commanded v_x beyond +-this is walking forward or backward (m/s); within it, "other"."""
COMMAND_CLASSES = ("forward", "backward", "other")


def command_classes(cmd_x: torch.Tensor) -> torch.Tensor:
    """[...] long: each commanded v_x's index in ``COMMAND_CLASSES`` (forward, backward, other)."""
    cls = torch.full_like(cmd_x, 2, dtype=torch.long)
    cls[cmd_x > DIRECTION_MPS] = 0
    cls[cmd_x < -DIRECTION_MPS] = 1
    return cls


def by_command(
    sq_mean: torch.Tensor,
    cls: torch.Tensor,
    alive_at: torch.Tensor,
    steady: torch.Tensor,
    fell_at: torch.Tensor,
    dt: float,
) -> dict[str, dict]:
    """Per command class: share of the alive robot-steps, action gap outside run-ups, falls, falls per minute.

    Args:
        sq_mean: [T, N] each step's mean over the joints of (a_S - a_T)^2.
        cls: [T, N] each step's command class (:func:`command_classes`).
        alive_at: [T, N] the robot was alive when the step began (only the robots to report).
        steady: [T, N] alive steps outside the run-ups to falls.
        fell_at: [N] the step each robot fell at (-1: never; only robots in ``alive_at`` count).
        dt: seconds a step.
    """
    total = alive_at.sum().clamp(min=1)
    robots = alive_at.any(dim=0)
    fallen = (fell_at >= 0) & robots
    fall_cls = cls.gather(0, fell_at.clamp(min=0)[None]).squeeze(0)[fallen]  # class of each fall's last step
    out = {}
    for k, name in enumerate(COMMAND_CLASSES):
        m, ms = alive_at & (cls == k), steady & (cls == k)
        minutes = float(m.sum()) * dt / 60.0
        falls = int((fall_cls == k).sum())
        out[name] = {
            "time_share": float(m.sum() / total),
            "action_mse_outside_falls": None if ms.sum() == 0 else float((sq_mean * ms).sum() / ms.sum()),
            "falls": falls,
            "falls_per_robot_minute": None if minutes == 0 else falls / minutes,
        }
    return out


def fall_windows(alive_at: torch.Tensor, fell_at: torch.Tensor, window: int) -> tuple[torch.Tensor, torch.Tensor]:
    """[T, N] masks of the alive steps of fallen robots: within ``window`` steps of their fall, and earlier.

    ``alive_at[t, i]``: robot i was alive when step t began; ``fell_at[i]``: the step it fell at (-1: never).
    """
    time = torch.arange(alive_at.shape[0], device=alive_at.device)[:, None]
    fell = (fell_at >= 0)[None]
    near = alive_at & fell & (time > fell_at[None] - window)
    return near, alive_at & fell & ~near


def height_map_errors(decoded: torch.Tensor, true: torch.Tensor, under: torch.Tensor) -> dict[str, torch.Tensor]:
    """[N] mean squared errors over the points of [N, P] decoded and true maps (``under``: [P] bool).

    Keys: "" (decoded - true), "shape_" (the same with each row's mean error taken out), "flat_"
    (true - its row's mean: a flat map at the right height), and "shape_under_", "flat_under_" over
    the ``under`` points alone.
    """
    err = decoded - true
    shape = (err - err.mean(dim=1, keepdim=True)) ** 2
    flat = (true - true.mean(dim=1, keepdim=True)) ** 2
    return {
        "": (err**2).mean(dim=1),
        "shape_": shape.mean(dim=1),
        "flat_": flat.mean(dim=1),
        "shape_under_": shape[:, under].mean(dim=1),
        "flat_under_": flat[:, under].mean(dim=1),
    }


def imitation_gap(
    checkpoint: str,
    num_envs: int,
    duration_s: float,
    seed: int,
    before_fall_s: float,
    driver: str = "student",
    edge_height_m: float = 0.05,
) -> dict:
    """Roll ``driver`` (student or teacher) out under the protocol, comparing their mean actions; see the module."""
    train_cfg, data = load_train_cfg(checkpoint)
    if not get_method(train_cfg.method).is_student:
        raise SystemExit(f"{checkpoint!r} is a {train_cfg.method!r} checkpoint; the imitation gap needs a student")
    cfg = EvalCfg(checkpoint=checkpoint, protocol="paper", num_envs=num_envs, duration_s=duration_s, seed=seed)
    env = make_eval_env(copy.deepcopy(train_cfg.env), cfg, seed)  # refuses bad settings before building
    alg = build_algorithm_for(env, train_cfg)
    alg.load(data, {"student": True, "teacher": True}, strict=True)
    alg.eval_mode()
    n, dev, steps = env.num_envs, env.device, int(round(duration_s / env.dt))
    window = max(1, int(round(before_fall_s / env.dt)))
    sq = torch.zeros(steps, n, env.num_actions, device=dev)  # (a_S - a_T)^2 of every step
    alive_at = torch.zeros(steps, n, dtype=torch.bool, device=dev)
    at_edge = torch.zeros(steps, n, dtype=torch.bool, device=dev)  # an edge under the next footholds
    cmd_x = torch.zeros(steps, n, device=dev)  # each step's commanded forward speed (m/s, base frame)
    alive = torch.ones(n, dtype=torch.bool, device=dev)
    fell_at = torch.full((n,), -1, dtype=torch.long, device=dev)
    decodes = getattr(alg.student, "height_map_decoder", None) is not None
    hm_under = grid_points(train_cfg.env.height_map, dev)[:, 0].abs() <= UNDER_M + 1e-6  # [P] points under the feet
    hm: dict[str, torch.Tensor] = {}  # [T, N] each step's errors, by height_map_errors' keys
    obs = env.get_observations()
    with torch.inference_mode():
        for t in range(steps):
            a_s, a_t = alg.student(obs), alg.teacher(obs)
            sq[t] = (a_s - a_t) ** 2
            if decodes:
                for key, v in height_map_errors(alg.student.decode_height_map(), obs["height_map"], hm_under).items():
                    hm.setdefault(key, torch.zeros(steps, n, device=dev))[t] = v
            alive_at[t] = alive
            at_edge[t] = foothold_edge_m(train_cfg.env.height_map, env.height_map_clean) >= edge_height_m
            cmd_x[t] = env.commands[:, 0]
            obs, _, dones, _ = env.step(a_s if driver == "student" else a_t)
            alg.student.reset(dones)
            alg.teacher.reset(dones)
            fell_at[alive & dones] = t
            alive &= ~dones
            if not alive.any():
                steps = t + 1
                break
    env.close()
    sq, alive_at, at_edge, cls = sq[:steps], alive_at[:steps], at_edge[:steps], command_classes(cmd_x[:steps])
    sq_mean = sq.mean(dim=2)  # [T, N] each step's gap, averaged over the joints
    hm = {key: v[:steps] for key, v in hm.items()}
    fell = fell_at >= 0
    near, far = fall_windows(alive_at, fell_at, window)
    survival = torch.where(fell, fell_at + 1, steps).float() * env.dt

    def mse(mask: torch.Tensor) -> float | None:
        count = mask.sum()
        return None if count == 0 else float((sq_mean * mask).sum() / count)

    def report(robots: torch.Tensor) -> dict:
        m = alive_at & robots[None]
        steady = m & ~near
        per_joint = (sq * steady[..., None]).sum(dim=(0, 1)) / steady.sum().clamp(min=1)
        row = {
            "num_robots": int(robots.sum()),
            "fell": int((fell & robots).sum()),
            "survival_time_s": float(survival[robots].mean()),
            "action_mse": mse(m),
            "action_mse_outside_falls": mse(steady),
            "joint_rmse": [round(float(v), 4) for v in per_joint.sqrt()],
            "action_mse_before_fall": mse(near & robots[None]),
            "action_mse_far_from_fall": mse(far & robots[None]),
            "edge_share": float((steady & at_edge).sum() / steady.sum().clamp(min=1)),
            "action_mse_at_edges": mse(steady & at_edge),
            "action_mse_off_edges": mse(steady & ~at_edge),
            "by_command": by_command(sq_mean, cls, m, steady, fell_at, env.dt),
        }
        if decodes:
            count = steady.sum().clamp(min=1)
            for key, v in hm.items():
                row[f"height_map_{key}mse"] = float((v * steady).sum() / count)
        return row

    types = env.terrain.terrain_type()
    out = {"all": report(torch.ones(n, dtype=torch.bool, device=dev))}
    for k, name in enumerate(env.terrain.type_names):
        if (types == k).any():
            out[name] = report(types == k)
    return {
        "checkpoint": checkpoint,
        "settings": {
            "num_envs": num_envs,
            "duration_s": duration_s,
            "seed": seed,
            "before_fall_s": before_fall_s,
            "driver": driver,
            "edge_height_m": edge_height_m,
        },
        "machine": machine_info(),
        "per_terrain_type": out,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="a student's model_*.pt (it holds its teacher)")
    ap.add_argument("--num-envs", type=int, default=128)
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--before-fall-s", type=float, default=0.5, help="seconds before a fall counted as its run-up")
    ap.add_argument(
        "--driver",
        choices=("student", "teacher"),
        default="student",
        help="who moves the robots (the other labels the same states): the student, as in distillation, "
        "or its teacher, whose falls and directions then compare with the student's",
    )
    ap.add_argument(
        "--edge-height-m", type=float, default=0.05, help="the smallest break of the ground that is an edge (m)"
    )
    ap.add_argument("--out", default="", help="write the JSON here as well")
    args = ap.parse_args()
    if args.num_envs < 1 or args.duration_s <= 0 or args.before_fall_s <= 0 or not args.edge_height_m > 0:
        raise SystemExit(
            f"--num-envs must be >= 1 and --duration-s, --before-fall-s, --edge-height-m > 0, got {args.num_envs}, "
            f"{args.duration_s}, {args.before_fall_s}, {args.edge_height_m}"
        )
    result = imitation_gap(
        args.checkpoint,
        args.num_envs,
        args.duration_s,
        args.seed,
        args.before_fall_s,
        args.driver,
        args.edge_height_m,
    )
    print(
        f"{args.checkpoint}: {args.num_envs} robots x {args.duration_s:g} s, seed {args.seed}, "
        f"driven by the {args.driver}"
    )
    print(
        f"{'terrain':<12} {'robots':>6} {'fell':>5} {'survival s':>10} {'MSE':>7} {'MSE steady':>10} "
        f"{'MSE pre-fall':>12} {'MSE earlier':>11}  joint RMSE (steady)"
    )

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    for name, row in result["per_terrain_type"].items():
        print(
            f"{name:<12} {row['num_robots']:>6} {row['fell']:>5} {row['survival_time_s']:>10.1f} "
            f"{fmt(row['action_mse']):>7} {fmt(row['action_mse_outside_falls']):>10} "
            f"{fmt(row['action_mse_before_fall']):>12} {fmt(row['action_mse_far_from_fall']):>11}  "
            + " ".join(f"{v:.2f}" for v in row["joint_rmse"])
            + (
                f"  height map MSE {row['height_map_mse']:.3f}, of its shape {row['height_map_shape_mse']:.3f}"
                f" (flat map {row['height_map_flat_mse']:.3f}); under the feet {row['height_map_shape_under_mse']:.3f}"
                f" (flat {row['height_map_flat_under_mse']:.3f})"
                if "height_map_mse" in row
                else ""
            )
        )
    print(f"an edge of >= {args.edge_height_m:g} m under the next footholds: share of the steady steps, MSE at / off")
    for name, row in result["per_terrain_type"].items():
        at, off = fmt(row["action_mse_at_edges"]), fmt(row["action_mse_off_edges"])
        print(f"{name:<12} {row['edge_share']:.3f}  {at} / {off}")
    print(f"by the commanded v_x (beyond +-{DIRECTION_MPS} m/s): share of the time, steady MSE, falls per robot-minute")
    for name, row in result["per_terrain_type"].items():
        cells = []
        for cls_name, c in row["by_command"].items():
            rate = "-" if c["falls_per_robot_minute"] is None else f"{c['falls_per_robot_minute']:.2f}"
            cells.append(f"{cls_name} {c['time_share']:.2f} / {fmt(c['action_mse_outside_falls'])} / {rate}")
        print(f"{name:<12} " + "; ".join(cells))
    print(f"machine: {result['machine']}")
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
