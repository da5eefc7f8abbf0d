"""The benchmark crowd: a synthetic formation of N people as a scene dict.

Rows along +x, people 0.4 m apart, rows 0.55 m apart, ±3 cm and ±10° jitter, 60–90 kg, one
person in 40 pushed forward from the back of a row (medium and strong presets) — the crowd
of the speed and scale benchmarks (``scripts/bench/bench.py``, ``bench_ray.py``;
docs/PERFORMANCE.md, docs/SCALING.md) and of the tests that need many people. The same
``(people, frames, seed)`` always gives the same scene.
"""

from __future__ import annotations

import math

import numpy as np


def crowd_scene(people: int, frames: int, seed: int = 0) -> dict:
    """The benchmark formation of ``people`` people over ``frames`` frames at 60 fps as a scene
    dict (version 1; see the module docstring), reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    cols = max(1, math.ceil(math.sqrt(people * 0.55 / 0.4)))
    rows = []
    for k in range(people):
        r, c = divmod(k, cols)
        rows.append({
            "name": f"p{k:05d}", "mass_kg": round(float(rng.uniform(60, 90)), 2),
            "pose": "default", "heading_deg": round(float(rng.uniform(-10, 10)), 3),
            "position_m": [round(c * 0.4 + float(rng.uniform(-0.03, 0.03)), 4),
                           round(r * 0.55 + float(rng.uniform(-0.03, 0.03)), 4)],
        })  # fmt: skip
    pushed = [k for k in range(0, people, cols)][: max(1, people // 40)]
    pushes = [
        {"person": f"p{k:05d}", "start_frame": min(10 + (i * 7) % 40, max(0, frames - 11)),
         "duration_frames": min(10, frames - 1), "preset": ("medium", "strong")[i % 2],
         "direction_deg": 0.0}
        for i, k in enumerate(pushed)
    ]  # fmt: skip
    return {"version": 1, "fps": 60, "frames": frames, "people": rows, "pushes": pushes}
