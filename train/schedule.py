"""Adam's learning rate through a training stage: constant, or a half cosine down to zero."""

from __future__ import annotations

import math

SCHEDULES = ("constant", "cosine")


def learning_rate(base: float, schedule: str | None, step: int, total: int) -> float:
    """The learning rate of a stage's ``step`` (0-based, steps taken before this one) of ``total``.

    ``constant`` (or None, a run from before the setting) keeps ``base`` throughout;
    ``cosine`` falls from ``base`` at step 0 along a half cosine to 0 at ``total`` (SGDR
    without restarts, Loshchilov & Hutter, ICLR 2017): the last epochs take small steps
    and end near a minimum, where a constant rate keeps hopping around it. The rate is a
    function of the step alone, so a resumed stage goes on where it was stopped. Steps past
    ``total`` (none in a stage of ``total`` steps) take the last rate.

    >>> [round(learning_rate(1.0, "cosine", s, 4), 3) for s in range(5)]
    [1.0, 0.854, 0.5, 0.146, 0.0]
    >>> learning_rate(2e-4, "constant", 99, 100), learning_rate(2e-4, None, 0, 1)
    (0.0002, 0.0002)
    """
    if schedule in (None, "constant"):
        return base
    if schedule != "cosine":
        raise ValueError(f"unknown learning-rate schedule {schedule!r}; choose {', '.join(SCHEDULES)}")
    if total < 1:
        raise ValueError(f"a cosine schedule needs at least one step, got {total}")
    progress = min(step, total) / total
    return base * 0.5 * (1.0 + math.cos(math.pi * progress))
