"""A teacher in ``vmts sim2sim``: its privileged inputs from the course scene, by hand and against the env."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
import torch

from vmts.cli import main
from vmts.deploy.courses import load_course
from vmts.deploy.metadata import MetadataError, read_policy_metadata
from vmts.deploy.privileged import (
    HeldMap,
    PrivilegedSpec,
    contact_friction,
    course_terrain_type,
    height_map,
    privileged_inputs,
)
from vmts.deploy.runner import PolicyRunner, RobotState
from vmts.deploy.sim2sim import build_model
from vmts.sensors.height_map import HeightMapCfg, grid_points


def _spec(grid: list[list[float]]) -> PrivilegedSpec:
    return PrivilegedSpec(
        lin_vel_scale=2.0,
        contact_threshold_n=5.0,
        grid_b=np.asarray(grid, dtype=float),
        offset_m=0.5,
        clip_m=1.0,
        scale=5.0,
        categories=("plane", "slope", "rough", "stairs"),
        type_category={"plane": "plane", "slope_up": "slope", "stairs_up": "stairs", "stairs_down": "stairs"},
    )


def test_the_terrain_type_is_the_nearest_obstacles():
    step = load_course("step_15cm")  # step up at 2.0 m, platform to 3.5 m, step down there
    assert course_terrain_type(step, 0.0) == "stairs_up"
    assert course_terrain_type(step, 2.0) == "stairs_up"
    assert course_terrain_type(step, 2.6) == "stairs_up"  # 0.6 m past the riser, 0.9 m before the drop
    assert course_terrain_type(step, 3.0) == "stairs_down"
    assert course_terrain_type(load_course("ramp_20deg"), 0.0) == "slope_up"
    assert course_terrain_type(load_course("flat"), 1.0) == "plane"


def test_height_map_at_a_step_by_hand():
    spec, step = _spec([[-0.1, 0.0], [0.0, 0.0], [0.1, 0.0]]), load_course("step_15cm")
    base = np.array([1.95, 0.0, 0.7])
    # x = 1.85, 1.95 on the ground (h = 0): (0.7 - 0.5 - 0) * 5 = 1.0; x = 2.05 on the step: (0.2 - 0.15) * 5
    np.testing.assert_allclose(height_map(spec, step, base, 0.0), [1.0, 1.0, 0.25], atol=1e-6)
    # turned 90 deg the grid runs across the course, all at x = 1.95
    np.testing.assert_allclose(height_map(spec, step, base, math.pi / 2), [1.0, 1.0, 1.0], atol=1e-6)
    # 0.3 m over the step, flat: the height under the base everywhere, (0.7 - 0.5 - 0.15) * 5 = 0.25
    on_step = np.array([2.3, 0.0, 0.7])
    np.testing.assert_allclose(height_map(spec, step, on_step, 0.0, flat=True), [0.25] * 3, atol=1e-6)
    high = np.array([1.0, 0.0, 2.0])  # clipped at +clip: (2.0 - 0.5) -> 1.0 m -> 5.0
    np.testing.assert_allclose(height_map(spec, step, high, 0.0), [5.0] * 3, atol=1e-6)


def test_the_exported_teacher_names_the_envs_grid_and_categories(policy_exports):
    _, folder = policy_exports["vmts_teacher"]
    meta = read_policy_metadata(folder)
    assert dict(meta.privileged_terms) == {
        "base_lin_vel": 3,
        "physics_params": 8,
        "foot_contact": 2,
        "height_map": 121,
        "terrain_type": 4,
    }
    spec = PrivilegedSpec.of_policy(meta)
    np.testing.assert_allclose(spec.grid_b, grid_points(HeightMapCfg())[:, :2].numpy(), atol=1e-6)
    assert spec.categories == ("plane", "slope", "rough", "stairs") and spec.type_category["obstacles"] == "stairs"
    _, student = policy_exports["vmts_student"]
    assert "privileged" not in json.loads((student / "policy.json").read_text())
    broken = json.loads((folder / "policy.json").read_text())
    del broken["privileged"]["height_map"]
    (folder.parent / "broken").mkdir(exist_ok=True)
    (folder.parent / "broken" / "policy.json").write_text(json.dumps(broken))
    with pytest.raises(MetadataError, match="privileged: KeyError 'height_map'"):
        PrivilegedSpec.of_policy(read_policy_metadata(folder.parent / "broken"))


def test_privileged_inputs_of_a_course_state_by_hand(policy_exports):
    _, folder = policy_exports["vmts_teacher"]
    meta = read_policy_metadata(folder)
    spec, course = PrivilegedSpec.of_policy(meta), load_course("step_15cm")
    model = build_model(course, meta, "servo")
    data = mujoco.MjData(model)
    yaw = math.pi / 2
    data.qpos[0:7] = [1.0, 0.0, 0.6, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    data.qvel[0:3] = [1.0, 0.0, 0.0]  # world +x is the base's -y when it faces +y
    got = privileged_inputs(spec, course, data, np.array([0.0, 30.0]), contact_friction(model))
    np.testing.assert_allclose(got["base_lin_vel"], [0.0, -2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(got["physics_params"], [0, 0, 0, 0, 1.0, 1, 1, 0])
    np.testing.assert_array_equal(got["foot_contact"], [0.0, 1.0])
    np.testing.assert_array_equal(got["terrain_type"], [0, 0, 0, 1])  # stairs: the step up ahead
    # facing +y, the grid's x rows lie across the course: every row on the ground at x in [0.5, 1.5]
    np.testing.assert_allclose(got["height_map"], (0.6 - 0.5) * 5.0, atol=1e-6)


def test_privileged_inputs_match_the_training_envs_on_flat_ground(policy_exports):
    """The same base state gives the teacher the env's base velocity, nominal physics, map and type."""
    from vmts.envs.locomotion import LocomotionEnv
    from vmts.evaluation.policy import load_train_cfg

    ckpt, folder = policy_exports["vmts_teacher"]
    train_cfg, _ = load_train_cfg(ckpt)
    c = train_cfg.env
    c.num_envs, c.nthread, c.noise.enabled, c.randomization.enabled = 1, 1, False, False
    c.terrain.kind = "flat"
    env = LocomotionEnv(c)
    try:
        for _ in range(5):
            obs, *_ = env.step(torch.zeros(1, 6))
        meta = read_policy_metadata(folder)
        spec, course = PrivilegedSpec.of_policy(meta), load_course("flat")
        model = build_model(course, meta, "servo")
        data = mujoco.MjData(model)
        data.qpos[0:7], data.qvel[0:3] = env.qpos[0, :7].numpy(), env.qvel[0, :3].numpy()
        force = np.where(env.feet.contact[0].numpy(), 50.0, 0.0)
        got = privileged_inputs(spec, course, data, force, contact_friction(model))
        np.testing.assert_allclose(
            np.concatenate([got[t] for t in ("base_lin_vel", "physics_params", "foot_contact")]),
            obs["privileged"][0].numpy(),
            atol=1e-5,
        )
        np.testing.assert_allclose(got["height_map"], obs["height_map"][0].numpy(), atol=1e-5)
        np.testing.assert_array_equal(got["terrain_type"], obs["terrain_type"][0].numpy())
    finally:
        env.close()


def test_a_teacher_runs_in_a_simulation_only_and_needs_every_privileged_term(policy_exports):
    _, folder = policy_exports["vmts_teacher"]
    runner = PolicyRunner(folder, simulated=True)
    z = np.zeros(6)
    state = RobotState(np.asarray(runner.meta.default_joint_pos_rad), z, np.array([1.0, 0, 0, 0]), z[:3], z[:3])
    terms = {t: np.zeros(k) for t, k in runner.meta.privileged_terms}
    assert runner.step(state, privileged=terms).shape == (6,)
    with pytest.raises(ValueError, match="privileged input 'height_map' missing"):
        runner.step(state, privileged={t: v for t, v in terms.items() if t != "height_map"})
    with pytest.raises(ValueError, match="'foot_contact' must be 2 finite numbers"):
        runner.step(state, privileged=terms | {"foot_contact": np.zeros(3)})


def test_sim2sim_walks_a_teacher_and_ablates_its_map(policy_exports, tmp_path, capsys):
    _, folder = policy_exports["vmts_teacher"]
    args = ["sim2sim", "--policy", str(folder), "--course", "step_10cm", "--duration-s", "1.0", "--no-video"]
    for flat in ("course", "flat"):
        assert main([*args, "--teacher-map", flat, "--output", str(tmp_path / flat)]) == 0
        out = json.loads((tmp_path / flat / "step_10cm_servo.json").read_text())
        assert out["method"] == "vmts_teacher" and out["teacher_map"] == flat and out["time_s"] <= 1.0
    _, blind = policy_exports["blind"]
    capsys.readouterr()
    bad = ["sim2sim", "--policy", str(blind), "--teacher-map", "flat", "--no-video", "--output", str(tmp_path / "b")]
    assert main(bad) == 2
    assert "neither the policy" in capsys.readouterr().err
    assert main([*args, "--teacher-map", "blurry", "--output", str(tmp_path / "c")]) == 2
    assert "expected one of ['course', 'flat']" in capsys.readouterr().err


def test_a_shadow_of_the_policy_itself_has_no_gap_and_a_teacher_one(policy_exports, tmp_path):
    _, teacher = policy_exports["vmts_teacher"]
    _, blind = policy_exports["blind"]
    args = ["sim2sim", "--course", "step_10cm", "--duration-s", "0.5", "--no-video"]
    for policy, shadow, name in ((teacher, teacher, "self"), (blind, teacher, "teacher")):
        out = tmp_path / name
        assert main([*args, "--policy", str(policy), "--shadow", str(shadow), "--output", str(out)]) == 0
        run = json.loads((out / "step_10cm_servo.json").read_text())
        gaps = np.array(run["shadow_gap"])
        assert gaps.shape == (25, 2) and run["shadow"]["policy"] == str(shadow)
        if name == "self":  # the same policy on the same states with the same last action
            assert gaps[:, 1].max() == 0.0
        else:
            assert gaps[:, 1].min() > 0.0
            assert run["shadow"]["gap"] == pytest.approx(gaps[:, 1].mean(), abs=1e-5)
    _, student = policy_exports["vmts_student"]
    bad = [*args, "--policy", str(blind), "--shadow", str(student), "--output", str(tmp_path / "bad")]
    assert main(bad) == 2


def test_a_teacher_shadow_feels_the_feet_of_the_policys_robot(policy_exports, tmp_path, monkeypatch):
    import vmts.deploy.sim2sim as s2s

    forces = []
    real = s2s.privileged_inputs

    def spy(spec, course, data, foot_force_n, *args):
        forces.append(np.array(foot_force_n))
        return real(spec, course, data, foot_force_n, *args)

    monkeypatch.setattr(s2s, "privileged_inputs", spy)
    _, teacher = policy_exports["vmts_teacher"]
    _, blind = policy_exports["blind"]
    args = ["sim2sim", "--policy", str(blind), "--shadow", str(teacher), "--course", "flat", "--duration-s", "0.5"]
    assert main([*args, "--no-video", "--output", str(tmp_path)]) == 0
    assert len(forces) == 25 and np.stack(forces).max() > 20.0  # the robot stands on its feet


def test_a_held_map_ages_as_a_students_depth_frames():
    maps = [np.full(2, float(k)) for k in range(12)]  # the map of step k reads k
    fresh = HeldMap(1, 0)
    assert [fresh.update(k, m)[0] for k, m in enumerate(maps)] == list(range(12))
    camera = HeldMap(5, 1)  # a new map every 5 steps, a period old: step 0's until 9, step 5's from 10
    assert [camera.update(k, m)[0] for k, m in enumerate(maps)] == [0] * 10 + [5, 5]
    now = HeldMap(5, 0)
    assert [now.update(k, m)[0] for k, m in enumerate(maps)] == [0] * 5 + [5] * 5 + [10] * 2


def test_sim2sim_ages_a_teachers_map_and_refuses_a_bad_timing(policy_exports, tmp_path, capsys):
    _, folder = policy_exports["vmts_teacher"]
    args = ["sim2sim", "--policy", str(folder), "--course", "flat", "--duration-s", "0.2", "--no-video"]
    assert main([*args, "--teacher-map-timing", "5", "1", "--output", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "flat_servo.json").read_text())["teacher_map_timing"] == [5, 1]
    capsys.readouterr()
    assert main([*args, "--teacher-map-timing", "0", "1", "--output", str(tmp_path)]) == 2
    assert "expected a period >= 1" in capsys.readouterr().err


def test_sim2sim_tells_a_teacher_another_friction_and_refuses_a_bad_one(policy_exports, tmp_path, monkeypatch, capsys):
    import vmts.deploy.sim2sim as s2s

    told = []
    real = s2s.privileged_inputs

    def spy(spec, course, data, foot_force_n, friction, *args):
        got = real(spec, course, data, foot_force_n, friction, *args)
        told.append(float(got["physics_params"][4]))  # the friction term of the teacher's input
        return got

    monkeypatch.setattr(s2s, "privileged_inputs", spy)
    _, folder = policy_exports["vmts_teacher"]
    args = ["sim2sim", "--policy", str(folder), "--course", "flat", "--duration-s", "0.2", "--no-video"]
    assert main([*args, "--output", str(tmp_path / "scene")]) == 0
    assert json.loads((tmp_path / "scene" / "flat_servo.json").read_text())["teacher_friction"] == told[0] == 1.0
    told.clear()
    assert main([*args, "--teacher-friction", "0.3", "--output", str(tmp_path / "told")]) == 0
    assert told == pytest.approx([0.3] * 10)
    assert json.loads((tmp_path / "told" / "flat_servo.json").read_text())["teacher_friction"] == 0.3
    capsys.readouterr()
    assert main([*args, "--teacher-friction", "-0.5", "--output", str(tmp_path / "bad")]) == 2
    assert "--teacher-friction -0.5: expected a friction coefficient" in capsys.readouterr().err
    _, blind = policy_exports["blind"]
    assert main(["sim2sim", "--policy", str(blind), "--teacher-friction", "0.3", "--output", str(tmp_path / "b")]) == 2
    assert "is a teacher" in capsys.readouterr().err
