"""The whole LDP training, every stage in order, into one model folder.

Stages: (1) single-person IPM forces (LSTM self-force, rod length, μ) through
rollouts; (2) a copy for groups: optional interaction pre-training on the derived
interaction force (off: it hurt on validation), then the whole copy, interaction MLP
included, fine-tuned through group rollouts; (3) body restoration (CVAE-lower/upper + samplers);
(4) ONNX export with sidecars and the ``ldp.json`` manifest (every file with its SHA-256
and the run id, ``runtime.model_set``); (5) the artist self-force and its push presets
(``train_artist``), added to the set. Every choice of
checkpoint is made on the validation trials carved from the training split.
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
    """Every stage's settings; defaults are the full training (the shipped run took 40 min
    with ``threads=1`` on a shared 2-core x86_64 machine: ``models/training_summary.json``)."""

    nets: IPMNetConfig = field(default_factory=IPMNetConfig)
    single: IPMTrainConfig = field(
        default_factory=lambda: IPMTrainConfig(
            iterations=900,
            batch_size=24,
            validate_every=20,
            input_noise=0.05,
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
    seed: int = 0
    threads: int = 2

    @classmethod
    def smoke(cls) -> TrainConfig:
        """A few steps of every stage (tests)."""
        return cls(
            nets=IPMNetConfig(lstm_hidden=16, rod_hidden=8, interaction_hidden=(16, 16)),
            single=IPMTrainConfig(iterations=2, horizons=(10,), validate_every=1,
                                  physics=SINGLE_PHYSICS),
            group=IPMTrainConfig(iterations=2, batch_size=2, horizons=(10,), validate_every=1,
                                 physics=GROUP_PHYSICS),
            artist=ArtistTrainConfig.smoke(),
            pretrain_iterations=2,
            restoration=replace(RestorationConfig.smoke(), ipm_source="both"),
            threads=1,
        )  # fmt: skip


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
    stages["ipm_single"] = train_rollouts(
        nets, *split["single"], replace(config.single, seed=config.seed), log=log, tag="single"
    )
    # Groups get their own copy, fine-tuned whole: on validation this beats training only
    # the interaction MLP (docs/ablation_ipm.json) but makes single people worse.
    group_nets = copy.deepcopy(nets)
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
