"""Distillation of a teacher into the depth student: DAgger, a frozen teacher, round trips, bad teachers."""

from __future__ import annotations

import pytest
import torch

from vmts.cli import main
from vmts.envs.locomotion import LocomotionEnv
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.training.checkpoint import CheckpointError
from vmts.training.config import preset
from vmts.training.runner import Trainer, build_algorithm_for
from vmts.training.students import load_teacher, student_train_cfg


def _small(cfg):
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols = 2, 7
    cfg.env.nthread = 1
    return cfg


@pytest.fixture(scope="module")
def teachers(tmp_path_factory):
    """A TS and a VMTS teacher checkpoint, one smoke iteration each."""
    out = {}
    for method in ("ts_teacher", "vmts_teacher"):
        cfg = _small(preset("smoke"))
        cfg.method, cfg.max_iterations = method, 1
        cfg.env.depth_camera.latency_frames, cfg.env.depth_camera.width = 1, 8  # unused by a teacher
        t = Trainer(cfg, run_dir=tmp_path_factory.mktemp(method))
        out[method] = str(t.learn())
        t.close()
    return out


def _student_cfg(method: str, teacher: str):
    cfg = student_train_cfg(method, teacher)
    cfg.env.num_envs, cfg.env.nthread = 4, 1
    cfg.env.depth_camera.width, cfg.env.depth_camera.height = 24, 16
    cfg.max_iterations, cfg.num_steps_per_env, cfg.save_interval = 2, 8, 1
    cfg.student.gradient_length = 8
    cfg.max_minutes = 0.0
    return cfg


@pytest.fixture(scope="module")
def student_run(teachers, tmp_path_factory):
    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    t = Trainer(cfg, run_dir=tmp_path_factory.mktemp("student"))
    teacher_before = {k: v.clone() for k, v in t.alg.teacher.state_dict().items()}
    last = t.learn()
    teacher_after = t.alg.teacher.state_dict()
    t.close()
    return cfg, last, teacher_before, teacher_after


def test_teacher_stays_frozen_and_bit_identical(student_run):
    _, _, before, after = student_run
    for k, v in before.items():
        assert torch.equal(v, after[k]), k


def test_a_student_run_trains_for_the_robot(teachers):
    from vmts.sensors.depth_artifacts import D435I
    from vmts.sensors.depth_camera import DepthCameraCfg

    cfg = student_train_cfg("vmts_student", teachers["vmts_teacher"])
    assert cfg.env.depth_camera == DepthCameraCfg(enabled=True, artifacts=D435I)  # not the teacher's camera
    assert cfg.env.depth_camera.artifacts is not D435I  # a copy: flags never edit the module's set
    assert cfg.env.randomization.explicit_pd_prob == 0.5
    assert cfg.env.terrain.max_init_level == cfg.env.terrain.num_levels - 1 == 1
    assert not cfg.env.terrain.curriculum  # robots stay on the rows they were spread over
    assert cfg.env.terrain.init_levels == "random"  # each robot's row drawn at random, whatever its teacher's


def test_teacher_gets_no_gradient(teachers):
    cfg = _student_cfg("vmts_student_no_moe", teachers["ts_teacher"])
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(cfg.num_steps_per_env):
            actions = alg.act(obs)
            # DAgger: the env is driven by the student's sample, the teacher only labels the state
            assert torch.equal(actions, alg.transition.actions)
            assert not torch.allclose(actions, alg.transition.privileged_actions)
            obs, rewards, dones, extras = env.step(actions)
            torch.testing.assert_close(env.actions, torch.clamp(actions, -100, 100))
            alg.process_env_step(obs, rewards, dones, extras)
    losses = alg.update()
    assert {"behavior", "barlow_twins", "bt_on_diagonal", "bt_off_diagonal"} <= set(losses)
    assert all(p.grad is None for p in alg.teacher.parameters())
    assert any(p.grad is not None for p in alg.get_policy().parameters())
    env.close()


def _one_collection_step(cfg):
    """A student's first collection step (``alg.act``), then from the same recurrent state the student's
    and the teacher's mean actions: (env, alg, obs, actions, student mean, teacher mean)."""
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    obs = env.get_observations()
    hidden = alg.student.get_hidden_state()
    with torch.inference_mode():
        actions = alg.act(obs)
        alg.student.reset(hidden_state=hidden)  # the same recurrent state for the mean of the same step
        student, teacher = alg.student(obs), alg.teacher(obs)
    return env, alg, obs, actions, student, teacher


@pytest.mark.parametrize("noise", [True, False])
def test_the_student_acts_with_its_sample_or_its_mean(teachers, noise):
    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.student.rollout_noise = noise
    env, alg, _, actions, mean, teacher = _one_collection_step(cfg)
    torch.testing.assert_close(alg.transition.privileged_actions, teacher)  # labels: the mean
    if noise:  # DAgger of rsl_rl: a draw of the Gaussian, about std away from its mean
        std = alg.student.output_std.mean().item()
        assert 0.5 * std < (actions - mean).std().item() < 1.5 * std
    else:
        torch.testing.assert_close(actions, mean)
    env.close()


def test_the_teacher_drives_its_share_of_the_robots_and_labels_all(teachers):
    """DAgger's mixture: half of the 4 robots move by the teacher's mean, the others by the student's."""
    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.student.rollout_noise, cfg.student.teacher_rollout_fraction = False, 0.5
    env, alg, obs, actions, student, teacher = _one_collection_step(cfg)
    drives = alg.teacher_drives
    assert drives is not None and int(drives.sum()) == 2
    torch.testing.assert_close(actions[drives], teacher[drives])
    torch.testing.assert_close(actions[~drives], student[~drives])
    assert not torch.allclose(student[drives], teacher[drives])  # the two differ: the mix is seen
    torch.testing.assert_close(alg.transition.privileged_actions, teacher)  # every robot labelled
    with torch.inference_mode():
        alg.act(obs)
    assert torch.equal(alg.teacher_drives, drives)  # the same robots at every step
    env.close()


def test_a_student_run_collecting_with_its_mean_trains_and_logs(teachers, tmp_path):
    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.student.rollout_noise, cfg.max_iterations = False, 1
    t = Trainer(cfg, run_dir=tmp_path)
    t.learn()
    t.close()
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    header, last = rows[0].split(","), rows[-1].split(",")
    assert float(last[header.index("action_std")]) == 0.0  # no sampling noise in its rollouts


def test_student_checkpoint_rebuilds_the_same_student_without_the_teacher_file(student_run):
    cfg, last, _, _ = student_run
    train_cfg, data = load_train_cfg(last)
    assert train_cfg.method == "vmts_student" and "student_state_dict" in data
    env = LocomotionEnv(train_cfg.env)
    policy = load_policy(data, train_cfg, env)
    for k, v in data["student_state_dict"].items():
        torch.testing.assert_close(policy.actor.state_dict()[k], v)
    obs = env.get_observations()
    a = policy(obs)
    policy.reset(torch.ones(env.num_envs, dtype=torch.bool))
    torch.testing.assert_close(policy(obs), a)  # a reset state gives the same first action
    env.close()


def test_init_from_a_student_checkpoint_starts_from_its_student_and_teacher(student_run, tmp_path):
    """A student's fine-tune (``vmts train --init-from``) goes on from both of its networks, not fresh ones."""
    _, last, _, _ = student_run
    data = torch.load(last, map_location="cpu", weights_only=False)
    train_cfg, _ = load_train_cfg(last)
    train_cfg.init_from, train_cfg.max_iterations = str(last), 1
    t = Trainer(train_cfg, run_dir=tmp_path)
    saved = t.alg.save()
    for part in ("student_state_dict", "teacher_state_dict"):
        for k, v in data[part].items():
            torch.testing.assert_close(saved[part][k], v, msg=f"{part} {k}")
    assert t.iteration == 0
    t.close()


def test_a_student_checkpoint_refuses_another_depth_size(student_run):
    _, last, _, _ = student_run
    train_cfg, data = load_train_cfg(last)
    train_cfg.env.depth_camera.width = 32
    env = LocomotionEnv(train_cfg.env)
    with pytest.raises(CheckpointError, match=r"'depth' = \[rows:16, cols:24\], this env has \[rows:16, cols:32\]"):
        load_policy(data, train_cfg, env)
    env.close()


def test_wrong_teacher_kind_is_refused(teachers, capsys):
    argv = ["train", "--method", "ts_student", "--teacher", teachers["vmts_teacher"]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "'ts_student' distils a 'ts_teacher' teacher" in err and "'vmts_teacher'" in err


def test_teacher_of_another_encoding_size_is_refused(teachers, tmp_path, capsys):
    argv = ["train", "--method", "vmts_student", "--teacher", teachers["vmts_teacher"], "--teacher.encoding-dim", "16"]
    argv += ["--env.num-envs", "2", "--log-root", str(tmp_path), "--env.depth-camera.width", "24"]
    argv += ["--env.depth-camera.height", "16"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "teacher.encoding_dim = 32 in the teacher, 16 in the student" in err
    assert not any(tmp_path.iterdir())


def test_teacher_flag_is_only_for_students(teachers, capsys):
    assert main(["train", "--method", "blind", "--teacher", teachers["ts_teacher"]]) == 2
    assert "--teacher is for the student methods" in capsys.readouterr().err


def test_eval_with_a_blinded_camera(student_run, teachers):
    from vmts.evaluation.evaluate import EvalCfg, _FarDepth, evaluate

    _, last, _, _ = student_run
    seen = []
    blind = _FarDepth(lambda obs: seen.append(obs["depth"]) or torch.zeros(obs.batch_size[0], 6))
    blind.policy.reset = lambda dones: None
    train_cfg, _ = load_train_cfg(last)
    env = LocomotionEnv(train_cfg.env)
    blind(env.get_observations())
    assert torch.all(seen[0] == 0.5)  # the far clip, normalized
    env.close()
    out = evaluate(EvalCfg(checkpoint=str(last), num_envs=2, duration_s=0.2, depth="far", zero_action_baseline=False))
    assert out["settings"]["depth"] == "far"
    out = evaluate(EvalCfg(checkpoint=str(last), num_envs=2, duration_s=0.2, depth="flat", zero_action_baseline=False))
    assert out["settings"]["depth"] == "flat" and out["policy"]["survival_time_s"] > 0
    with pytest.raises(ValueError, match="--depth 'far' is for methods with a camera"):
        evaluate(EvalCfg(checkpoint=teachers["ts_teacher"], num_envs=2, duration_s=0.2, depth="far"))


def test_the_height_map_loss_is_the_decoders_mse_on_the_stored_map(teachers):
    """One stored step, one window: the logged term is MSE(decoder(GRU output), m_t) of the step, by hand."""
    import copy

    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.num_steps_per_env, cfg.student.gradient_length, cfg.student.height_map_coef = 1, 1, 1.0
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    assert alg.student.height_map_decoder is not None
    obs = env.get_observations()
    with torch.inference_mode():
        alg.act(obs)
        obs_next, rewards, dones, extras = env.step(alg.transition.actions)
        alg.process_env_step(obs_next, rewards, dones, extras)
    before, h0 = copy.deepcopy(alg.student), alg.last_hidden_states[0]
    stored = alg.storage.observations[0]
    losses = alg.update()
    before.reset(hidden_state=h0)
    with torch.no_grad():
        before(stored)
        decoded = before.decode_height_map()
    target = stored["height_map"]
    assert decoded.shape == target.shape == (4, 121)
    by_hand = ((decoded - target) ** 2).mean().item()
    assert losses["height_map"] == pytest.approx(by_hand, rel=1e-5)
    env.close()


def test_a_student_with_a_height_map_decoder_trains_logs_and_exports_without_it(teachers, tmp_path, capsys):
    from vmts.deploy.export import ExportCfg, export_policy

    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.student.height_map_coef, cfg.max_iterations = 0.5, 1
    t = Trainer(cfg, run_dir=tmp_path)
    last = t.learn()
    t.close()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "loss/height_map" in header
    assert " height map " in capsys.readouterr().out  # the iteration's line shows the term
    data = torch.load(last, map_location="cpu", weights_only=False)
    assert any(k.startswith("height_map_decoder.") for k in data["student_state_dict"])
    files = export_policy(ExportCfg(checkpoint=str(last), output=str(tmp_path / "export")))
    onnx = pytest.importorskip("onnx")
    graph = onnx.load(str(files["onnx"])).graph  # the deployed network: no decoder, no height-map output
    assert [o.name for o in graph.output] == ["actions", "h_out"]
    assert not any("height_map_decoder" in init.name for init in graph.initializer)


def test_a_height_map_coefficient_needs_the_decoder(teachers):
    from vmts.algorithms.distillation import BarlowTwinsDistillation
    from vmts.errors import ConfigError

    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)  # height_map_coef 0: no decoder
    assert alg.student.height_map_decoder is None
    with pytest.raises(ConfigError, match="height_map_coef 0.5 needs a student with a height-map decoder"):
        BarlowTwinsDistillation(alg.student, alg.teacher, alg.storage, gradient_length=8, height_map_coef=0.5)
    env.close()


def test_the_terrain_weighted_loss_by_hand():
    """Two robots, plane (weight 1) and stairs (weight 3): (1 x 0.5 + 3 x 1.0) / 4 = 0.875."""
    from vmts.algorithms.distillation import terrain_weighted_mse

    actions = torch.tensor([[1.0, 0.0], [2.0, -2.0]])
    labels = torch.tensor([[0.0, 0.0], [1.0, -1.0]])  # per-robot MSE: (1 + 0) / 2 = 0.5, (1 + 1) / 2 = 1.0
    category = torch.tensor([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    weights = torch.tensor([1.0, 1.0, 1.0, 3.0])
    assert terrain_weighted_mse(actions, labels, category, weights).item() == pytest.approx((0.5 + 3 * 1.0) / 4)
    equal = terrain_weighted_mse(actions, labels, category, torch.full((4,), 2.5))
    assert equal.item() == pytest.approx(torch.nn.functional.mse_loss(actions, labels).item())  # the plain MSE
    assert terrain_weighted_mse(actions, labels, category, torch.tensor([0.0, 1.0, 1.0, 0.0])).item() == 0.0


def _one_update(cfg):
    """A student's one-step rollout and update from a fixed seed: (its parameters after, the losses, the
    stored robots' terrain categories)."""
    env = LocomotionEnv(cfg.env)
    torch.manual_seed(0)
    alg = build_algorithm_for(env, cfg)
    load_teacher(alg, env, cfg)
    obs = env.get_observations()
    torch.manual_seed(1)
    with torch.inference_mode():
        alg.act(obs)
        obs_next, rewards, dones, extras = env.step(alg.transition.actions)
        alg.process_env_step(obs_next, rewards, dones, extras)
    categories = alg.storage.observations[0]["terrain_type"].argmax(-1).tolist()
    losses = alg.update()
    env.close()
    return torch.cat([p.detach().flatten() for p in alg.student.parameters()]), losses, categories


def test_terrain_loss_weights_lean_the_update_and_leave_the_logged_loss(teachers):
    """Equal weights are the plain loss (normalised); weighing a present category 0 changes the update,
    and the logged behaviour loss stays the unweighted MSE. A TS student reads the categories too."""
    from vmts.training.methods import get_method

    assert "terrain_type" in get_method("ts_student").observed_groups  # its TS teacher does not read them
    names = ("plane", "slope", "rough", "stairs")
    cfg = _student_cfg("vmts_student_no_bt", teachers["vmts_teacher"])
    cfg.num_steps_per_env, cfg.student.gradient_length = 1, 1
    plain, plain_losses, categories = _one_update(cfg)
    cfg.student.terrain_loss_weights = dict.fromkeys(names, 4.0)
    equal, _, _ = _one_update(cfg)
    torch.testing.assert_close(equal, plain)
    assert len(set(categories)) > 1  # the 4 robots stand on more than one category
    cfg.student.terrain_loss_weights = {names[categories[0]]: 0.0}
    leaned, leaned_losses, _ = _one_update(cfg)
    assert not torch.allclose(leaned, plain)
    assert leaned_losses["behavior"] == pytest.approx(plain_losses["behavior"], rel=1e-6)  # logged: unweighted


@pytest.mark.parametrize(
    ("weights", "match"),
    [
        ({"stair": 2.0}, r"names \['stair'\], not terrain categories of env.terrain_categories='paper'"),
        ({"stairs": -1.0}, r"terrain_loss_weights\['stairs'\] must be >= 0, got -1.0"),
        ({n: 0.0 for n in ("plane", "slope", "rough", "stairs")}, "weigh every terrain category 0"),
    ],
)
def test_bad_terrain_loss_weights_are_refused(weights, match):
    from vmts.errors import ConfigError
    from vmts.training.config import validate_train_cfg

    cfg = preset("smoke")
    cfg.student.terrain_loss_weights = weights
    with pytest.raises(ConfigError, match=match):
        validate_train_cfg(cfg)


def test_the_cosine_learning_rate_by_hand():
    from vmts.training.lr_schedule import scheduled_learning_rate

    def cosine(it: int) -> float:
        return scheduled_learning_rate("cosine", 1e-3, 1e-4, it, 1000)

    assert cosine(0) == pytest.approx(1e-3)
    assert cosine(500) == pytest.approx(5.5e-4)  # the mean of the two at half the horizon
    assert cosine(250) == pytest.approx(1e-4 + 9e-4 * (1 + 2**-0.5) / 2)  # cos(pi / 4) = 1 / sqrt(2)
    assert cosine(1000) == cosine(5000) == pytest.approx(1e-4)  # held after the horizon
    assert scheduled_learning_rate("constant", 1e-3, 1e-4, 700, 1000) == 1e-3
    with pytest.raises(ValueError, match="unknown learning-rate schedule 'step'; expected one of"):
        scheduled_learning_rate("step", 1e-3, 1e-4, 0, 1000)


def test_a_student_run_follows_its_cosine_schedule_and_resumes_on_it(teachers, tmp_path):
    cfg = _student_cfg("vmts_student", teachers["vmts_teacher"])
    cfg.student.lr_schedule, cfg.student.lr_decay_iterations = "cosine", 2
    cfg.max_iterations = 2
    t = Trainer(cfg, run_dir=tmp_path / "run")
    t.learn()
    t.close()
    cfg.max_iterations, cfg.resume = 3, str(tmp_path / "run" / "model_2.pt")
    t = Trainer(cfg, run_dir=tmp_path / "run")
    t.learn()
    assert [g["lr"] for g in t.alg.optimizer.param_groups] == pytest.approx([1e-4])
    t.close()
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    column = rows[0].split(",").index("learning_rate")
    rates = [float(r.split(",")[column]) for r in rows[1:]]
    assert rates == pytest.approx([1e-3, 5.5e-4, 1e-4])  # iterations 0, 1 (half the horizon), 2 (resumed)
