"""What ``vmts reproduce`` runs: the paper's six methods, their budgets and the order of the stages.

Budgets follow the paper: the two-phase methods get N teacher iterations and N student
iterations, the single-phase methods (Blind, PIE) 2N iterations. A teacher is trained once and
reused by its two students (VMTS teacher: Ours, Ours w/o Barlow; TS teacher: TS, Ours w/o MoE).
Robots per run come from the preset: the privileged teachers and Blind run without a camera and
with many robots; every method with a camera (the students, PIE) with fewer (on 2 CPU cores a
depth image per robot and step is the main cost).

| preset | N | teachers, Blind | students, PIE | eval |
|---|---|---|---|---|
| cpu | 2700 | 1024 robots | 256 robots | paper protocol (128 robots, 100 s, 3 seeds); sim2sim, every course, 3 trials |
| gpu | 4000 (the paper's) | 4096 robots on CUDA | 1024 robots | the same |
| smoke | 1 | 8 robots, tiny networks | 4 robots, 24 x 16 images | 14 robots, 0.2 s, 1 seed; 0.2 s of flat (tests) |

The two teachers are evaluated too, not as rows of the table but as what their students are
measured against: each on its students' robots per terrain type (:data:`TEACHER_WORLDS`), so that
the report gives every student's survival as a share of its teacher's, paired by seed.

After the protocol, each table method is exported and walked over the shipped ``vmts sim2sim``
courses in plain MuJoCo under both actuator models (training's servos, explicit PD at 1 kHz), its
depth from MuJoCo's ray casting (no OpenGL needed): which methods cross the 15 cm step and the 30 deg
ramp from what they see.

The CPU preset's N is what the recipe's VMTS teacher needed to reach its goal (>= 80 s under the
paper's protocol: 2731 iterations in 118 min on 2 cores); the students then get 2700 iterations too,
more than twice the 60 min (1120-1290 iterations) of the students' recipe. The first CPU reproduction
(``results/paper``) used N = 1000 under the earlier curriculum, which left every method on the easy
rows. ``vmts reproduce --dry-run`` prints each stage's wall time as measured runs took it
(``vmts.reproduce.budget``).
"""

from __future__ import annotations

from dataclasses import dataclass

from vmts.training.config import TrainCfg, preset
from vmts.training.methods import METHODS
from vmts.training.students import student_train_cfg

TABLE_METHODS: tuple[str, ...] = (
    "blind",
    "pie",
    "ts_student",
    "vmts_student",
    "vmts_student_no_bt",
    "vmts_student_no_moe",
)
"""The rows of the paper's table, in its order (our method names)."""

PAPER_TABLE: dict[str, tuple[str, float, float, float]] = {
    "blind": ("Blind", 0.929, 0.076, 84.675),
    "pie": ("PIE", 0.546, 0.084, 87.111),
    "ts_student": ("TS", 0.673, 0.097, 88.601),
    "vmts_student": ("Ours", 0.535, 0.071, 88.485),
    "vmts_student_no_bt": ("Ours w/o Barlow", 0.554, 0.079, 88.652),
    "vmts_student_no_moe": ("Ours w/o MoE", 0.593, 0.093, 87.011),
}
"""The paper's Table "Evaluate Result": name, velocity error, height error, survival (s of 100)."""

TEACHER_OF: dict[str, str] = {name: m.teacher_method for name, m in METHODS.items() if m.is_student}
"""The teacher stage each student distils, in the registry's order (the registry says which: one place)."""

TEACHER_WORLDS: dict[str, str] = {"vmts_teacher": "vmts_student", "ts_teacher": "ts_student"}
"""Each teacher's reference evaluation runs on the robots per terrain type of this student (the
protocol gives a policy the mix it trained on, and a student's differs from its teacher's): so
each student's survival is a share of its teacher's on the same worlds, paired by seed. Both
students of a teacher train on the same mix."""


@dataclass(frozen=True)
class ReproducePreset:
    """Budgets and sizes of one reproduction."""

    name: str
    iterations: int
    """N: iterations of each phase (single-phase methods get 2N)."""
    train_preset: str
    """``vmts train --preset`` the RL runs start from (its terrain is forced to the curriculum)."""
    rl_envs: int
    """Robots of the camera-free RL runs (the teachers, Blind)."""
    camera_envs: int
    """Robots of the runs with a camera (the students, PIE)."""
    eval_num_envs: int | None = None
    """Robots of each evaluation seed (None: the paper protocol's 128)."""
    eval_duration_s: float | None = None
    """Seconds of each evaluation (None: the paper protocol's 100 s)."""
    eval_num_seeds: int | None = None
    """Seeds of each evaluation (None: the paper protocol's 3)."""
    sim2sim_course: str = "all"
    """``vmts sim2sim --course`` of each table method, under both actuator models (``all``: every shipped one)."""
    sim2sim_trials: int = 3
    """Trials per course (trial 0 from the nominal start, the others perturbed)."""
    sim2sim_duration_s: float = 0.0
    """Seconds of each course (0: the course's own)."""
    tiny: bool = False
    """Tests: small terrain grid, small images, short rollouts."""


REPRODUCE_PRESETS: dict[str, ReproducePreset] = {
    "cpu": ReproducePreset("cpu", 2700, "cpu_terrain", 1024, 256),
    "gpu": ReproducePreset("gpu", 4000, "gpu", 4096, 1024),
    "smoke": ReproducePreset(
        "smoke",
        1,
        "smoke",
        8,
        4,
        14,
        0.2,
        1,
        sim2sim_course="flat",
        sim2sim_trials=1,
        sim2sim_duration_s=0.2,
        tiny=True,
    ),
}
"""The reproduction presets (``vmts reproduce --preset NAME``)."""


@dataclass(frozen=True)
class Stage:
    """One step of the reproduction."""

    name: str
    """``train:<method>``, ``eval:<method>``, ``sim2sim:<method>`` or ``report``."""
    method: str = ""
    iterations: int = 0
    """Training stages: total iterations of the run."""
    teacher: str = ""
    """Student stages: the method of the teacher stage whose checkpoint they distil."""
    robots_from: str = ""
    """A teacher's evaluation: the student stage whose checkpoint's robots per type it runs on."""


def stages(p: ReproducePreset, iterations: int | None = None) -> list[Stage]:
    """Every stage, in the order they run.

    Teachers, single-phase methods, students, evaluations (the table's, then the teachers' on their
    students' worlds), courses, report.
    """
    n = p.iterations if iterations is None else iterations
    out = [Stage(f"train:{m}", m, n) for m in ("vmts_teacher", "ts_teacher")]
    out += [Stage(f"train:{m}", m, 2 * n) for m in ("blind", "pie")]
    out += [Stage(f"train:{m}", m, n, TEACHER_OF[m]) for m in TEACHER_OF]
    out += [Stage(f"eval:{m}", m) for m in TABLE_METHODS]
    out += [Stage(f"eval:{t}", t, robots_from=m) for t, m in TEACHER_WORLDS.items()]
    out += [Stage(f"sim2sim:{m}", m) for m in TABLE_METHODS]
    return [*out, Stage("report")]


def stage_robots(stage: Stage, p: ReproducePreset) -> int:
    """Robots of a training stage's run: fewer for the runs with a camera (the students, PIE)."""
    return p.camera_envs if stage.teacher or stage.method == "pie" else p.rl_envs


def train_cfg_for(stage: Stage, p: ReproducePreset, teacher_checkpoint: str = "") -> TrainCfg:
    """The config of a training stage's fresh run (students: from their teacher's checkpoint)."""
    if stage.teacher:
        cfg = student_train_cfg(stage.method, teacher_checkpoint)
    else:
        cfg = preset(p.train_preset)
        cfg.method = stage.method
        cfg.env.terrain.kind = "curriculum"
        if p.tiny:
            cfg.env.terrain.num_levels, cfg.env.terrain.num_cols = 2, 7
            cfg.env.nthread = 1
    cfg.env.num_envs = stage_robots(stage, p)
    if p.tiny:
        d = cfg.env.depth_camera
        d.width, d.height, d.history_length = 24, 16, 4
        cfg.num_steps_per_env = 8
        cfg.student.gradient_length = 8
    cfg.max_iterations = stage.iterations
    cfg.max_minutes = 0.0
    cfg.save_interval = min(cfg.save_interval, 50)
    return cfg
