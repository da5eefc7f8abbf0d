"""Benchmark of the pictures of ``ldp predict --plot`` (``ldp_core/plots.py``): seconds to
draw and save ``forces.png`` and ``preview.png`` of a big scene. Prints the numbers.

By default the prediction is a stand-in (no model): N default bodies on a grid, every tenth
one pushed and walking 0.8 m along the push, forces as a box along the push — the drawing
cost depends only on the numbers of people, frames and pushes. ``--scene`` plots a real
prediction of a scene file instead (that prediction itself is not timed).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/bench/bench_plots.py --people 1000
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def synthetic_prediction(
    people: int = 1000,
    frames: int = 500,
    fps: int = 50,
    direction_deg: float = 90.0,
    pushed_every: int = 10,
    seed: int = 0,
):
    """A stand-in ``ldp_core.predict.Prediction`` (no model) of ``people`` default bodies
    0.6 m apart on a grid, random headings; every ``pushed_every``-th person gets a strong
    preset push towards ``direction_deg`` at frame 10 for 0.2 s and moves 0.8 m along it
    (smoothly, over 1 s); net and push forces: 300 N along the push while it lasts."""
    from ldp_core.bvh import Motion
    from ldp_core.predict import Prediction
    from ldp_core.scene import Person, Push, Scene, default_pose, place_pose
    from ldp_core.skeleton import FPS

    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(people))
    angle = math.radians(direction_deg)
    u = np.array([math.cos(angle), math.sin(angle), 0.0])
    start, duration = 10, max(1, round(0.2 * fps))
    steps = round(frames / fps * FPS)
    t = np.arange(frames) / fps
    ramp = np.clip((t - start / fps) / 1.0, 0.0, 1.0)
    ramp = 0.8 * ramp * ramp * (3 - 2 * ramp)
    body = default_pose()
    persons, pushes, motions = [], [], {}
    heading = rng.uniform(-math.pi, math.pi, people)
    forces = np.zeros((people, steps, 4))
    k0, k1 = start * FPS // fps, (start + duration) * FPS // fps
    for n in range(people):
        name = f"p{n:04d}"
        pose = place_pose(body, math.degrees(heading[n]), (0.6 * (n % side), 0.6 * (n // side)))
        persons.append(Person(name, 70.0, pose))
        root = np.repeat(pose.root_positions, frames, axis=0)
        if n % pushed_every == 0:
            pushes.append(Push(name, start, duration, height_m=1.2, preset="strong",
                               direction_deg=direction_deg))  # fmt: skip
            root = root + ramp[:, None] * u
            c, s = math.cos(-heading[n]), math.sin(-heading[n])
            forces[n, k0:k1, :2] = 300.0 * np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
        rotations = np.broadcast_to(pose.rotations, (frames, *pose.rotations.shape[1:]))
        motions[name] = Motion(pose.offsets, root, rotations, frame_time=1.0 / fps)
    scene = Scene(fps, frames, seed, None, tuple(persons), tuple(pushes))
    zeros = np.zeros((people, steps + 1, 4))
    return Prediction(
        scene=scene,
        motions=motions,
        heading=heading,
        q=zeros,
        qd=zeros,
        rod=np.ones((people, steps + 1)),
        cart_height=np.zeros(people),
        forces={"net": forces, "push": forces.copy()},
        protocol=False,
        model_id="stand-in",
    )


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--people", type=int, default=1000, help="people in the stand-in scene")
    parser.add_argument("--frames", type=int, default=500, help="frames of the stand-in scene")
    parser.add_argument("--fps", type=int, default=50, help="frame rate of the stand-in scene")
    parser.add_argument(
        "--direction-deg", type=float, default=90.0, help="push direction of the stand-in scene"
    )
    parser.add_argument(
        "--scene", type=Path, default=None,
        help="plot a real prediction of this scene file instead (shipped models/; slow)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None,
        help="folder for the two PNGs (default: a temporary folder, removed after)",
    )  # fmt: skip
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from ldp_core.plots import plot_forces, plot_preview

    if args.scene is not None:
        from ldp_core.predict import ScenePredictor
        from ldp_core.scene import load_scene

        prediction = ScenePredictor().predict(load_scene(args.scene))
    else:
        prediction = synthetic_prediction(args.people, args.frames, args.fps, args.direction_deg)
    people, frames = len(prediction.names), prediction.scene.frames
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        reports = []
        t0 = time.perf_counter()
        plot_forces(prediction, out / "forces.png")
        t1 = time.perf_counter()
        plot_preview(prediction, out / "preview.png", progress=lambda d, n: reports.append(d))
        t2 = time.perf_counter()
    print(f"{people} people, {frames} frames: forces.png {t1 - t0:.2f} s, "
          f"preview.png {t2 - t1:.2f} s ({len(reports)} progress reports)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
