"""Plausibility checks of artist-scene predictions (the criteria of docs/SCENES.md, "Dynamics").

Each function builds its own scenes (poses: the built-in body or training-split frames),
predicts them and returns plain numbers, so that ``tests/core/test_plausibility.py``
asserts the criteria and ``scripts/reports/plausibility_report.py`` prints and records them.
Units: m, s, N, N·s, degrees.
"""

from __future__ import annotations

import math

import numpy as np

from .predict import ScenePredictor
from .scene import load_scene
from .skeleton import TOES

PUSH_FRAMES = 12  # 0.2 s at 60 fps
PUSH_START = 10
HEIGHT = 1.3


def _person(name, x=0.0, y=0.0, heading=0.0, mass=75.0, pose="default"):
    return {
        "name": name,
        "mass_kg": mass,
        "pose": pose,
        "position_m": [x, y],
        "heading_deg": heading,
    }


def single_push_scene(
    impulse, direction_deg=0.0, heading_deg=0.0, mass=75.0, frames=360, pose="default", fps=60
):
    """One person pushed at frame 10 for 0.2 s with ``impulse`` N·s towards ``direction_deg``."""
    force = impulse / (PUSH_FRAMES / 60)
    a = math.radians(direction_deg)
    return {
        "version": 1,
        "fps": fps,
        "frames": frames,
        "people": [_person("p", heading=heading_deg, mass=mass, pose=pose)],
        "pushes": [
            {
                "person": "p",
                "start_frame": PUSH_START * fps // 60,
                "duration_frames": PUSH_FRAMES * fps // 60,
                "force_N": [force * math.cos(a), force * math.sin(a), 0.0],
                "height_m": HEIGHT,
            }
        ],
    }


def preset_impulses(predictor: ScenePredictor) -> dict:
    """Impulse (N·s) of each preset over the criteria's 0.2 s push: the model set's force
    level (artist stage) × 0.2 s, or for a set without it the impulse of presets.json."""
    from .predict import load_presets

    presets = predictor.presets()
    if "force_N" in presets:
        return {k: f * PUSH_FRAMES / 60 for k, f in presets["force_N"].items()}
    return load_presets()["impulse_Ns"]


def motion_stats(prediction, name="p"):
    """Travel, direction, time to rest after the last push, lean change and final toe
    speed of one person of a prediction."""
    n = prediction.names.index(name)
    hips = prediction.hip_path()[n]
    speed = np.linalg.norm(np.diff(hips[:, :2], axis=0), axis=1) * 60
    pushes = [p for p in prediction.scene.pushes if p.person == name]
    end = (
        max(-(-(p.start_frame + p.duration_frames) * 60 // prediction.scene.fps) for p in pushes)
        if pushes
        else 0
    )
    moving = np.flatnonzero(speed >= 0.05)
    rest = 0.0 if moving.size == 0 else (moving[-1] + 1 - end) / 60
    still_at_end = moving.size == 0 or moving[-1] < len(speed) - 1
    travel = hips[-1, :2] - hips[0, :2]
    pos = prediction.positions(name)
    toe = pos[:, list(TOES), :2]
    tail = max(2, prediction.scene.fps // 2)
    toe_speed = np.linalg.norm(np.diff(toe[-tail:], axis=0), axis=-1).max() * prediction.scene.fps
    q = prediction.q[n]
    return {
        "travel_m": float(np.linalg.norm(travel)),
        "direction_deg": math.degrees(math.atan2(travel[1], travel[0])),
        "rest_s": float(rest) if still_at_end else math.inf,
        "lean_change_rad": float(np.abs(q[-1, 2:] - q[0, 2:]).max()),
        "final_toe_speed_m_s": float(toe_speed),
        "hip_0_65_m": float(
            np.linalg.norm(hips[min(PUSH_START + 39, len(hips) - 1), :2] - hips[0, :2])
        ),
    }


def angle_error(a_deg: float, b_deg: float) -> float:
    """Smallest absolute difference of two angles (deg)."""
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0)


def force_sweep(
    predictor: ScenePredictor, impulses, direction_deg=0.0, heading_deg=0.0, mass=75.0, frames=360
):
    """motion_stats for each impulse (N·s) of a sweep."""
    return [
        motion_stats(
            predictor.predict(
                load_scene(single_push_scene(j, direction_deg, heading_deg, mass, frames))
            )
        )
        for j in impulses
    ]


def sweep_smoothness(stats) -> dict:
    """Worst monotonicity drop (m) and worst growth ratio of travel between sweep steps."""
    travel = np.array([s["travel_m"] for s in stats])
    drops = np.maximum(0.0, travel[:-1] - travel[1:])
    growth = (travel[1:] - 0.03) / np.maximum(travel[:-1], 1e-9)
    return {
        "max_drop_m": float(drops.max(initial=0.0)),
        "max_growth": float(growth.max(initial=0.0)),
    }


def rotated_scene(scene: dict, angle_deg: float) -> dict:
    """The same scene turned by ``angle_deg`` about the vertical through the origin."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    out = dict(scene)
    out["people"] = []
    for p in scene["people"]:
        x, y = p["position_m"]
        q = dict(p)
        q["position_m"] = [c * x - s * y, s * x + c * y]
        q["heading_deg"] = p.get("heading_deg", 0.0) + angle_deg
        out["people"].append(q)
    out["pushes"] = []
    for push in scene["pushes"]:
        q = dict(push)
        if "force_N" in q:
            fx, fy, fz = q["force_N"]
            q["force_N"] = [c * fx - s * fy, s * fx + c * fy, fz]
        if "direction_deg" in q or "preset" in q:
            q["direction_deg"] = q.get("direction_deg", 0.0) + angle_deg
        out["pushes"].append(q)
    return out


def equivariance_error(predictor: ScenePredictor, scene: dict, angle_deg: float) -> float:
    """Max joint distance (m) between the rotated motion of ``scene`` and the motion of
    the rotated scene, over all people and frames."""
    a = predictor.predict(load_scene(scene))
    b = predictor.predict(load_scene(rotated_scene(scene, angle_deg)))
    t = math.radians(angle_deg)
    rot = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
    return max(float(np.abs(a.positions(n) @ rot.T - b.positions(n)).max()) for n in a.names)


def line_scene(count=10, spacing=0.4, impulse=60.0, frames=360) -> dict:
    """``count`` people in a line along +x facing +x, the back one pushed from behind."""
    force = impulse / (PUSH_FRAMES / 60)
    return {
        "version": 1,
        "fps": 60,
        "frames": frames,
        "people": [_person(f"p{i}", spacing * i, 0.0, mass=60 + 5 * (i % 5)) for i in range(count)],
        "pushes": [
            {
                "person": "p0",
                "start_frame": PUSH_START,
                "duration_frames": PUSH_FRAMES,
                "force_N": [force, 0.0, 0.0],
                "height_m": HEIGHT,
            }
        ],
    }


def min_hip_distance(prediction) -> float:
    """Smallest horizontal distance (m) between two people's hips over the shot."""
    hips = np.stack([prediction.positions(n)[:, 0, :2] for n in prediction.names])
    d = np.linalg.norm(hips[:, None] - hips[None], axis=-1)
    d[np.arange(len(d)), np.arange(len(d))] = np.inf
    return float(d.min())


def bystander_drift(prediction, names) -> float:
    """Max distance (m) any joint of the named people moves from frame 0."""
    return max(
        float(np.linalg.norm(prediction.positions(n) - prediction.positions(n)[:1], axis=-1).max())
        for n in names
    )


def strict_json(value):
    """A record with inf / nan (e.g. never at rest) replaced by None, so that it can be
    written as strict JSON."""
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
