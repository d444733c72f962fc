"""The depth student model: shapes, recurrent state, gradients, initialization from the teacher."""

import pytest
import torch
from tensordict import TensorDict

from vmts.algorithms.barlow_twins import barlow_twins_loss
from vmts.policies.held_frames import encode_held_frames
from vmts.policies.student import DepthEncoder, DepthStudent
from vmts.policies.teachers import TSTeacher

B, L, D = 6, 5, 29
GAUSS = {"class_name": "GaussianDistribution", "init_std": 1.0}


def _obs(seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "policy": torch.randn(B, D, generator=g),
            "proprio_history": torch.randn(B, L, D, generator=g),
            "depth": torch.rand(B, 1, 40, 64, generator=g) - 0.5,
            "privileged": torch.randn(B, 13, generator=g),
            "height_map": torch.randn(B, 121, generator=g),
        },
        batch_size=[B],
    )


def _student(obs: TensorDict) -> DepthStudent:
    groups = {"student": ["policy", "proprio_history", "depth"]}
    return DepthStudent(obs, groups, "student", 6, hidden_dims=(64, 64), distribution_cfg=GAUSS)


def test_output_and_encoding_shapes():
    obs = _obs()
    s = _student(obs)
    assert s(obs).shape == (B, 6)
    assert s.last_encoding.shape == (B, 32)
    assert s.get_hidden_state().shape == (1, B, 128)
    assert DepthEncoder(40, 64)(obs["depth"]).shape == (B, 32)


def test_gru_state_is_reset_for_done_envs_only():
    obs = _obs()
    s = _student(obs)
    s(obs)
    s(_obs(1))
    before = s.get_hidden_state().clone()
    assert before.abs().sum(dim=-1).min() > 0
    s.reset(torch.tensor([1, 0, 0, 1, 0, 0]))
    after = s.get_hidden_state()
    assert after[0, [0, 3]].abs().sum() == 0
    torch.testing.assert_close(after[0, [1, 2, 4, 5]], before[0, [1, 2, 4, 5]])


def test_hidden_state_carries_memory():
    s = _student(_obs())
    first = s(_obs(0)).detach()
    second = s(_obs(0)).detach()  # the same observation, a different hidden state
    assert not torch.allclose(first, second)
    s.reset()
    torch.testing.assert_close(s(_obs(0)).detach(), first)


def test_gradient_reaches_cnn_history_gru_and_head():
    obs = _obs()
    s = _student(obs)
    a = s(obs)
    loss = torch.mean(a**2) + barlow_twins_loss(s.last_encoding, torch.randn(B, 32)).loss
    loss.backward()
    for name in ("depth_encoder", "history_encoder", "fusion", "rnn", "to_encoding", "mlp"):
        grads = [p.grad for p in getattr(s, name).parameters()]
        assert all(gr is not None for gr in grads) and sum(gr.abs().sum() for gr in grads) > 0, name


def test_the_depth_image_changes_the_action():
    obs = _obs()
    s = _student(obs)
    a = s(obs).detach()
    s.reset()
    far = obs.clone()
    far["depth"] = torch.full_like(obs["depth"], 0.5)
    assert not torch.allclose(s(far).detach(), a)


def test_head_initialized_from_the_teacher():
    obs = _obs()
    groups = {"teacher": ["policy", "privileged", "height_map"], "student": ["policy", "proprio_history", "depth"]}
    teacher = TSTeacher(obs, groups, "teacher", 6, hidden_dims=(64, 64), distribution_cfg=GAUSS, encoding_dim=32)
    teacher.obs_normalizer.update(torch.cat([obs[g] for g in groups["teacher"]], dim=-1) * 3 + 1)
    with torch.no_grad():
        teacher.distribution.std_param.fill_(0.3)
    s = _student(obs)
    s.init_head_from(teacher)
    for k, v in teacher.mlp.state_dict().items():
        torch.testing.assert_close(s.mlp.state_dict()[k], v)
    torch.testing.assert_close(s.obs_normalizer._mean, teacher.obs_normalizer._mean[..., :D])
    torch.testing.assert_close(s.obs_normalizer._std, teacher.obs_normalizer._std[..., :D])
    for k, v in teacher.distribution.state_dict().items():
        torch.testing.assert_close(s.distribution.state_dict()[k], v)


def test_a_head_of_another_size_is_refused():
    obs = _obs()
    groups = {"teacher": ["policy", "privileged", "height_map"]}
    teacher = TSTeacher(obs, groups, "teacher", 6, hidden_dims=(32,), distribution_cfg=GAUSS, encoding_dim=32)
    with pytest.raises(ValueError, match="does not fit the student's"):
        _student(obs).init_head_from(teacher)


def test_missing_groups_are_named():
    obs = _obs()
    with pytest.raises(ValueError, match=r"lacks \['depth'\]"):
        DepthStudent(obs, {"student": ["policy", "proprio_history"]}, "student", 6)


def test_held_frames_encode_like_every_step():
    """encode_held_frames gives every step's latent and the same gradient as encoding each step."""
    torch.manual_seed(0)
    enc = DepthEncoder(40, 64)
    t, b = 7, 4
    frames = torch.rand(t, b, 1, 40, 64) - 0.5
    hold = torch.rand(t, b) < 0.6
    for i in range(1, t):
        frames[i, hold[i]] = frames[i - 1, hold[i]]
    held = encode_held_frames(enc, frames)
    every = enc(frames.flatten(0, 1)).view(t, b, -1)
    torch.testing.assert_close(held, every, rtol=0, atol=1e-6)
    g_held = torch.autograd.grad(held.square().sum(), list(enc.parameters()))
    g_every = torch.autograd.grad(every.square().sum(), list(enc.parameters()))
    for a, e in zip(g_held, g_every, strict=True):
        torch.testing.assert_close(a, e, rtol=1e-4, atol=1e-6)


def test_rollout_latent_cache_matches_and_invalidates():
    """Without gradient, unchanged images reuse their latents; an optimizer step invalidates them."""
    obs = _obs()
    student = _student(obs)
    enc = student.depth_encoder
    with torch.inference_mode():
        first = student.depth_latent(obs["depth"])
    depth = obs["depth"].clone()
    depth[2] += 0.1  # one env has a new frame
    calls = []
    hook = enc.register_forward_hook(lambda m, i, o: calls.append(i[0].shape[0]))
    with torch.inference_mode():
        second = student.depth_latent(depth)
    assert calls == [1]  # only the changed image went through the CNN
    torch.testing.assert_close(second, enc(depth).detach(), rtol=0, atol=1e-6)
    torch.testing.assert_close(second[[0, 1, 3, 4, 5]], first[[0, 1, 3, 4, 5]], rtol=0, atol=0)
    opt = torch.optim.SGD(enc.parameters(), lr=0.1)
    enc(depth).sum().backward()
    opt.step()
    calls.clear()
    with torch.inference_mode():
        third = student.depth_latent(depth)
    assert calls == [B]  # new weights: every image is encoded again
    hook.remove()
    torch.testing.assert_close(third, enc(depth).detach(), rtol=0, atol=1e-6)


def test_step_with_depth_latent_is_the_forward_pass():
    obs = _obs()
    student = _student(obs)
    student.reset()
    a = student(obs)
    student.reset()
    b = student.step_with_depth_latent(obs, student.depth_encoder(obs["depth"]))
    torch.testing.assert_close(a, b)
