"""Frame-block mini-batches (PPO for actors with a depth CNN) and PIE's once-per-frame depth encoding."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from vmts.algorithms.frame_blocks import block_order, fixed_block_starts, frame_block_mini_batches, frame_starts
from vmts.policies.pie import PIEActor


def test_order_is_a_permutation_of_whole_blocks_in_time_order():
    torch.manual_seed(0)
    t, n, block = 12, 3, 5  # blocks of env n: steps 0-4, 5-9, 10-11
    order = block_order(fixed_block_starts(t, n, block))
    assert sorted(order.tolist()) == list(range(t * n))
    steps, envs = order // n, order % n
    runs, start = [], 0
    for i in range(1, t * n + 1):  # split the order where a block ends
        if i == t * n or envs[i] != envs[i - 1] or steps[i] != steps[i - 1] + 1 or steps[i] % block == 0:
            runs.append((int(envs[start]), steps[start:i].tolist()))
            start = i
    assert len(runs) == n * 3  # 3 blocks per env, each seen once, unbroken
    assert sorted((e, s[0]) for e, s in runs) == [(e, s) for e in range(n) for s in (0, 5, 10)]
    for _, s in runs:
        assert s == list(range(s[0], min(s[0] + block, t)))


def test_one_step_blocks_are_a_plain_shuffle_and_bad_sizes_are_refused():
    torch.manual_seed(0)
    order = block_order(fixed_block_starts(4, 6, 1))
    assert sorted(order.tolist()) == list(range(24)) and order.tolist() != list(range(24))
    for bad in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="block_steps must be an integer >= 1"):
            fixed_block_starts(4, 6, bad)


def test_blocks_follow_the_stored_frames():
    frames = torch.tensor([[0, 7], [0, 7], [1, 7], [1, 8], [1, 8], [2, 8]], dtype=torch.float32)[..., None, None]
    starts = frame_starts(frames)  # [T = 6, N = 2]: env 0 holds frames 0 0 1 1 1 2, env 1 7 7 7 8 8 8
    assert starts[:, 0].tolist() == [True, False, True, False, False, True]
    assert starts[:, 1].tolist() == [True, False, False, True, False, False]
    torch.manual_seed(1)
    order = block_order(starts)
    assert sorted(order.tolist()) == list(range(12))
    frame_of = frames.flatten()[order].tolist()
    runs = [frame_of[0]] + [b for a, b in zip(frame_of, frame_of[1:], strict=False) if a != b]
    assert sorted(runs) == [0, 1, 2, 7, 8]  # every frame's steps form one unbroken run, in time order
    steps = (order // 2).tolist()
    assert all(b == a + 1 for a, b, fa, fb in zip(steps, steps[1:], frame_of, frame_of[1:], strict=False) if fa == fb)


class _Storage:
    """The fields of rsl_rl's RolloutStorage that the generator reads, each value = its flat index."""

    training_type, device = "rl", "cpu"

    def __init__(self, t: int, n: int) -> None:
        self.num_transitions_per_env, self.num_envs = t, n
        idx = torch.arange(t * n, dtype=torch.float32).view(t, n, 1)
        frame = (torch.arange(t)[:, None] // 3 + 10 * torch.arange(n)[None, :]).float()  # a frame per 3 steps
        self.observations = TensorDict({"policy": idx.clone(), "depth": frame[..., None, None]}, batch_size=[t, n])
        self.actions, self.values, self.returns = idx.clone(), idx.clone(), idx.clone()
        self.actions_log_prob, self.advantages = idx.clone(), idx.clone()
        self.distribution_params = (idx.clone(), idx.clone())


def test_every_transition_once_per_epoch_and_the_same_batches_every_epoch():
    torch.manual_seed(0)
    st = _Storage(10, 4)
    batches = list(frame_block_mini_batches(st, 4, 2, frame_group="depth"))  # type: ignore[arg-type]
    assert len(batches) == 8 and all(b.actions.shape == (10, 1) for b in batches)
    first = torch.cat([b.actions for b in batches[:4]]).flatten()
    assert sorted(first.tolist()) == list(range(40))
    for b in batches:  # every field of a transition comes from the same index
        for field in (b.observations["policy"], b.values, b.returns, b.advantages, b.old_actions_log_prob):
            assert torch.equal(field, b.actions)
    assert all(torch.equal(a.actions, b.actions) for a, b in zip(batches[:4], batches[4:], strict=True))
    frames = torch.cat([b.observations["depth"] for b in batches[:4]]).flatten().tolist()
    assert sum(a != b for a, b in zip(frames, frames[1:], strict=False)) + 1 == 16  # 4 frames per env, unbroken


def _pie(frames_shape: tuple[int, int, int]) -> tuple[PIEActor, TensorDict]:
    b = 12
    g = torch.Generator().manual_seed(3)
    distinct = torch.rand(4, *frames_shape, generator=g) - 0.5
    depth = distinct[torch.tensor([0, 0, 0, 1, 1, 2, 2, 2, 2, 3, 0, 0])]  # held frames next to each other
    obs = TensorDict(
        {
            "policy": torch.randn(b, 29, generator=g),
            "proprio_history": torch.randn(b, 10, 29, generator=g),
            "depth": depth,
        },
        batch_size=[b],
    )
    groups = {"actor": ["policy", "proprio_history", "depth"]}
    torch.manual_seed(0)
    actor = PIEActor(obs, groups, "actor", 6, (32,), distribution_cfg={"class_name": "GaussianDistribution"})
    return actor, obs


def test_pie_encodes_each_held_stack_once_with_the_gradient_of_encoding_every_row():
    actor, obs = _pie((2, 16, 24))
    calls: list[int] = []
    actor.depth_encoder.register_forward_hook(lambda _m, inp, _out: calls.append(inp[0].shape[0]))
    dedup = actor.depth_latent(obs["depth"])
    assert calls == [5]  # runs of equal stacks: 0 0 0 | 1 1 | 2 2 2 2 | 3 | 0 0
    (dedup * torch.linspace(-1, 1, dedup.numel()).view_as(dedup)).sum().backward()
    grads = [p.grad.clone() for p in actor.depth_encoder.parameters()]
    actor.zero_grad()
    plain = actor.depth_encoder(obs["depth"])
    torch.testing.assert_close(dedup, plain, rtol=1e-5, atol=1e-6)
    (plain * torch.linspace(-1, 1, plain.numel()).view_as(plain)).sum().backward()
    for g, p in zip(grads, actor.depth_encoder.parameters(), strict=True):
        torch.testing.assert_close(g, p.grad, rtol=1e-4, atol=1e-6)


def test_pie_rollout_cache_reencodes_only_changed_stacks_and_resets_after_a_weight_change():
    actor, obs = _pie((2, 16, 24))
    calls: list[int] = []
    actor.depth_encoder.register_forward_hook(lambda _m, inp, _out: calls.append(inp[0].shape[0]))
    depth = obs["depth"].clone()
    with torch.no_grad():
        first = actor.depth_latent(depth)
        depth[4] += 0.01
        second = actor.depth_latent(depth)
        torch.testing.assert_close(second, actor.depth_encoder(depth), rtol=1e-5, atol=1e-6)
        calls.clear()
        actor.depth_latent(depth)  # nothing changed: no CNN call
        assert calls == []
        next(actor.depth_encoder.parameters()).add_(0.1)  # weights changed: everything encoded again
        actor.depth_latent(depth)
        assert calls == [12]
    assert not torch.equal(first[4], second[4]) and torch.equal(first[3], second[3])


@pytest.mark.parametrize("chunk", [1, 50, 700, 1 << 24])
def test_frame_starts_are_the_same_whatever_the_chunk_of_the_comparison(chunk, monkeypatch):
    from vmts.policies import held_frames

    g = torch.Generator().manual_seed(0)
    x = torch.rand(30, 7, 2, 5, 6, generator=g)
    x[3], x[10:13, 4] = x[2], x[9, 4]  # held frames: all envs at step 3, env 4 at steps 10-12
    monkeypatch.setattr(held_frames, "COMPARE_CHUNK_ELEMENTS", chunk)
    starts = held_frames.frame_starts(x)
    assert starts[0].all() and not starts[3].any() and not starts[10:13, 4].any()
    assert starts.sum() == 30 * 7 - 7 - 3
