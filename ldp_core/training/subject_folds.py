"""Leave-one-subject-out training on the single-person data (generalisation to new people).

A fold holds one subject out: the model is trained on every single-person trial (train
and eval split) of the other three subjects and tested on every trial of the held-out
one, whom it never sees. Within the three subjects, ``subject_fold`` carves the
validation trials by the rule of ``splits.carve_validation`` (every 4th trial of each
subject, starting with the 2nd); the restoration's epochs are chosen on them, and the
single-person IPM fits them too under the shipped recipe's fixed stop (``single_fit``).

A fold trains a reduced model (``FoldConfig``): the single-person IPM stage and the
restoration on the fold's single-person trials only. There is no group stage; the
exported set's group IPM networks are an untrained copy of the single-person ones, so the
folder loads with ``runtime.predictor.load_predictor`` but is meant for single people only.
Group trials are left out of the restoration too, because every subject appears in them.
"""

from __future__ import annotations

import copy
import json
import platform
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch

from ..data import load_trials, resolve_data_dir
from ..errors import DataError
from ..runtime.model_files import data_hash
from .export_ipm import export_model_set
from .ipm_model import IPMNetConfig, IPMNets
from .pipeline import GROUP_PHYSICS, TrainConfig, _jsonable, single_stage_trials
from .splits import VALIDATION_EVERY, VALIDATION_OFFSET
from .train_ipm import IPMTrainConfig, ipm_rollouts, train_rollouts
from .train_restoration import RestorationConfig, train_restoration

SUBJECTS = ("X05", "X07", "X08", "X09")


@dataclass(frozen=True)
class FoldConfig:
    """Budget of one fold. Defaults: the shipped single-person IPM recipe
    (``TrainConfig().single`` and ``single_fit``: input noise, every fit and validation
    trial of the three subjects, the fixed stop and its weight average), and the default
    restoration networks and epochs on the fold's single-person sequences (with a 600 s
    guard; its epochs chosen on the fold's validation trials)."""

    nets: IPMNetConfig = field(default_factory=IPMNetConfig)
    single: IPMTrainConfig = field(default_factory=lambda: TrainConfig().single)
    single_fit: str = field(default_factory=lambda: TrainConfig().single_fit)
    restoration: RestorationConfig = field(
        default_factory=lambda: RestorationConfig(time_budget_s=600.0)
    )
    seed: int = 0
    threads: int = 1

    @classmethod
    def smoke(cls) -> FoldConfig:
        """A few steps of every stage (tests): the stages of ``TrainConfig.smoke``."""
        train = TrainConfig.smoke()
        return cls(nets=train.nets, single=train.single, single_fit=train.single_fit,
                   restoration=train.restoration)  # fmt: skip


def subject_fold(trials, held_out: str) -> tuple[list, list, list]:
    """(fit, validation, test) single-person trials of the fold that holds ``held_out`` out.

    ``trials``: every single-person trial (``load_trials(data, "single", None)``). Test is
    every trial of ``held_out``; validation every 4th trial of each other subject in the
    data's order, starting with the 2nd; fit the rest. ``DataError`` if the subject is not
    in the data or a group trial is given.
    """
    by_subject: dict[str, list] = {}
    for trial in trials:
        if trial.scenario != "single":
            raise DataError(f"subject folds take single-person trials, got {trial.name}")
        by_subject.setdefault(trial.setting, []).append(trial)
    if held_out not in by_subject:
        raise DataError(
            f"subject {held_out!r} has no single-person trial; subjects: {sorted(by_subject)}"
        )
    fit, val = [], []
    for subject, members in by_subject.items():
        if subject == held_out:
            continue
        for i, trial in enumerate(members):
            (val if i % VALIDATION_EVERY == VALIDATION_OFFSET else fit).append(trial)
    return fit, val, list(by_subject[held_out])


def train_fold(data_dir, held_out: str, out_dir, config: FoldConfig = FoldConfig(),
               log=print) -> dict:  # fmt: skip
    """Train the fold holding ``held_out`` out and export a loadable model set to ``out_dir``.

    Returns (and writes as ``<out_dir>/training_summary.json``) the summary: seconds, the
    fit / validation / test trial names and the stages' validation histories.
    """
    start = time.time()
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    data_dir = resolve_data_dir(data_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fit, val, test = subject_fold(load_trials(data_dir, "single", None), held_out)
    log(f"[fold {held_out}] {len(fit)} fit / {len(val)} validation trials of the other "
        f"subjects; {len(test)} test trials of {held_out}")  # fmt: skip

    nets = IPMNets(config.nets)
    ipm_fit, ipm_val = single_stage_trials(config.single_fit, fit, val)
    stages = {
        "ipm_single": train_rollouts(
            nets, ipm_fit, ipm_val, replace(config.single, seed=config.seed), log=log,
            tag="single",
        )
    }  # fmt: skip
    restoration = replace(config.restoration, seed=config.seed, threads=config.threads)
    rollouts = None
    if restoration.ipm_source != "recorded":  # the fold's own physics drives restoration
        rollouts = ipm_rollouts(nets, fit + val, config.single.physics)
    stages["restoration"] = train_restoration(
        fit, val, restoration, out_dir, log=log, data_dir=data_dir, rollouts=rollouts
    )
    training_config = _jsonable(asdict(replace(config, restoration=restoration)))
    training_config["group"] = {
        "physics": asdict(GROUP_PHYSICS),
        "trained": False,  # the group networks are a copy of the single-person ones
    }
    meta = {
        "training_config": training_config,
        "data_hash": data_hash(data_dir),
        "held_out_subject": held_out,
        "fit_trials": {"single": [t.name for t in fit]},
        "validation_trials": {"single": [t.name for t in val]},
        "ipm_single_fit_trials": [t.name for t in ipm_fit],
    }
    ipm_sets = {
        "single": (nets, config.single.physics),
        "group": (copy.deepcopy(nets), GROUP_PHYSICS),
    }
    export_model_set(out_dir, ipm_sets, meta)
    summary = {
        "seconds": time.time() - start,
        "held_out_subject": held_out,
        "machine": f"{platform.machine()} {torch.get_num_threads()} torch threads",
        "torch": torch.__version__,
        "trials": {
            "fit": [t.name for t in fit],
            "validation": [t.name for t in val],
            "test": [t.name for t in test],
        },
        "stages": _jsonable(stages),
    }
    (out_dir / "training_summary.json").write_text(json.dumps(summary, indent=2))
    log(f"[fold {held_out}] trained and exported to {out_dir} in {summary['seconds']:.0f} s")
    return summary
