"""Validation ablations behind the IPM design choices (never touches the eval split).

    .venv/bin/python scripts/studies/ablate_ipm.py --data ../shared/data/fzj_push \
        --out out/ablation.json

Runs on the validation trials carved from the training split:
  single stage: default vs. left–right mirror augmentation;
  group stage (from the default single model): interaction MLP only vs. the whole
  model fine-tuned vs. interaction pre-training on the derived force + whole model.
Prints and writes the best validation hip error (m) of each variant.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from dataclasses import replace
from pathlib import Path

import torch

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.physics.inputs import batch_trials
from ldp_core.training.ipm_model import IPMNets
from ldp_core.training.pipeline import TrainConfig
from ldp_core.training.splits import carve_validation
from ldp_core.training.train_group import pretrain_interaction
from ldp_core.training.train_ipm import to_torch, train_rollouts, validation_hip_error


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument(
        "--out", default="out/ablation.json", help="JSON file of the results (default: %(default)s)"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch CPU threads (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    data = resolve_data_dir(args.data)
    cfg = TrainConfig()
    single = carve_validation(load_trials(data, "single", "train"))
    group = carve_validation(load_trials(data, "group", "train"))
    quiet = lambda m: None  # noqa: E731
    results: dict[str, float] = {}
    start = time.time()

    def record(name, value):
        results[name] = value
        print(f"{name:45s} {value:.4f} m  ({time.time() - start:.0f}s)", flush=True)

    nets = IPMNets(cfg.nets)
    record("single: default", train_rollouts(nets, *single, cfg.single, log=quiet)["best_val_hip"])
    mirrored = IPMNets(cfg.nets)
    h = train_rollouts(mirrored, *single, replace(cfg.single, mirror=True), log=quiet)
    record("single: + mirror augmentation", h["best_val_hip"])
    val_batch = to_torch(batch_trials(group[1]))
    record("group: single model as is", validation_hip_error(nets, val_batch, cfg.group))
    variants = {
        "group: interaction MLP only": ("interaction", 0),
        "group: whole model (shipped)": ("all", 0),
        "group: pre-training + whole model": ("all", 300),
    }
    for name, (params, pretrain) in variants.items():
        g = copy.deepcopy(nets)
        if pretrain:
            pretrain_interaction(g, data, *group, cfg.group.physics, pretrain, log=quiet)
        chosen = g.interaction.parameters() if params == "interaction" else None
        record(name, train_rollouts(g, *group, cfg.group, params=chosen, log=quiet)["best_val_hip"])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
