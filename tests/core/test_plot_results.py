"""scripts/reports/plot_results.py: trial choice and the pictures, from stand-in predictions.

The drawing tests need matplotlib (the ``plots`` extra) and skip without it; no model is
needed: the "prediction" is the recording moved 10 cm forward, with a made-up force.
"""

from pathlib import Path

import numpy as np
import pytest

from ldp_core.errors import LDPError
from ldp_core.physics.mapping import skeleton_to_pendulum

from ._synthetic import load_script, synthetic_trial

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "reports" / "plot_results.py"


@pytest.fixture(scope="module")
def plots():
    return load_script("reports/plot_results")


def _stand_in_prediction(trial):
    positions = np.array(trial.positions)
    positions[:, 1:, :, 0] += 0.1
    pend = skeleton_to_pendulum(positions)
    force = np.zeros((trial.num_people, trial.num_frames - 1, 4))
    force[0, :, 0] = np.linspace(300.0, 0.0, trial.num_frames - 1)
    return {"q": pend.q, "rod": pend.rod_length, "force": force, "positions": positions}


@pytest.mark.data
def test_default_trials_are_one_per_push_label_and_a_group_row(plots, data_dir):
    from ldp_core.data import load_trials

    single, group = load_trials(data_dir, "single", "eval"), load_trials(data_dir, "group", "eval")
    chosen = plots.choose_trials(single, group)
    assert [t.push_label for t in chosen[:3]] == ["weak", "medium", "strong"]
    assert chosen[3].scenario == "group" and chosen[3].setting.startswith("row")
    named = plots.choose_trials(single, group, ["group/wait_2/0"])
    assert [t.name for t in named] == ["group/wait_2/0"]
    with pytest.raises(LDPError, match=r"not eval trials: \['group/row_1/99'\]"):
        plots.choose_trials(single, group, ["group/row_1/99"])


def test_pictures_are_written_and_captioned(plots, tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(7)
    single = synthetic_trial(rng, people=1, frames=30, name="single/X01/trial_w")
    group = synthetic_trial(rng, people=3, frames=30, name="group/row_1/1")
    trials = [single, group]
    preds = [_stand_in_prediction(t) for t in trials]
    caption = plots.plot_trajectories(plt, trials, preds, tmp_path / "trajectories.png")
    assert "single/X01/trial_w, group/row_1/1" in caption and "frozen pose" in caption
    caption = plots.plot_skeletons(plt, group, preds[1], 10, tmp_path / "skeletons.png")
    assert "every person" in caption and "frames 0, 10, 20, 29." in caption
    caption = plots.plot_forces(plt, group, preds[1], tmp_path / "forces.png")
    assert "x component in N and θ component in N·m" in caption
    for name in ("trajectories.png", "skeletons.png", "forces.png"):
        image = matplotlib.image.imread(tmp_path / name)
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert image[..., :3].std() > 0.05  # not a blank canvas
    assert not plt.get_fignums()  # every figure was closed
