"""scripts/studies/step_timing.py: the planner recorder finds the trigger crossing of every
planned step and leaves the planner as it was."""

from __future__ import annotations

import numpy as np

from ldp_core.predict import ScenePredictor
from ldp_core.runtime import body_stage, steps

from ._synthetic import load_script

timing = load_script("studies/step_timing")


def test_every_step_has_its_trigger_crossing_and_the_planner_is_restored(capsys):
    planner, crossing = body_stage.plan_feet, steps._first_crossing
    predictor = ScenePredictor()
    pos, people = timing.run(predictor, 0.0)
    assert body_stage.plan_feet is planner and steps._first_crossing is crossing
    assert pos.shape[0] == len(people) == 5
    planned = [s for p in people for s in p["plan"].steps]
    assert planned, "the pushed line steps"
    for person in people:
        for step in person["plan"].steps:
            values, t_from, t = timing._crossing(person, step)
            k = int(t)
            # a sign change between two frames, or a trigger already on when the foot is free
            assert values[k] <= 0.0 < values[k + 1] or abs(t - t_from) < 1e-9
    again, _ = timing.run(predictor, 0.0)
    np.testing.assert_array_equal(again, pos)  # recording changes nothing
    assert timing.main(["--person", "0"]) == 0
    out = capsys.readouterr().out
    assert "person 0: hip" in out and "lift-off" in out
