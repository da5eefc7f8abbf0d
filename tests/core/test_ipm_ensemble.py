"""``runtime.ipm_forces.EnsembleForces``: IPM seeds averaged inside the step."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ldp_core.physics.inputs import batch_trials
from ldp_core.physics.rollout import rollout
from ldp_core.runtime.ipm_forces import EnsembleForces
from ldp_core.runtime.predictor import load_predictor

from ._synthetic import synthetic_trial


@pytest.fixture(scope="module")
def predictor():
    return load_predictor(Path(__file__).resolve().parents[2] / "models", foot_contact=False)


@pytest.mark.parametrize("scenario", ["single", "group"])
def test_an_ensemble_of_one_set_twice_is_that_set(predictor, scenario):
    trial = synthetic_trial(np.random.default_rng(3), people=1 if scenario == "single" else 3,
                            frames=30, name=f"{scenario}/s/0")  # fmt: skip
    batch = batch_trials([dataclasses.replace(trial, scenario=scenario)])
    member = predictor.forces[scenario]
    physics = predictor.physics(scenario)
    one = rollout(batch.inputs, 29, member, physics)
    two = rollout(batch.inputs, 29, EnsembleForces([member, member]), physics)
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_array_equal(one.rod, two.rod)


def test_the_state_keeps_one_row_per_person_and_each_member_its_own(predictor):
    member = predictor.forces["single"]
    ens = EnsembleForces([member, member, member])
    h, c = ens.initial_hidden(None, (2, 5))
    assert h.shape == c.shape == (10, 3 * member.hidden)
    features = np.random.default_rng(0).normal(size=(2, 5, 7)).astype(np.float32)
    force, (h1, c1) = ens.self_force(features, (h, c))
    alone, (ha, _) = member.self_force(features, member.initial_hidden(None, (2, 5)))
    np.testing.assert_allclose(force, alone, rtol=1e-6, atol=1e-9)
    for part in np.split(h1, 3, axis=-1):
        np.testing.assert_array_equal(part, ha)


def test_an_empty_ensemble_is_refused():
    with pytest.raises(ValueError, match="at least one"):
        EnsembleForces([])
