import torch

from vmts.envs import LocomotionEnv
from vmts.training.config import preset
from vmts.training.runner import build_algorithm_for


def _rollout(batched: bool):  # noqa: ANN202
    cfg = preset("smoke")
    cfg.env.nthread, cfg.env.num_envs, cfg.env.episode_length_s = 1, 6, 0.1  # time-outs every 5 steps
    torch.manual_seed(0)
    env = LocomotionEnv(cfg.env)
    alg = build_algorithm_for(env, cfg)
    alg.batched_values = batched
    obs = env.get_observations()
    timed_out = 0
    with torch.inference_mode():
        for _ in range(cfg.num_steps_per_env):
            obs, rewards, dones, extras = env.step(alg.act(obs))
            timed_out += int(extras["time_outs"].sum())
            alg.process_env_step(obs, rewards, dones, extras)
        alg.compute_returns(obs)
    env.close()
    return alg.storage, timed_out


def test_the_rollout_valued_in_one_pass_equals_rsl_rls_step_by_step_values():
    ours, timed_out = _rollout(batched=True)
    theirs, _ = _rollout(batched=False)
    assert timed_out == 6  # every env timed out once: the bootstrapped rewards are compared too
    for name in ("values", "rewards", "returns", "advantages", "actions"):
        torch.testing.assert_close(getattr(ours, name), getattr(theirs, name), rtol=1e-5, atol=1e-6)
    assert ours.values.abs().sum() > 0
