"""Validation numbers of the foot-contact cleanup (never touches the eval split).

    python scripts/validate_foot_contact.py --data ../shared/data/fzj_push --models models/

For both scenarios, predicts the validation trials carved from the training split once,
then prints MPJPE (cm), FSE (cm) and the ground truth's FSE (cm) without and with
``ldp_core.runtime.foot_contact.clean_foot_contacts`` (default thresholds).
"""

from __future__ import annotations

import argparse

from ldp_core.data import load_trials, resolve_data_dir
from ldp_core.evaluate import evaluate
from ldp_core.runtime.foot_contact import clean_foot_contacts
from ldp_core.runtime.predictor import load_predictor
from ldp_core.training.splits import carve_validation


class _Cached:
    """Replays stored predictions, optionally cleaned (so the model runs once per trial)."""

    def __init__(self, predictions: dict, clean: bool):
        self.predictions, self.clean = predictions, clean

    def predict(self, trial):
        motions = self.predictions[trial.name]
        return clean_foot_contacts(motions) if self.clean else motions


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None)
    parser.add_argument("--models", default="models/")
    args = parser.parse_args(argv)
    data = resolve_data_dir(args.data)
    predictor = load_predictor(args.models, foot_contact=False)
    print(f"{'scenario':8s} {'cleanup':8s} {'trials':>6s} {'MPJPE cm':>9s} {'FSE cm':>8s} "
          f"{'GT FSE cm':>9s} {'MBLE m':>8s}")  # fmt: skip
    for scenario in ("single", "group"):
        trials = carve_validation(load_trials(data, scenario, "train"))[1]
        cached = {t.name: predictor.predict(t) for t in trials}
        for clean in (False, True):
            m = evaluate(trials, _Cached(cached, clean))["metrics"]
            print(f"{scenario:8s} {'on' if clean else 'off':8s} {len(trials):6d} "
                  f"{m['mpjpe'] * 100:9.3f} {m['fse']:8.4f} {m['fse_ground_truth']:9.4f} "
                  f"{m['mble']:8.1e}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
