"""Student runs: their config built from the teacher checkpoint, and the teacher loaded into the distillation.

A student trains on its teacher's env (terrain, rewards, commands, randomization) with
``STUDENT_NUM_ENVS`` robots and copies its network sizes (encoding, action head, normalization), so
that the teacher's weights load strictly and its action head fits the student. Three settings
differ from the teacher's, for the robot's sake (each flag overrides them):

- the depth camera is on, with the camera's own defaults (a teacher's checkpoint holds camera
  settings it never used), and gives what a real D435i gives (``depth_artifacts.D435I``: invalid
  pixels, holes, noise growing with depth, late frames, blank stretches of up to 3 s);
- half of the robots have the motor drivers' explicit PD law (``STUDENT_EXPLICIT_PD_PROB``);
- robots are spread evenly over every row of the grid and stay there (no curriculum): DAgger
  labels the states the student visits, and the rows it must learn are the hard ones. On the
  curriculum a fresh student never gets there: 600 iterations left the earlier students on rows
  0.4-0.5 on average, and robots started on every row were demoted from a mean row of 4.5 to 0.55
  within 24 iterations (a student that falls within 2 s is demoted at each reset). Each robot's
  row is drawn at random (``init_levels = "random"``), which can leave a row with no robot of a
  type and another with five or six; ``--env.terrain.init-levels even`` deals each type's robots
  out over the rows in turn instead. Measured over three distillation seeds each (docs/students.md),
  the even rows kept 79.0-82.8% of the teacher's protocol survival against 77.9-89.5% for random
  rows, and no even-rows seed met every course goal where two random-rows seeds did.

Everything a student needs is then in its own config: a student checkpoint is evaluated,
played and exported without the teacher file.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, cast

from vmts.errors import ConfigError
from vmts.sensors.depth_artifacts import D435I
from vmts.sensors.depth_camera import DepthCameraCfg
from vmts.training.checkpoint import (
    CheckpointError,
    check_compatible,
    config_differences,
    describe_differences,
    load_train_cfg,
)
from vmts.training.config import TrainCfg
from vmts.training.methods import METHODS, get_method

if TYPE_CHECKING:
    from vmts.algorithms.distillation import BarlowTwinsDistillation
    from vmts.envs.locomotion import LocomotionEnv
    from vmts.policies.student import DepthStudent

STUDENT_NUM_ENVS = 256
"""Robots of a student run (each renders a depth image; the paper's students use fewer envs than teachers)."""

STUDENT_EXPLICIT_PD_PROB = 0.5
"""Share of a student run's robots whose PD law is evaluated explicitly (the motor drivers' law), the
others' implicitly (the teacher's training): the exported policy is checked under both."""

COPIED_FROM_TEACHER = (
    "teacher",
    "actor_hidden_dims",
    "obs_normalization",
    "init_noise_std",
    "critic_hidden_dims",
    "ppo",
)
"""Settings a student takes from its teacher's config (so the teacher loads and its head fits, and the
critic of the RL term, ``student.rl_coef``, starts from the teacher's with its discount)."""


def student_methods() -> list[str]:
    """Names of the student methods."""
    return [n for n, m in METHODS.items() if m.is_student]


def student_train_cfg(method: str, teacher_checkpoint: str) -> TrainCfg:
    """The starting config of a student run distilling ``teacher_checkpoint``.

    Raises:
        ConfigError: ``method`` is not a student method.
        CheckpointError: the checkpoint is not of the teacher method the student distils.
    """
    if not get_method(method).is_student:
        raise ConfigError(f"--teacher is for the student methods {student_methods()}; method {method!r} is not one")
    theirs, _ = _teacher_checkpoint(method, teacher_checkpoint)
    cfg = TrainCfg(method=method)
    cfg.env = copy.deepcopy(theirs.env)
    cfg.env.num_envs = STUDENT_NUM_ENVS
    # the camera's defaults, not the teacher's unused settings (saved with whatever default its run had)
    cfg.env.depth_camera = DepthCameraCfg(enabled=True, artifacts=copy.deepcopy(D435I))
    cfg.env.terrain.max_init_level = cfg.env.terrain.num_levels - 1
    cfg.env.terrain.curriculum = False
    cfg.env.terrain.init_levels = "random"
    if cfg.env.sim.backend == "mujoco_cpu":
        cfg.env.randomization.explicit_pd_prob = STUDENT_EXPLICIT_PD_PROB
    for name in COPIED_FROM_TEACHER:
        setattr(cfg, name, copy.deepcopy(getattr(theirs, name)))
    cfg.teacher_checkpoint = teacher_checkpoint
    cfg.max_iterations = 1000
    cfg.max_minutes = 60.0
    cfg.device = theirs.device
    return cfg


def load_teacher(alg: BarlowTwinsDistillation, env: LocomotionEnv, cfg: TrainCfg) -> None:
    """Load the teacher checkpoint of a fresh student run, and start the student's head from it.

    Raises:
        CheckpointError: no teacher given, a checkpoint of another method, other network sizes than
            the student's config copies (named with both values), or another observation layout.
    """
    m = get_method(cfg.method)
    path = cfg.teacher_checkpoint
    if not path:
        raise CheckpointError(f"{cfg.method!r} is a student: name its {m.teacher_method!r} teacher with --teacher CKPT")
    theirs, data = _teacher_checkpoint(cfg.method, path)
    mine_d, theirs_d = cfg.to_dict(), theirs.to_dict()
    differ = config_differences(
        {k: mine_d[k] for k in COPIED_FROM_TEACHER}, {k: theirs_d[k] for k in COPIED_FROM_TEACHER}
    )
    if differ:
        diffs = describe_differences(differ, theirs_d, mine_d, "in the teacher", "in the student")
        raise CheckpointError(f"the student's teacher networks differ from {path!r}: {diffs}")
    check_compatible(data, path, m.teacher_method, env, get_method(m.teacher_method).actor_groups)
    alg.load(data, {"teacher": True}, strict=True)
    alg.init_critic_from(data)  # the RL term's critic, where there is one
    if cfg.student.init_from_teacher:
        cast("DepthStudent", alg.get_policy()).init_head_from(alg.teacher)  # rsl_rl types it as an MLPModel


def _teacher_checkpoint(method: str, path: str) -> tuple[TrainCfg, dict]:
    """The config and content of the teacher checkpoint of student ``method``.

    Raises:
        CheckpointError: unreadable, or of another method than the student's teacher (both named).
    """
    teacher_method = get_method(method).teacher_method
    theirs, data = load_train_cfg(path)
    if theirs.method != teacher_method:
        raise CheckpointError(
            f"{method!r} distils a {teacher_method!r} teacher; checkpoint {path!r} is of method {theirs.method!r}"
        )
    return theirs, data
