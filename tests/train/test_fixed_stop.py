"""The single-person IPM's fixed stop and weight average (``IPMTrainConfig.stop_iteration``,
``average_from``): the recipe that fits every training trial (docs/TRAINING.md)."""

import copy

import pytest

torch = pytest.importorskip("torch")

from ldp_core.data import load_trials  # noqa: E402
from ldp_core.training.ipm_model import IPMNetConfig, IPMNets  # noqa: E402
from ldp_core.training.pipeline import SINGLE_PHYSICS  # noqa: E402
from ldp_core.training.train_ipm import IPMTrainConfig, train_rollouts  # noqa: E402

pytestmark = [pytest.mark.data, pytest.mark.torch]
NETS = IPMNetConfig(lstm_hidden=8, rod_hidden=8, interaction_hidden=(8, 8))


@pytest.fixture(scope="module")
def trials(data_dir):
    return load_trials(data_dir, "single", "train")[:3]


def _config(**kw):
    return IPMTrainConfig(iterations=6, horizons=(8,), validate_every=2, batch_size=3,
                          lr=1e-2, physics=SINGLE_PHYSICS, **kw)  # fmt: skip


def _train(trials, val, cfg, log=lambda m: None):
    torch.manual_seed(0)
    nets = IPMNets(NETS)
    history = train_rollouts(nets, trials, val, cfg, log=log)
    return nets, history


def test_a_fixed_stop_keeps_that_iteration_and_needs_no_validation(trials):
    nets, history = _train(trials, [], _config(stop_iteration=4))
    assert history["best_iteration"] == 4 and len(history["loss"]) == 4
    assert history["val_hip"] == []
    # With validation trials the stop is the same: validation is only logged, not chosen on.
    logged, history = _train(trials, trials[:1], _config(stop_iteration=4))
    assert [it for it, _ in history["val_hip"]] == [0, 2, 4]
    for key, value in nets.state_dict().items():
        assert torch.equal(value, logged.state_dict()[key]), key


def test_without_a_stop_validation_trials_are_required(trials):
    with pytest.raises(ValueError, match="validation trials"):
        _train(trials, [], _config())


def test_the_average_is_the_mean_of_the_weights_after_each_iteration(trials):
    snapshots = []
    cfg = _config(stop_iteration=5, average_from=3)
    for stop in (3, 4, 5):  # the weights after iterations 3, 4, 5 of the same run
        nets, _ = _train(trials, [], _config(stop_iteration=stop))
        snapshots.append(copy.deepcopy(nets.state_dict()))
    averaged, history = _train(trials, [], cfg)
    assert history["best_iteration"] == 5
    for key, value in averaged.state_dict().items():
        if value.is_floating_point():
            mean = sum(s[key] for s in snapshots) / 3
            torch.testing.assert_close(value, mean, rtol=1e-5, atol=1e-6)
    last = snapshots[-1]
    assert any(not torch.equal(v, last[k]) for k, v in averaged.state_dict().items())


@pytest.mark.parametrize(("kw", "match"), [({"stop_iteration": 7}, "stop iteration"),
                                           ({"average_from": 2}, "averaging")])  # fmt: skip
def test_bad_schedules_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        _config(**kw)
