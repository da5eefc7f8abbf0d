"""Random scenes (1–30 people, masses 40–120 kg, formations, headings, pushes, timings, frame
rates), within the scene limits (``scene.LIMITS``): the output is finite, bone lengths are
the people's own, nobody passes through anybody, and the same scene gives the same bits."""

import math

import numpy as np
import pytest

from ldp_core.predict import ScenePredictor
from ldp_core.scene import LIMITS, SUPPORTED_FPS, default_presets, load_scene
from ldp_core.skeleton import BONES


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


def random_scene(rng: np.random.Generator) -> dict:
    n = int(rng.integers(1, 31))
    fps = int(rng.choice(SUPPORTED_FPS))
    frames = int(rng.integers(20, 2 * fps))
    spots = []
    gap = max(0.35, LIMITS.min_hip_distance_m)
    while len(spots) < n:  # people at least 0.35 m apart in a random cluster
        p = rng.uniform(-0.3, 0.3, size=2) * math.sqrt(n) * 1.6 * gap / 0.35
        if all(np.hypot(*(p - q)) >= gap for q in spots):
            spots.append(p)
    people = [{"name": f"p{i}", "mass_kg": float(rng.uniform(40, min(150, LIMITS.max_mass_kg))),
               "pose": {"default": True, "height_m": float(rng.uniform(1.4, 1.8))},
               "position_m": [float(x), float(y)], "heading_deg": float(rng.uniform(-180, 180))}
              for i, (x, y) in enumerate(spots)]  # fmt: skip
    pushes = []
    for _ in range(int(rng.integers(0, 4))):
        start = int(rng.integers(0, frames - 1))
        dur = int(rng.integers(1, max(2, min(frames - start, fps // 2))))
        push = {"person": f"p{int(rng.integers(0, n))}", "start_frame": start,
                "duration_frames": min(dur, frames - start),
                "height_m": float(rng.uniform(0.9, 1.6))}  # fmt: skip
        if rng.random() < 0.5:
            push.update(preset=str(rng.choice(["weak", "medium", "strong"])),
                        direction_deg=float(rng.uniform(-180, 180)))  # fmt: skip
        else:
            push["force_N"] = [float(v) for v in rng.normal(0, 250, size=3)]
        pushes.append(push)
    return {"version": 1, "fps": fps, "frames": frames, "people": people,
            "pushes": _within_limits(people, pushes, fps)}  # fmt: skip


def _within_limits(people, pushes, fps) -> list:
    """The pushes, each at most at its person's head height, without those that would take
    a person's summed impulse past the limits (``load_scene`` refuses those scenes)."""
    presets = default_presets()
    budget = {p["name"]: 0.95 * min(LIMITS.max_delta_v_m_s * p["mass_kg"], LIMITS.max_impulse_ns)
              for p in people}  # fmt: skip
    head = {p["name"]: p["pose"]["height_m"] for p in people}
    kept = []
    for push in pushes:
        push["height_m"] = min(push["height_m"], 0.95 * head[push["person"]])
        seconds = push["duration_frames"] / fps
        if "preset" in push and "force_N" in presets:
            impulse = presets["force_N"][push["preset"]] * seconds
        elif "preset" in push:
            impulse = presets["impulse_Ns"][push["preset"]]
        else:
            impulse = float(np.linalg.norm(push["force_N"])) * seconds
        if impulse <= budget[push["person"]]:
            budget[push["person"]] -= impulse
            kept.append(push)
    return kept


@pytest.mark.parametrize("seed", range(8))
def test_random_scene(predictor, seed):
    scene = load_scene(random_scene(np.random.default_rng(seed)))
    pred = predictor.predict(scene)
    hips = []
    for person in scene.people:
        pos = pred.positions(person.name)
        assert pos.shape == (scene.frames, 22, 3) and np.all(np.isfinite(pos))
        bones = np.linalg.norm(
            pos[:, [c for _, c in BONES]] - pos[:, [p for p, _ in BONES]], axis=-1
        )
        own = np.linalg.norm(person.pose.offsets[1:], axis=-1)
        assert np.abs(bones - own).max() < 1e-9
        hips.append(pos[:, 0, :2])
    hips = np.stack(hips)
    if len(hips) > 1:
        d = np.linalg.norm(hips[:, None] - hips[None], axis=-1)
        d[np.arange(len(d)), np.arange(len(d))] = np.inf
        assert d.min() >= 0.15
    again = predictor.predict(scene)
    for name in scene.names:
        assert np.array_equal(pred.positions(name), again.positions(name))
