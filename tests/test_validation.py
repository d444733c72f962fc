"""Config checks run once per config content: in one check, across nested entries, a trainer, an eval."""

import copy
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest

from vmts.errors import ConfigError
from vmts.validation import check_once


@dataclass
class _Inner:
    size: int = 1


@dataclass
class _Outer:
    rate: float = 0.5
    inner: _Inner = field(default_factory=_Inner)


def _counting_check() -> tuple[Callable[[_Outer], _Outer], list[int]]:
    runs = [0]

    @check_once
    def check(cfg: _Outer) -> _Outer:
        runs[0] += 1
        if cfg.rate < 0:
            raise ConfigError(f"rate must be >= 0, got {cfg.rate}")
        return cfg

    return check, runs


def test_a_config_is_checked_once_until_its_content_changes():
    check, runs = _counting_check()
    cfg = _Outer()
    assert check(cfg) is cfg and check(cfg) is cfg
    assert runs == [1]
    twin = copy.deepcopy(cfg)  # a copy keeps the record with its content
    check(twin)
    assert runs == [1]
    cfg.inner.size = 2  # a nested field changed: checked again
    check(cfg)
    assert runs == [2]
    check(_Outer())  # an equal config that was never checked
    assert runs == [3]
    assert cfg == _Outer(inner=_Inner(2))  # the record is no field: equality and repr as before
    assert "checked" not in repr(cfg)


def test_a_failed_check_fails_every_time():
    check, runs = _counting_check()
    bad = _Outer(rate=-1.0)
    for _ in range(2):
        with pytest.raises(ConfigError, match="rate must be >= 0, got -1.0"):
            check(bad)
    assert runs == [2]
    good = check(_Outer())
    good.rate = -2.0  # changed after it passed: the check sees it
    with pytest.raises(ConfigError, match="got -2.0"):
        check(good)


def _count_bodies(checks: dict[str, Callable]) -> tuple[Counter, Callable[[], None]]:
    """Count calls of the wrapped checks' bodies (the functions ``check_once`` wraps) with a profile hook."""
    codes = {f.__wrapped__.__code__: name for name, f in checks.items()}
    counts: Counter = Counter()

    def hook(frame, event, arg) -> None:
        if event == "call" and frame.f_code in codes:
            counts[codes[frame.f_code]] += 1

    sys.setprofile(hook)
    return counts, lambda: sys.setprofile(None)


def _checks() -> dict[str, Callable]:
    from vmts.envs.config import validate_env_cfg
    from vmts.evaluation.evaluate import resolved
    from vmts.terrain.config import validate_terrain_cfg
    from vmts.training.config import validate_train_cfg

    return {"train": validate_train_cfg, "env": validate_env_cfg, "terrain": validate_terrain_cfg, "eval": resolved}


def test_a_trainer_checks_each_config_once(tmp_path):
    from vmts.training.config import preset
    from vmts.training.runner import Trainer

    cfg = preset("smoke")
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols, cfg.env.nthread = 2, 7, 1
    cfg.method = "vmts_teacher"
    counts, stop = _count_bodies(_checks())
    try:
        trainer = Trainer(cfg, run_dir=tmp_path)
    finally:
        stop()
    trainer.close()
    assert counts == Counter(train=1, env=1, terrain=1)


@pytest.mark.slow  # the paper protocol's worlds for two seeds
def test_an_evaluation_checks_its_settings_once_and_each_seed_env_once(policy_exports):
    from vmts.evaluation.evaluate import EvalCfg, evaluate

    ckpt, _ = policy_exports["vmts_teacher"]
    cfg = EvalCfg(checkpoint=str(ckpt), protocol="paper", num_envs=7, duration_s=0.1, num_seeds=2)
    counts, stop = _count_bodies(_checks())
    try:
        result = evaluate(cfg)
    finally:
        stop()
    assert len(result["seeds"]) == 2
    # the settings once, the protocol's world once, one env per seed (policy and zero action share it)
    assert counts == Counter(eval=1, terrain=1, env=2)
