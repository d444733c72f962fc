import pytest
import torch
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from vmts.algorithms.mini_batches import ordered_mini_batches


def _filled_storage(t: int = 6, n: int = 5) -> RolloutStorage:
    g = torch.Generator().manual_seed(1)
    obs = TensorDict({"policy": torch.zeros(n, 3), "critic": torch.zeros(n, 4)}, batch_size=[n])
    st = RolloutStorage("rl", n, t, obs, [2])
    for _ in range(t):
        tr = RolloutStorage.Transition()
        tr.observations = TensorDict(
            {"policy": torch.randn(n, 3, generator=g), "critic": torch.randn(n, 4, generator=g)}, batch_size=[n]
        )
        tr.actions, tr.rewards, tr.dones = torch.randn(n, 2, generator=g), torch.randn(n), torch.zeros(n)
        tr.values, tr.actions_log_prob = torch.randn(n, 1, generator=g), torch.randn(n, generator=g)
        tr.distribution_params = (torch.randn(n, 2, generator=g), torch.rand(n, 2, generator=g))
        st.add_transition(tr)
    st.returns, st.advantages = torch.randn(t, n, 1, generator=g), torch.randn(t, n, 1, generator=g)
    return st


def _fields(b: RolloutStorage.Batch) -> list[torch.Tensor]:
    return [
        b.observations["policy"],
        b.observations["critic"],
        b.actions,
        b.values,
        b.advantages,
        b.returns,
        b.old_actions_log_prob,
        *b.old_distribution_params,
    ]


def test_the_same_batches_as_rsl_rl_from_the_same_random_state():
    st = _filled_storage()  # 30 transitions in 4 mini-batches of 7: 2 left out, as in rsl_rl
    torch.manual_seed(7)
    theirs = list(RolloutStorage.mini_batch_generator(st, 4, 3))
    torch.manual_seed(7)
    ours = list(ordered_mini_batches(st, 4, 3))
    assert len(ours) == len(theirs) == 12
    for a, b in zip(ours, theirs, strict=True):
        assert a.observations.batch_size == b.observations.batch_size == torch.Size([7])
        for x, y in zip(_fields(a), _fields(b), strict=True):
            assert torch.equal(x, y)


def test_a_given_order_is_followed_and_a_short_one_refused():
    st = _filled_storage(t=2, n=3)
    order = torch.tensor([5, 4, 3, 2, 1, 0])
    batches = list(ordered_mini_batches(st, 2, 1, order=order))
    flat = st.actions.flatten(0, 1)
    assert torch.equal(batches[0].actions, flat[[5, 4, 3]]) and torch.equal(batches[1].actions, flat[[2, 1, 0]])
    with pytest.raises(ValueError, match="order has 4 transitions, the mini-batches need 6"):
        list(ordered_mini_batches(st, 2, 1, order=order[:4]))
