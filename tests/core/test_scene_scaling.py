"""A large scene loads in time linear in its people and pushes (issue 16: "524k people still
loading after 500 s"): the push-height check found each pushed person by a search of all
people (100,000 people pushed five times each: 575 s to load, 30 s of it for 20,000 people
pushed once each), and it still refuses the first push above its person's head."""

from __future__ import annotations

import time

import pytest

from ldp_core.errors import SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.scene import Person, Push, _check_push_heights, default_pose


def crowd(n: int):
    pose = default_pose()
    people = tuple(Person(f"p{i}", 70.0, pose) for i in range(n))
    pushes = tuple(Push(f"p{n - 1 - i}", 1, 5, force_N=[100.0, 0, 0], height_m=1.3)
                   for i in range(n))  # fmt: skip
    return people, pushes


def test_the_push_height_check_is_linear_in_the_pushed_people():
    people, pushes = crowd(20_000)
    start = time.perf_counter()
    _check_push_heights(people, pushes)
    assert time.perf_counter() - start < 3.0  # the search per pushed person: 10-30 s


def test_the_first_push_above_its_person_s_head_is_refused():
    people, pushes = crowd(3000)
    head = float(motion_positions(people[0].pose)[0, 5, 2])
    bad = list(pushes)
    bad[1700] = Push("p5", 1, 5, force_N=[100.0, 0, 0], height_m=head + 0.01)
    bad[2500] = Push("p9", 1, 5, force_N=[100.0, 0, 0], height_m=head + 0.5)
    with pytest.raises(SceneError) as err:
        _check_push_heights(people, tuple(bad))
    text = str(err.value)
    assert text.startswith("scene: pushes[1700].height_m") and "'p5'" in text, text
    assert f"head joint ({head:.2f} m)" in text, text
    at_head = list(pushes)
    at_head[3] = Push("p5", 1, 5, force_N=[100.0, 0, 0], height_m=head)
    _check_push_heights(people, tuple(at_head))  # at the head is on the body
