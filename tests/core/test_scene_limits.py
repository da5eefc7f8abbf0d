"""The physics limits of ``scene.LIMITS`` hold at their edges (issue 16, "limits that the
physics can actually honour, derived and documented"): a scene just inside each limit is
predicted with finite, bounded motion (the output guard of ``ldp predict``: no joint more
than 1 cm under the floor, no hip faster than 10 m/s), and the same scene just outside it
is refused at load with one line naming the field. The scenes are the hard cases of
``scripts/studies/derive_limits.py``: the back of a line of five at the closest spacing,
pushed with the whole allowed impulse."""

from __future__ import annotations

import pytest

from ldp_core.errors import SceneError
from ldp_core.predict import ScenePredictor
from ldp_core.predict_io import check_prediction
from ldp_core.scene import LIMITS, load_scene

INSIDE, OUTSIDE = 0.999, 1.01


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


def line(mass=75.0, spacing=None, impulse=None, frames=10, height=1.3, friction=None, n=5):
    """A line of ``n`` along +x, the back one (p0) pushed forward at frame 5 for ``frames``
    frames with ``impulse`` N·s (default: the most the limits allow for ``mass``)."""
    spacing = LIMITS.min_hip_distance_m * 1.001 if spacing is None else spacing
    if impulse is None:
        impulse = INSIDE * min(LIMITS.max_delta_v_m_s * mass, LIMITS.max_impulse_ns)
    people = [{"name": f"p{i}", "mass_kg": mass, "pose": "default",
               "position_m": [spacing * i, 0.0]} for i in range(n)]  # fmt: skip
    push = {"person": "p0", "start_frame": 5, "duration_frames": frames, "height_m": height,
            "force_N": [impulse * 60 / frames, 0.0, 0.0]}  # fmt: skip
    data = {"version": 1, "fps": 60, "frames": 120, "people": people, "pushes": [push]}
    if friction is not None:
        data["friction"] = friction
    return data


def refused(data, field: str, *words: str) -> None:
    with pytest.raises(SceneError) as err:
        load_scene(data)
    text = str(err.value)
    assert "\n" not in text and text.startswith("scene: ") and field in text, text
    for word in words:
        assert word in text, text


def bounded(predictor, data) -> None:
    check_prediction(predictor.predict(load_scene(data)))  # raises naming the person


INSIDE_CASES = {
    "lightest, at the closest spacing": line(mass=LIMITS.min_mass_kg * 1.001),
    "lightest, one frame at the head": line(
        mass=LIMITS.min_mass_kg * 1.001, frames=1, height=1.55
    ),  # fmt: skip
    "heaviest, the whole impulse": line(mass=LIMITS.max_mass_kg * INSIDE),
    "heaviest, the strongest force": line(
        mass=LIMITS.max_mass_kg * INSIDE, frames=1, n=1, impulse=INSIDE * LIMITS.max_force_n / 60
    ),  # fmt: skip
    "the lowest friction": line(
        mass=LIMITS.min_mass_kg * 1.001, friction=LIMITS.min_friction * 1.001
    ),  # fmt: skip
    "the highest friction": line(
        mass=LIMITS.min_mass_kg * 1.001,
        frames=1,
        height=1.55,
        friction=LIMITS.max_friction * INSIDE,
    ),  # fmt: skip
}


@pytest.mark.parametrize("case", list(INSIDE_CASES))
def test_a_scene_just_inside_the_limits_is_predicted_bounded(predictor, case):
    bounded(predictor, INSIDE_CASES[case])


def test_just_outside_each_limit_the_scene_is_refused_naming_the_field():
    light = LIMITS.min_mass_kg
    refused(line(mass=light * 0.99), "people[0].mass_kg", f">= {light:g}")
    refused(line(mass=LIMITS.max_mass_kg * OUTSIDE), "people[0].mass_kg")
    too_fast = OUTSIDE * LIMITS.max_delta_v_m_s * 40.0  # below the impulse limit
    assert too_fast < LIMITS.max_impulse_ns
    refused(line(mass=40.0, impulse=too_fast), "pushes[0]", "'p0'", "m/s")
    refused(line(mass=LIMITS.max_mass_kg * INSIDE, impulse=OUTSIDE * LIMITS.max_impulse_ns),
            "pushes[0]", "N·s")  # fmt: skip
    refused(line(mass=100.0, frames=1, impulse=OUTSIDE * LIMITS.max_force_n / 60),
            "pushes[0]")  # fmt: skip
    refused(line(spacing=LIMITS.min_hip_distance_m * 0.99), "people[1].position_m", "overlap")
    refused(line(friction=LIMITS.min_friction * 0.99), "friction", f">= {LIMITS.min_friction:g}")
    refused(line(friction=LIMITS.max_friction * OUTSIDE), "friction",
            f"<= {LIMITS.max_friction:g}")  # fmt: skip


def test_the_documented_limits_are_the_code_s():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "SCENES.md").read_text("utf-8")
    rows = {
        "body mass": f"{LIMITS.min_mass_kg:g}–{LIMITS.max_mass_kg:g} kg",
        "Σ impulse / mass": f"≤ {LIMITS.max_delta_v_m_s:g} m/s",
        "the same: Σ impulse": f"≤ {LIMITS.max_impulse_ns:g} N·s",
        "at once": f"≤ {LIMITS.max_force_n:g} N",
        "hips at frame 0": f"≥ {LIMITS.min_hip_distance_m:g} m apart",
        "floor friction": f"{LIMITS.min_friction:g}–{LIMITS.max_friction:g} N·s/m",
        "stature": f"{LIMITS.min_height_m:g}–{LIMITS.max_height_m:g} m",
    }
    table = [row for row in text.splitlines() if row.startswith("| ")]
    for what, bound in rows.items():
        assert any(what in row and bound in row for row in table), (what, bound)
