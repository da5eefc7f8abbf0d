"""The whole LDP training, every stage in order, into one model folder.

Stages: (1) single-person IPM forces (LSTM self-force, rod length, μ) through
rollouts; (2) a copy for groups: optional interaction pre-training on the derived
interaction force (off: it hurt on validation), then the whole copy, interaction MLP
included, fine-tuned through group rollouts; (3) body restoration (CVAE-lower/upper + samplers);
(4) ONNX export with sidecars and the ``ldp.json`` manifest (every file with its SHA-256
and the run id, ``runtime.model_set``); (5) the artist self-force and its push presets
(``train_artist``), added to the set. Every choice of
checkpoint is made on the validation trials carved from the training split, except the
single-person IPM's: it fits every training trial for a fixed schedule chosen by k-fold
cross-validation (``TrainConfig.single_fit``; docs/TRAINING.md).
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
from ..physics.rollout import PhysicsConfig
from ..runtime.model_files import data_hash
from .export_ipm import add_artist_stage, export_model_set
from .ipm_model import IPMNetConfig, IPMNets
from .splits import carve_validation
from .train_artist import ArtistTrainConfig, train_artist
from .train_group import pretrain_interaction
from .train_ipm import IPMTrainConfig, ipm_rollouts, train_rollouts
from .train_restoration import RestorationConfig, train_restoration

SINGLE_PHYSICS = PhysicsConfig(keep_friction_in_window=False)
GROUP_PHYSICS = PhysicsConfig(keep_friction_in_window=True)


@dataclass(frozen=True)
class TrainConfig:
    """Every stage's settings; defaults are the full training (the shipped run took 38 min
    with ``threads=1`` on a shared 2-core x86_64 machine: ``models/training_summary.json``)."""

    nets: IPMNetConfig = field(default_factory=IPMNetConfig)
    single: IPMTrainConfig = field(
        default_factory=lambda: IPMTrainConfig(
            iterations=900,
            # More than any fit list (32 here, 32-35 in a leave-one-subject-out fold): every
            # fit trial in each step, as in the k-fold runs the fixed stop was chosen on.
            batch_size=64,
            validate_every=20,
            input_noise=0.05,
            stop_iteration=440,
            average_from=340,
            physics=SINGLE_PHYSICS,
        )
    )
    group: IPMTrainConfig = field(
        default_factory=lambda: IPMTrainConfig(
            iterations=300,
            batch_size=8,
            lr=1e-4,
            horizons=(200,),
            validate_every=20,
            physics=GROUP_PHYSICS,
        )
    )
    artist: ArtistTrainConfig = field(default_factory=ArtistTrainConfig)
    pretrain_iterations: int = 0  # validated off: see train_group.pretrain_interaction
    restoration: RestorationConfig = field(default_factory=RestorationConfig)
    fraction: float = 1.0  # share of the fit trials used (data-efficiency experiment)
    #: "carve": the single IPM stage fits the fit trials and chooses its checkpoint on the
    #: validation carve; "all": it fits every training trial of the carve (fit +
    #: validation) and keeps ``single.stop_iteration`` (required), chosen on the k-fold
    #: curves. The other stages keep the carve either way.
    single_fit: str = "all"
    #: What the group stage fine-tunes: "single" (a copy of the single-person stage) or
    #: "carve" (a single-person model trained on the carve's fit trials with its checkpoint
    #: chosen on validation, as before the fixed stop; ``group_start_nets``).
    group_start: str = "carve"
    seed: int = 0
    threads: int = 2

    def __post_init__(self) -> None:
        if self.single_fit not in ("carve", "all"):
            raise ValueError(f"single_fit: expected 'carve' or 'all', got {self.single_fit!r}")
        if self.group_start not in ("single", "carve"):
            raise ValueError(f"group_start: expected 'single' or 'carve', got "
                             f"{self.group_start!r}")  # fmt: skip
        if self.single_fit == "all" and not self.single.stop_iteration:
            raise ValueError("fitting every training trial (single_fit 'all') needs a stop "
                             "iteration above 0: there is no validation carve to choose a "
                             "checkpoint on")  # fmt: skip
        if self.single_fit == "all" and self.fraction < 1.0:
            raise ValueError("fitting every training trial (single_fit 'all') does not go "
                             "with a fraction < 1 (that takes single_fit 'carve')")  # fmt: skip

    def data_efficiency(self, fraction: float) -> TrainConfig:
        """The recipe for ``fraction`` < 1 of the fit trials (the paper's data-efficiency
        experiment): the single-person IPM on that share of the carve's fit trials with
        its checkpoint chosen on the carve's validation trials (the fixed stop was chosen
        on folds of the whole training split); ``fraction`` 1: this config."""
        if fraction >= 1.0:
            return self
        single = replace(self.single, stop_iteration=0, average_from=0)
        return replace(self, single=single, single_fit="carve", fraction=fraction)

    @classmethod
    def smoke(cls) -> TrainConfig:
        """A few steps of every stage (tests)."""
        return cls(
            nets=IPMNetConfig(lstm_hidden=16, rod_hidden=8, interaction_hidden=(16, 16)),
            single=IPMTrainConfig(iterations=3, horizons=(10,), validate_every=1,
                                  stop_iteration=2, average_from=1, physics=SINGLE_PHYSICS),
            group=IPMTrainConfig(iterations=2, batch_size=2, horizons=(10,), validate_every=1,
                                 physics=GROUP_PHYSICS),
            artist=ArtistTrainConfig.smoke(),
            pretrain_iterations=2,
            restoration=replace(RestorationConfig.smoke(), ipm_source="both"),
            threads=1,
        )  # fmt: skip


def single_stage_trials(single_fit: str, fit: list, val: list) -> tuple[list, list]:
    """``(fit, validation)`` trials of the single-person IPM stage from the carve's:
    ``single_fit`` "all" fits both (no validation), "carve" keeps them apart."""
    return (fit + val, []) if single_fit == "all" else (fit, val)


def group_start_nets(config: TrainConfig, nets: IPMNets, fit, val, log=print):
    """The networks the group stage fine-tunes (a new copy) and the history of any extra
    training they needed (else None). ``group_start`` "single": a copy of the single-person
    stage's ``nets``; "carve": a single-person model trained as before the fixed stop — on
    the carve's ``fit`` trials, its checkpoint chosen on ``val`` — from the same seed."""
    same = config.single_fit == "carve" and not config.single.stop_iteration  # already that
    if config.group_start == "single" or same:
        return copy.deepcopy(nets), None
    torch.manual_seed(config.seed)  # the initial weights of a run of that recipe
    start = IPMNets(config.nets)
    cfg = replace(config.single, stop_iteration=0, average_from=0, seed=config.seed)
    log(f"[group start] a single-person model on the carve ({len(fit)} fit / {len(val)} "
        "validation trials, checkpoint chosen on validation) for the group stage")  # fmt: skip
    history = train_rollouts(start, fit, val, cfg, log=log, tag="group start")
    return start, history


def _subset(trials, limit):
    return trials if limit is None else trials[:limit]


def train_all(data_dir, out_dir, config: TrainConfig = TrainConfig(), log=print,
              limit_trials: int | None = None) -> dict:  # fmt: skip
    """Train every stage and export into ``out_dir``; returns (and writes) the summary.

    ``limit_trials`` caps the trials per scenario (smoke tests only).
    """
    start = time.time()
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    data_dir = resolve_data_dir(data_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stages: dict[str, dict] = {}
    split = {}
    for scenario in ("single", "group"):
        fit, val = carve_validation(load_trials(data_dir, scenario, "train"), config.fraction)
        split[scenario] = (_subset(fit, limit_trials), _subset(val, limit_trials))
        log(f"[data] {scenario}: {len(split[scenario][0])} fit / {len(split[scenario][1])} "
            "validation trials (validation carved from the training split)")  # fmt: skip

    nets = IPMNets(config.nets)
    single_fit, single_val = single_stage_trials(config.single_fit, *split["single"])
    if config.single_fit == "all":
        log(f"[single] fits all {len(single_fit)} trials, fixed stop at iteration "
            f"{config.single.stop_iteration} (no validation choice)")  # fmt: skip
    stages["ipm_single"] = train_rollouts(
        nets, single_fit, single_val, replace(config.single, seed=config.seed), log=log,
        tag="single",
    )  # fmt: skip
    # Groups get their own copy, fine-tuned whole: on validation this beats training only
    # the interaction MLP (docs/ablation_ipm.json) but makes single people worse.
    group_nets, group_start = group_start_nets(config, nets, *split["single"], log=log)
    if group_start is not None:
        stages["ipm_group_start"] = group_start
    stages["interaction_pretrain"] = pretrain_interaction(
        group_nets, data_dir, *split["group"], GROUP_PHYSICS, config.pretrain_iterations,
        seed=config.seed, log=log,
    )  # fmt: skip
    stages["ipm_group"] = train_rollouts(
        group_nets, *split["group"], replace(config.group, seed=config.seed), log=log, tag="group"
    )

    fit_all = split["single"][0] + split["group"][0]
    val_all = split["single"][1] + split["group"][1]
    rollouts = None
    if config.restoration.ipm_source != "recorded":
        rollouts = {}
        for scenario, ipm_nets, cfg in (("single", nets, config.single),
                                        ("group", group_nets, config.group)):  # fmt: skip
            rollouts.update(ipm_rollouts(ipm_nets, split[scenario][0] + split[scenario][1],
                                         cfg.physics))  # fmt: skip
        log(f"[restoration] IPM rollouts of {len(rollouts)} trials drive the training")
    stages["restoration"] = train_restoration(
        fit_all, val_all, config.restoration, out_dir, log=log, data_dir=data_dir,
        rollouts=rollouts,
    )  # fmt: skip

    meta = {
        "training_config": _jsonable(asdict(config)),
        "data_hash": data_hash(data_dir),
        "fit_trials": {s: [t.name for t in split[s][0]] for s in split},
        "validation_trials": {s: [t.name for t in split[s][1]] for s in split},
        # The single-person IPM's own fit list (with single_fit "all", the carve's
        # validation trials too: validation numbers of that stage are then not held out).
        "ipm_single_fit_trials": [t.name for t in single_fit],
    }
    ipm_sets = {
        "single": (nets, config.single.physics),
        "group": (group_nets, config.group.physics),
    }
    export_model_set(out_dir, ipm_sets, meta)
    artist_cfg = replace(config.artist, seed=config.seed)
    artist_nets, stages["artist"] = train_artist(
        *split["single"], artist_cfg, log=log, group_fit=split["group"][0],
        group_val=split["group"][1],
    )  # fmt: skip
    settings = {k: v for k, v in asdict(artist_cfg).items() if k != "physics"}
    add_artist_stage(out_dir, artist_nets, settings, artist_cfg.physics)
    summary = {
        "seconds": time.time() - start,
        "machine": f"{platform.machine()} {platform.processor() or ''} "
        f"{torch.get_num_threads()} torch threads, {platform.system()}",
        "torch": torch.__version__,
        "fraction": config.fraction,
        "stages": _jsonable(stages),
    }
    (out_dir / "training_summary.json").write_text(json.dumps(summary, indent=2))
    log(f"[done] trained and exported to {out_dir} in {summary['seconds'] / 60:.1f} min")
    return summary


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float | int | str | bool) or obj is None:
        return obj
    if hasattr(obj, "item"):
        return obj.item()
    return str(obj)
