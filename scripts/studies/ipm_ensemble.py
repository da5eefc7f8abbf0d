"""Would an ensemble of IPM seeds help? Validation hip errors of each seed and of their mean.

    .venv/bin/python scripts/studies/ipm_ensemble.py --data ../shared/data/fzj_push \
        runs/seeds/full/seed_0 runs/seeds/full/seed_1 runs/seeds/full/seed_2

Each argument is a model set (e.g. the seed sets of ``scripts/studies/seeds.py``). For the
single-person validation trials carved from the training split (never the eval split),
prints hipADE and hipFDE (m) of every set's IPM rollout, of the ensemble that averages the
sets' hip trajectories frame by frame, and of the one that averages their forces inside
the step (``runtime.ipm_forces.EnsembleForces``: one rollout, each seed keeping its own LSTM
state; the physics settings of the first set). A study, not a shipped mode: the runtime
predicts with one IPM network set per scenario.
"""

from __future__ import annotations

import argparse

import numpy as np

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.runtime.ipm_forces import EnsembleForces
from ldp_core.runtime.predictor import load_predictor
from ldp_core.training.splits import carve_validation


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument(
        "--scenario", choices=("single", "group"), default="single",
        help="validation trials of this scenario (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument("models", nargs="+", help="model sets (two or more)")
    args = parser.parse_args(argv)
    data = resolve_data_dir(args.data)
    predictors = [load_predictor(m, foot_contact=False) for m in args.models]
    trials = carve_validation(load_trials(data, args.scenario, "train"))[1]
    names = [*args.models, "ensemble (mean hip)", "ensemble (mean force in the step)"]
    ensemble = EnsembleForces([p.forces[args.scenario] for p in predictors])
    ade: dict[str, list] = {n: [] for n in names}
    fde: dict[str, list] = {n: [] for n in names}
    for trial in trials:
        hip_true = trial.positions[:, :, 0]  # the recorded hip, as hipADE scores it
        hips = []
        for p, forces in [*((p, None) for p in predictors), (predictors[0], ensemble)]:
            q, rod, height = p.rollout_trial(trial, forces)
            hips.append(
                pendulum_to_hip(np.asarray(q), np.asarray(rod), np.asarray(height)[:, None])
            )
        mixed = hips.pop()  # the force ensemble's, in the first set's physics
        for name, hip in zip(names, [*hips, np.mean(hips, axis=0), mixed], strict=True):
            err = np.linalg.norm(hip - hip_true, axis=-1)
            ade[name].append(err[:, 1:].ravel())
            fde[name].append(err[:, -1])
    print(f"{args.scenario} validation ({len(trials)} trials): hipADE m, hipFDE m")
    for name in names:
        print(f"  {name:40s} {np.concatenate(ade[name]).mean():.4f} "
              f"{np.concatenate(fde[name]).mean():.4f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
