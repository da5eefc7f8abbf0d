"""Why the artist dynamics are what they are: the alternatives, measured on the shipped models.

Runs the IPM rollout (no restoration) of ``ldp_core.predict`` with the artist switches and
with one switch changed at a time, on (1) one 75 kg person (the built-in body) pushed from
behind or from the side at 1.3 m for 0.2 s with impulses ×1.5 apart and (2) ten people
0.4 m apart pushed at the back. Prints tables and writes ``docs/dynamics_study.json``; the
numbers in docs/SCENES.md ("Dynamics") come from here.

Usage: ``.venv/bin/python scripts/studies/dynamics_study.py [--models models/]
[--out docs/dynamics_study.json]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

from ldp_core import plausibility as pl
from ldp_core.physics.frames import state_in_frame
from ldp_core.physics.mapping import pendulum_to_hip
from ldp_core.predict import ARTIST_SWITCHES, ScenePredictor
from ldp_core.scene import load_scene

VARIANTS = {
    "artist (shipped)": {},
    "+ learned LSTM self-force": {"learned_self_force": True},
    "+ learned interaction MLP": {"learned_interaction": True},
    "repulsion gated on the neighbour's speed (dataset rule)": {"symmetric_repulsion": False},
    "no analytic repulsion": {"use_repulsion": False},
}
IMPULSES = [3.0 * 1.5**k for k in range(10)]
FRAMES = 600  # 10 s


def hip_paths(predictor, scene, changes):
    base = predictor.physics
    predictor.physics = lambda s, protocol, friction: dataclasses.replace(
        base(s, protocol, friction), **changes
    )
    try:
        out, heading, height, _ = predictor.simulate(load_scene(scene))
    finally:
        predictor.physics = base
    psi = heading[:, None] + 0 * out.q[0][..., 0]
    q, _ = state_in_frame(out.q[0], out.qd[0], psi, 0 * psi)
    return pendulum_to_hip(q, out.rod[0], height[:, None])


def summarise(hips, start_step):
    travel = np.linalg.norm(hips[:, -1, :2] - hips[:, 0, :2], axis=-1)
    speed = np.linalg.norm(np.diff(hips[..., :2], axis=1), axis=-1) * 60
    rest = []
    for s in speed:
        moving = np.flatnonzero(s >= 0.05)
        rest.append(
            0.0
            if moving.size == 0
            else (moving[-1] + 1 - start_step) / 60
            if moving[-1] < len(s) - 1
            else math.inf
        )
    d = np.linalg.norm(hips[:, None, :, :2] - hips[None, :, :, :2], axis=-1)
    d[np.arange(len(d)), np.arange(len(d))] = np.inf
    return {
        "travel_m": travel.round(3).tolist(),
        "end_speed_m_s": speed[:, -1].round(3).tolist(),
        "rest_after_push_s": [round(r, 2) for r in rest],
        "min_hip_distance_m": round(float(d.min()), 3) if len(d) > 1 else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--models", default=None, help="model folder (default: the shipped models/)"
    )
    parser.add_argument(
        "--out", default="docs/dynamics_study.json", help="JSON file (default: %(default)s)"
    )
    args = parser.parse_args()
    predictor = ScenePredictor(args.models, foot_contact=False)
    push_end = pl.PUSH_START + pl.PUSH_FRAMES
    record = {
        "artist_switches": ARTIST_SWITCHES,
        "impulses_Ns": IMPULSES,
        "single": {},
        "line10": {},
    }
    for name in ("artist (shipped)", "+ learned LSTM self-force"):
        for side, direction in (("behind", 0.0), ("side", 90.0)):
            rows = []
            for j in IMPULSES:
                scene = pl.single_push_scene(j, direction_deg=direction, frames=FRAMES)
                hips = hip_paths(predictor, scene, VARIANTS[name])
                s = summarise(hips, push_end)
                disp = hips[0, -1, :2] - hips[0, 0, :2]
                s["direction_error_deg"] = round(
                    pl.angle_error(math.degrees(math.atan2(disp[1], disp[0])), direction), 1
                )
                rows.append(s)
            record["single"][f"{name} | {side}"] = rows
            print(
                f"\n{name}, push from {side}: impulse N·s → travel m (end speed m/s, "
                "direction error °)"
            )
            for j, s in zip(IMPULSES, rows, strict=True):
                print(
                    f"  {j:6.1f} → {s['travel_m'][0]:6.2f} ({s['end_speed_m_s'][0]:.2f}, "
                    f"{s['direction_error_deg']:.0f})"
                )
    line = pl.line_scene(count=10, spacing=0.4, impulse=71.0, frames=FRAMES)
    print("\nten people 0.4 m apart, 71 N·s at the back (10 s):")
    for name, changes in VARIANTS.items():
        s = summarise(hip_paths(predictor, line, changes), push_end)
        record["line10"][name] = s
        print(
            f"  {name}: travel {s['travel_m']}, rest after push {s['rest_after_push_s']}, "
            f"min hip distance {s['min_hip_distance_m']}"
        )
    with open(args.out, "w") as f:
        json.dump(pl.strict_json(record), f, indent=1, default=float, allow_nan=False)
        f.write("\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
