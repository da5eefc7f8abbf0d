"""Validation numbers of the restoration networks alone (never touches the eval split).

    python scripts/studies/validate_restoration.py --data ../shared/data/fzj_push --models models/

For the validation trials carved from the training split (both scenarios), restores every
person from frame 0 with ``ldp_core.runtime.restoration.Restorer`` (onnxruntime), driven
by the recorded IPM states (``physics.inputs.trial_pendulum``), and prints the MPJPE (cm)
over frames 1 … T−1 of all people, for all joints, the lower body (hip + legs) and the
upper body (joints 1–13), next to the frozen first pose carried by the recorded hip. These
are the figures of ``docs/restoration.md`` ("same files through Restorer") and of the
training summary's ``stages.restoration.validation`` (the torch side). numpy +
onnxruntime only.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ldp_core.data import add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import one_line_errors
from ldp_core.kinematics import forward_kinematics
from ldp_core.physics.inputs import trial_pendulum
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.runtime.restoration import Restorer
from ldp_core.runtime.restoration_features import LOWER_JOINTS, UPPER_ROTATED
from ldp_core.training.splits import carve_validation

PARTS = {"all": list(range(22)), "lower": LOWER_JOINTS, "upper": UPPER_ROTATED}


def _first(motion):
    return type(motion)(
        motion.offsets, motion.root_positions[:1], motion.rotations[:1], motion.frame_time
    )


def errors(trials, restorer: Restorer) -> dict[str, np.ndarray]:
    """Per person-frame mean joint errors (m) ``{f"{kind}_{part}": (F,)}``, frames 1 … T−1."""
    out: dict[str, list] = {f"{k}_{p}": [] for k in ("restored", "frozen") for p in PARTS}
    for trial in trials:
        pend = trial_pendulum(trial)
        motions = restorer.restore(
            [_first(m) for m in trial.motions], pend.q, pend.rod_length, pend.cart_height
        )
        hip = pendulum_to_hip(pend.q, pend.rod_length, pend.cart_height[:, None])  # (N, T, 3)
        for n, (pred, true) in enumerate(zip(motions, trial.motions, strict=True)):
            restored = forward_kinematics(true.offsets, pred.root_positions, pred.rotations)
            root = hip[n] - true.offsets[0]
            still = np.repeat(true.rotations[:1], trial.num_frames, axis=0)
            frozen = forward_kinematics(true.offsets, root, still)
            for kind, positions in (("restored", restored), ("frozen", frozen)):
                gap = np.linalg.norm(positions[1:] - trial.positions[n, 1:], axis=-1)
                for part, joints in PARTS.items():
                    out[f"{kind}_{part}"].append(gap[:, joints].mean(-1))
    return {k: np.concatenate(v) for k, v in out.items()}


@one_line_errors("validate_restoration")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--models", default="models/", help="model folder (default: %(default)s)")
    args = parser.parse_args(argv)
    data = resolve_data_dir(args.data)
    restorer = Restorer.load(args.models)
    trials = []
    for scenario in ("single", "group"):
        trials += carve_validation(load_trials(data, scenario, "train"))[1]
    result = errors(trials, restorer)
    people = sum(t.num_people for t in trials)
    frames = len(result["restored_all"])
    print(f"{len(trials)} validation trials, {people} people, {frames} person-frames (GT IPM)")
    print(f"{'':28s}" + "".join(f"{p + ' cm':>10s}" for p in PARTS))
    for kind, title in (
        ("restored", "restoration (Restorer)"),
        ("frozen", "frozen pose on GT hip"),
    ):
        cells = "".join(f"{result[f'{kind}_{p}'].mean() * 100:10.2f}" for p in PARTS)
        print(f"{title:28s}{cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
