"""Learning-rate schedules by iteration, for the distillation's Adam (rsl_rl's ``Distillation`` keeps one rate).

``cosine`` anneals from the base rate to a final one over a horizon of iterations (Loshchilov &
Hutter 2017, without restarts) and holds the final rate after it; ``constant`` is rsl_rl's
behaviour. The schedule is a function of the iteration alone, so a run resumed from a checkpoint
takes up the rate where it stopped.
"""

from __future__ import annotations

import math

LR_SCHEDULES: tuple[str, ...] = ("constant", "cosine")


def scheduled_learning_rate(schedule: str, base: float, final: float, iteration: int, horizon: int) -> float:
    """The learning rate of iteration ``iteration`` (0-based: the update that follows it).

    cosine: final + (base - final) x (1 + cos(pi x min(iteration, horizon) / horizon)) / 2, so
    ``base`` at iteration 0, the mean of the two at horizon / 2 and ``final`` from ``horizon`` on.

    Args:
        schedule: ``constant`` (always ``base``) or ``cosine``.
        base: the starting rate (> 0).
        final: the rate at and after the horizon (cosine only; >= 0).
        iteration: iterations done so far (>= 0).
        horizon: iterations of the anneal (>= 1).

    Raises:
        ValueError: an unknown schedule, naming it and the known ones.
    """
    if schedule == "constant":
        return base
    if schedule != "cosine":
        raise ValueError(f"unknown learning-rate schedule {schedule!r}; expected one of {list(LR_SCHEDULES)}")
    progress = min(max(iteration, 0), horizon) / horizon
    return final + (base - final) * 0.5 * (1.0 + math.cos(math.pi * progress))
