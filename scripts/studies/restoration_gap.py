"""Where the restoration error lives, on the validation trials (never the eval split).

    python scripts/studies/restoration_gap.py --data ../shared/data/fzj_push --models models/

Per scenario, over every predicted person-frame of the validation trials carved from the
training split, in cm: MPJPE and hipADE of the whole prediction; the body around the hip
(MPJPE of hip-relative joints) when restoration is driven by the IPM rollout, and when it
is driven by the recorded IPM; and the first pose's body held still around the hip.
"""

from __future__ import annotations

import argparse

import numpy as np

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.evaluate import prediction_positions
from ldp_core.metrics import around_hip_errors
from ldp_core.physics.inputs import trial_pendulum
from ldp_core.runtime.predictor import _first_frame, load_predictor
from ldp_core.training.splits import carve_validation


def _errors(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Mean joint error (m) per predicted person-frame (frame 0 excluded)."""
    return np.linalg.norm(pred[:, 1:] - true[:, 1:], axis=-1).mean(-1).ravel()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--models", default="models/", help="model folder (default: %(default)s)")
    parser.add_argument("--restoration", help="folder of other restoration networks to use")
    args = parser.parse_args(argv)
    data = resolve_data_dir(args.data)
    predictor = load_predictor(args.models, foot_contact=False, restoration=args.restoration)
    print("cm, no foot-contact cleanup; body = joints around the hip")
    print(f"{'scenario':8s} {'MPJPE':>7s} {'hipADE':>7s} {'body|rollout':>13s} "
          f"{'body|recorded':>14s} {'body frozen':>12s}")  # fmt: skip
    for scenario in ("single", "group"):
        trials = carve_validation(load_trials(data, scenario, "train"))[1]
        rows = {k: [] for k in ("mpjpe", "hip", "rollout", "recorded", "frozen")}
        for trial in trials:
            true = trial.positions
            pred = prediction_positions(trial, predictor.predict(trial))
            pend = trial_pendulum(trial)
            first = [_first_frame(m) for m in trial.motions]
            restored = predictor.restorer.restore(first, pend.q, pend.rod_length,
                                                  pend.cart_height)  # fmt: skip
            rec = prediction_positions(trial, restored)
            rows["mpjpe"].append(_errors(pred, true))
            rows["hip"].append(_errors(pred[:, :, :1], true[:, :, :1]))
            rows["rollout"].append(around_hip_errors(pred, true))
            rows["recorded"].append(around_hip_errors(rec, true))
            still = np.repeat(true[:, :1], true.shape[1], axis=1)
            rows["frozen"].append(around_hip_errors(still, true))
        m = {k: np.concatenate(v).mean() * 100 for k, v in rows.items()}
        print(f"{scenario:8s} {m['mpjpe']:7.2f} {m['hip']:7.2f} {m['rollout']:13.2f} "
              f"{m['recorded']:14.2f} {m['frozen']:12.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
