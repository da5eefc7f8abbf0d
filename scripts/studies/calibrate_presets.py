"""Calibrate the weak / medium / strong push presets on the training split.

For each push label, the data's target is the median hip displacement of the pushed
person 0.65 s (frame 39) after the start of the recording, over the training-split
single-person trials of that label. A preset is an impulse (N·s): the script finds, by
bisection, the impulse whose median displacement at 0.65 s — over the first poses and
masses of all training-split single trials, each pushed from behind (along its own facing)
at 1.3 m over 12 frames at 60 fps from frame 0, simulated with the artist dynamics of
``ldp_core.predict`` — equals the target. Writes ``ldp_core/assets/presets.json``.

Usage: ``python scripts/studies/calibrate_presets.py [--data DIR] [--models models/]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from ldp_core.data import add_data_argument, load_trials
from ldp_core.kinematics import motion_positions
from ldp_core.physics.frames import heading_from_pose, state_in_frame
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.predict import PRESETS_FILE, ScenePredictor
from ldp_core.provenance import script_command
from ldp_core.scene import PRESETS, load_scene

FRAME = 39  # 0.65 s at 60 Hz
DURATION = 12  # frames at 60 fps (0.2 s)
HEIGHT = 1.3


def data_targets(trials) -> dict:
    out = {}
    for label in PRESETS:
        disp = [
            np.linalg.norm(t.positions[0, FRAME, 0, :2] - t.positions[0, 0, 0, :2])
            for t in trials
            if t.push_label == label and t.num_frames > FRAME
        ]
        out[label] = {"median_m": float(np.median(disp)), "trials": len(disp)}
    return out


def displacement(predictor, trials, impulse: float) -> float:
    force = impulse / (DURATION / 60)
    disp = []
    for t in trials:
        pose = t.motions[0]
        psi = float(heading_from_pose(motion_positions(pose)[0]))
        f = [force * math.cos(psi), force * math.sin(psi), 0.0]
        scene = load_scene(
            {
                "version": 1,
                "fps": 60,
                "frames": FRAME + 1,
                "people": [{"name": "p", "mass_kg": float(t.masses[0]), "pose": pose}],
                "pushes": [
                    {
                        "person": "p",
                        "start_frame": 0,
                        "duration_frames": DURATION,
                        "force_N": f,
                        "height_m": HEIGHT,
                    }
                ],
            }
        )
        out, heading, height, _ = predictor.simulate(scene)
        psi_a = heading[:, None] + 0 * out.q[0][..., 0]
        q, _ = state_in_frame(out.q[0], out.qd[0], psi_a, 0 * psi_a)
        hip = pendulum_to_hip(q, out.rod[0], height[:, None])[0]
        disp.append(np.linalg.norm(hip[FRAME, :2] - hip[0, :2]))
    return float(np.median(disp))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--models", default=None, help="model folder (default: models/)")
    args = parser.parse_args()
    trials = load_trials(args.data, "single", "train")
    targets = data_targets(trials)
    predictor = ScenePredictor(args.models, foot_contact=False)
    impulses, reached = {}, {}
    for label in PRESETS:
        lo, hi = 0.5, 400.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if displacement(predictor, trials, mid) < targets[label]["median_m"]:
                lo = mid
            else:
                hi = mid
        impulses[label] = round(0.5 * (lo + hi), 2)
        reached[label] = round(displacement(predictor, trials, impulses[label]), 4)
        print(
            f"{label}: data median {targets[label]['median_m']:.3f} m at 0.65 s "
            f"({targets[label]['trials']} trials) -> impulse {impulses[label]} N·s "
            f"(median displacement {reached[label]} m over {len(trials)} poses)"
        )
    PRESETS_FILE.write_text(
        json.dumps(
            {
                "impulse_Ns": impulses,
                "data_median_displacement_m": {
                    k: round(v["median_m"], 4) for k, v in targets.items()
                },
                "model_median_displacement_m": reached,
                "calibration": {
                    "frame": FRAME,
                    "duration_frames_60fps": DURATION,
                    "height_m": HEIGHT,
                    "poses": len(trials),
                    "split": "train",
                    "model": predictor.model_id,
                    "command": script_command(__file__, sys.argv[1:]),
                },
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {PRESETS_FILE}")


if __name__ == "__main__":
    main()
