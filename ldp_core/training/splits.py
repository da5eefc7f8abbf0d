"""Validation split carved out of the training split (never the eval split).

Every 4th training trial of each subject (single) or setting (group), in split.json
order starting with the 2nd, is held out for validation: about 25 % of the training
trials, spread over all subjects and settings. Designs and checkpoints are chosen on it.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import TypeVar

T = TypeVar("T")

VALIDATION_EVERY = 4
VALIDATION_OFFSET = 1


def carve_validation(trials: Sequence[T], fraction: float = 1.0) -> tuple[list[T], list[T]]:
    """Split training-split trials into (fit, validation) lists.

    ``fraction`` < 1 keeps only the first ``ceil(fraction · n)`` fit trials of each
    group (the data-efficiency experiment); validation is unchanged.
    """
    groups: dict[str, list] = defaultdict(list)
    for trial in trials:
        if trial.split != "train":
            raise ValueError(
                f"carve_validation takes training trials, got {trial.name} ({trial.split})"
            )
        groups[trial.setting].append(trial)
    fit, val = [], []
    for members in groups.values():
        kept = []
        for i, trial in enumerate(members):
            (val if i % VALIDATION_EVERY == VALIDATION_OFFSET else kept).append(trial)
        n = max(1, int(-(-fraction * len(kept) // 1)))
        fit.extend(kept[:n])
    return fit, val
