"""``vmts sim2sim``: courses, the plain MuJoCo scene, its camera and the command end to end."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from vmts.cli import main
from vmts.deploy.courses import SHIPPED, CourseError, load_course, parse_course
from vmts.deploy.metadata import read_policy_metadata
from vmts.deploy.sim2sim import HOLD_S, CameraMount, DepthSource, build_model, held_crossings
from vmts.robots.p1 import P1


def _course(**kw) -> dict:
    return {"command": [0.4, 0.0], "duration_s": 20.0, "segments": [{"kind": "flat", "length_m": 2.0}]} | kw


def test_every_shipped_course_loads_with_its_obstacles():
    counts = {"flat": 0, "step_10cm": 2, "step_15cm": 2, "ramp_20deg": 2, "ramp_30deg": 2, "stairs": 2}
    for name in SHIPPED:
        assert len(load_course(name).obstacles) == counts[name]


def test_ground_profile_hand_values():
    segs = [
        {"kind": "flat", "length_m": 1.0},
        {"kind": "step", "rise_m": 0.15},
        {"kind": "flat", "length_m": 1.0},
        {"kind": "ramp", "angle_deg": 30.0, "length_m": 1.0},
        {"kind": "stairs", "count": 2, "rise_m": -0.1, "tread_m": 0.5},
    ]
    c = parse_course(_course(segments=segs))
    rise = math.tan(math.radians(30.0))
    # before the start, on the platform, half way up the ramp, on the first tread down, past the end
    x = np.array([-0.5, 1.5, 2.5, 3.2, 10.0])
    np.testing.assert_allclose(c.ground_height(x), [0.0, 0.15, 0.15 + rise / 2, 0.15 + rise - 0.1, 0.15 + rise - 0.2])
    assert [o.label for o in c.obstacles] == ["step up 15 cm", "ramp up 30 deg", "stairs down 2 x 10 cm"]
    assert (c.obstacles[1].start_m, c.obstacles[1].end_m) == (2.0, 3.0)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (_course(slope=3), r"unknown key\(s\) \['slope'\]"),
        (_course(segments=[{"kind": "step", "height_m": 0.1}]), r"\['height_m'\] / missing \['rise_m'\]"),
        (_course(segments=[{"kind": "hill"}]), "kind must be one of"),
        (_course(segments=[{"kind": "step", "rise_m": 0.8}]), r"rise_m must be a number in \[-0.5, 0.5\]"),
        (_course(segments=[{"kind": "ramp", "angle_deg": 60, "length_m": 1}]), "angle_deg must be"),
        (
            _course(duration_s=5.0, segments=[{"kind": "flat", "length_m": 4.0}, {"kind": "step", "rise_m": 0.1}]),
            r"starts at 4.0 m, beyond the 2.0 m that the command",
        ),
        (_course(command=[0.4]), r"command must be \[v_x, v_y\]"),
    ],
)
def test_bad_courses_are_refused_in_one_line(raw, match):
    with pytest.raises(CourseError, match=match) as err:
        parse_course(raw)
    assert "\n" not in str(err.value)


def test_unknown_course_name_lists_the_shipped_ones(tmp_path):
    with pytest.raises(CourseError, match="nor a shipped course"):
        load_course("moon")
    bad = tmp_path / "c.toml"
    bad.write_text("segments = [")
    with pytest.raises(CourseError, match="not TOML"):
        load_course(bad)


@pytest.mark.parametrize("source", ["raycast", "renderer"])
def test_the_scene_camera_sees_flat_ground_at_its_analytic_depth(policy_exports, source):
    _, folder = policy_exports["vmts_student"]
    meta = read_policy_metadata(folder)
    model = build_model(load_course("flat"), meta, "servo")
    data = mujoco.MjData(model)
    h = P1.zero_pose_base_height_m
    data.qpos[2] = h
    mujoco.mj_forward(model, data)
    try:
        frame = DepthSource(model, CameraMount.of_policy(meta), source).frame(data)
    except ValueError as exc:  # no OpenGL on this machine: the raycast case still runs
        pytest.skip(str(exc))
    d = meta.depth
    p = d.mount_pitch_rad
    cam_z = h + d.mount_pos_m[2]
    k = d.intrinsics
    v, u = np.meshgrid(np.arange(k.height), np.arange(k.width), indexing="ij")
    ray = np.stack([np.ones_like(u, float), -(u - k.cx) / k.fx, -(v - k.cy) / k.fy], -1)  # camera frame
    down = ray[..., 0] * math.sin(p) - ray[..., 2] * math.cos(p)  # -world z of the pitched ray (unnormalized)
    expected = np.where(down > 0, cam_z / np.maximum(down, 1e-9), np.inf)  # z-depth: x of the ray scaled
    seen = expected < 1.5
    assert seen.sum() > 0.3 * seen.size
    np.testing.assert_allclose(frame[seen], expected[seen], atol=1e-3)


def test_pd_actuator_is_a_torque_motor_at_1khz(policy_exports):
    _, folder = policy_exports["blind"]
    meta = read_policy_metadata(folder)
    m = build_model(load_course("flat"), meta, "pd_1khz")
    assert m.opt.timestep == 0.001 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    d = mujoco.MjData(m)
    d.ctrl[:] = 500.0
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.actuator_force, meta.effort_limit_n_m)  # clipped at the effort limit
    servo = build_model(load_course("flat"), meta, "servo")
    assert servo.opt.timestep == meta.raw["sim_dt_s"] and servo.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE


@pytest.mark.parametrize("actuator", ["servo", "pd_1khz"])
def test_sim2sim_command_walks_a_course_and_writes_its_json(policy_exports, tmp_path, actuator, capsys):
    _, folder = policy_exports["blind"]
    args = ["sim2sim", "--policy", str(folder), "--course", "step_10cm", "--actuator", actuator]
    assert main([*args, "--duration-s", "1.0", "--no-video", "--output", str(tmp_path)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith("step_10cm") and actuator in line
    out = json.loads((tmp_path / f"step_10cm_{actuator}.json").read_text())
    assert out["actuator"] == actuator and len(out["obstacles"]) == 2 and out["time_s"] <= 1.0
    assert set(out) >= {"distance_m", "fell", "fall_cause", "lin_vel_error_m_s", "foot_clearance_m", "crossed"}
    assert len(out["swing_apexes"]) == out["swings"] and "foot_clearance_before_obstacles_m" in out


def test_a_blank_depth_window_feeds_frames_without_a_single_return(policy_exports, tmp_path, capsys):
    _, folder = policy_exports["vmts_student"]
    args = ["sim2sim", "--policy", str(folder), "--course", "flat", "--depth", "raycast", "--no-video"]
    assert main([*args, "--duration-s", "0.6", "--blank-depth-s", "0", "0.6", "--output", str(tmp_path)]) == 0
    out = json.loads((tmp_path / "flat_servo.json").read_text())
    frame_s = 0.02 * 5  # a new frame every 5 policy steps of 20 ms (the export's timing)
    assert out["blank_depth_s"] == [0.0, 0.6] and out["blank_depth_frames"] == round(0.6 / frame_s)
    with np.load(tmp_path / out["depth_strip"]) as strip:
        assert len(strip["base_x_m"]) == len(strip["column_m"]) == out["blank_depth_frames"]  # one per frame sent
        assert strip["column_m"].shape[1] == 16 and not strip["column_m"].any()  # each blank: not a single return
    _, blind = policy_exports["blind"]
    assert main(["sim2sim", "--policy", str(blind), "--blank-depth-s", "0", "1", "--output", str(tmp_path)]) == 2
    assert "sees no depth" in capsys.readouterr().err
    assert main([*args, "--blank-depth-s", "1", "0.5", "--output", str(tmp_path)]) == 2
    assert "expected a window 0 <= start <= end" in capsys.readouterr().err


def test_invalid_pixels_reach_the_policy_as_zeros(policy_exports, tmp_path, monkeypatch, capsys):
    from vmts.deploy.runner import PolicyRunner

    seen = []
    step = PolicyRunner.step

    def spy(self, state, frame=None, privileged=None):
        if frame is not None:
            seen.append(frame.copy())
        return step(self, state, frame, privileged)

    monkeypatch.setattr(PolicyRunner, "step", spy)
    _, folder = policy_exports["vmts_student"]
    args = ["sim2sim", "--policy", str(folder), "--course", "flat", "--depth", "raycast", "--no-video"]
    assert main([*args, "--duration-s", "0.4", "--invalid-pixel-prob", "0.3", "--output", str(tmp_path)]) == 0
    frames = np.stack(seen)
    assert 0.27 < (frames == 0).mean() < 0.33  # the floor fills the view: every zero is an invalid pixel
    assert not np.array_equal(frames[0] == 0, frames[-1] == 0)  # drawn anew per frame
    assert json.loads((tmp_path / "flat_servo.json").read_text())["invalid_pixel_prob"] == 0.3
    assert main([*args, "--invalid-pixel-prob", "1.5", "--output", str(tmp_path)]) == 2
    assert "expected a probability in [0, 1]" in capsys.readouterr().err


def test_swing_clearance_splits_the_swings_before_obstacles_from_those_on_flat_ground():
    from vmts.deploy.courses import Obstacle
    from vmts.deploy.sim2sim import swing_clearance

    step = Obstacle(0, "step", "step up 15 cm", 3.0, 3.0)
    ramp = Obstacle(1, "ramp", "ramp up 20 deg", 6.0, 7.0)
    apexes = [(0.5, 0.04), (1.5, 0.06), (2.5, 0.10), (2.9, 0.12), (3.5, 0.08), (5.5, 0.09), (9.0, 0.05)]
    got = swing_clearance(apexes, [step, ramp])
    # before: 2.5 and 2.9 (in [2.4, 3.0)) and 5.5 (in [5.4, 6.0)); away (>= 1 m from [3, 3] and [6, 7]):
    # 0.5, 1.5 (< 2.0) and 9.0 (> 8.0); 3.5 is neither
    assert got["swings_before_obstacles"] == 3 and got["foot_clearance_before_obstacles_m"] == pytest.approx(
        0.31 / 3, abs=1e-4
    )
    assert got["swings_away"] == 3 and got["foot_clearance_away_m"] == pytest.approx(0.05)
    none = swing_clearance([], [step])
    assert none["foot_clearance_before_obstacles_m"] is None and none["swings_away"] == 0


def test_sim2sim_bad_options_are_one_line(policy_exports, capsys):
    _, folder = policy_exports["blind"]
    assert main(["sim2sim", "--policy", str(folder), "--actuator", "hydraulic"]) == 2
    assert "--actuator 'hydraulic'" in capsys.readouterr().err
    assert main(["sim2sim", "--policy", str(folder), "--course", "moon"]) == 2
    assert "nor a shipped course" in capsys.readouterr().err


def test_an_obstacle_passed_just_before_a_fall_is_not_crossed():
    # step up passed at 5.0 s, step down at 8.0 s
    passed = {0: 5.0, 1: 8.0}
    assert HOLD_S == 1.0
    assert held_crossings(passed, None) == {0, 1}  # no fall: both crossed
    assert held_crossings(passed, 8.5) == {0}  # fell 0.5 s after passing the step down
    assert held_crossings(passed, 6.0) == {0}  # 1.0 s after the step up, exactly the hold: crossed
    assert held_crossings(passed, 5.9) == set()  # tumbled over the step up
    assert held_crossings({}, 3.0) == set()
