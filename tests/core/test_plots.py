"""ldp_core/plots.py: the pictures of ``ldp predict --plot`` (forces.png, preview.png).

Stand-in predictions (``scripts/bench/bench_plots.py``, no model): default bodies, the pushed ones
moving 0.8 m along the push. Needs matplotlib (the ``plots`` extra); skips without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ldp_core.skeleton import BONES

from ._synthetic import load_script

pytest.importorskip("matplotlib")

from ldp_core import plots  # noqa: E402


@pytest.fixture(scope="module")
def bench():
    return load_script("bench/bench_plots")


def _close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_the_chains_draw_every_bone_once():
    drawn = sorted(
        (a, b) for chain in plots._CHAINS for a, b in zip(chain[:-1], chain[1:], strict=True)
    )
    assert drawn == sorted(BONES)


def test_preview_of_a_crowd_is_one_line_per_view_and_snapshot(bench):
    pred = bench.synthetic_prediction(people=300, frames=60, fps=30)
    fig, (top, side) = plots.preview_figure(pred)
    snapshots = len(plots._picks(60))
    assert snapshots == 6
    assert len(top.lines) == snapshots + 1  # + the hip paths
    assert len(side.lines) == snapshots
    assert len(top.collections) <= 1 and len(side.collections) == 0  # the push arrows
    assert len(top.texts) == plots.LABELLED
    # every person's 21 bones are in each snapshot's line: 5 chains, 21 + 5 vertices
    # and one NaN gap after each chain
    assert len(side.lines[0].get_xdata()) == 300 * (21 + 5 + 5)
    _close(fig)


@pytest.mark.parametrize("direction", [90.0, -30.0, 180.0])
def test_side_view_is_drawn_across_the_push(bench, direction):
    pred = bench.synthetic_prediction(people=1, frames=60, fps=30, direction_deg=direction)
    u = plots.push_direction(pred)
    assert u == pytest.approx(
        [math.cos(math.radians(direction)), math.sin(math.radians(direction))]
    )
    fig, (_, side) = plots.preview_figure(pred)
    first, last = (np.nanmean(side.lines[k].get_xdata()) for k in (0, -1))
    # the person moved 0.8 m along the push: the side view shows all of it
    assert last - first == pytest.approx(0.8, abs=0.02)
    assert "across the push" in side.get_title()
    _close(fig)


def test_push_direction_without_rollout_forces_or_pushes(bench):
    pred = bench.synthetic_prediction(people=2, frames=30, fps=30, direction_deg=135.0)
    no_push_force = type(pred)(**{**pred.__dict__, "forces": {"net": pred.forces["net"]}})
    assert plots.push_direction(no_push_force) == pytest.approx([-(0.5**0.5), 0.5**0.5])
    scene = pred.scene
    unpushed = type(scene)(**{**scene.__dict__, "pushes": ()})
    calm = {"net": 0 * pred.forces["net"]}
    still = type(pred)(**{**pred.__dict__, "scene": unpushed, "forces": calm})
    assert plots.push_direction(still) == pytest.approx([1.0, 0.0])


def test_forces_are_plotted_along_the_push_whatever_the_heading(bench):
    # four people, random headings, all pushed from the side (+y, world): 300 N along the
    # push, in each person's own frame a different mix of forward and sideways force
    pred = bench.synthetic_prediction(people=4, frames=60, fps=30, pushed_every=1)
    assert np.ptp(pred.heading) > 1.0
    assert np.abs(pred.forces["net"][..., 0]).max() < 299  # not all forward in own frame
    fig = plots.forces_figure(pred)
    along, across, travel = fig.axes
    assert [line.get_label() for line in along.lines] == list(pred.names)
    for line in along.lines:
        assert line.get_ydata().max() == pytest.approx(300.0)
    for line in across.lines:
        assert np.abs(line.get_ydata()).max() == pytest.approx(0.0, abs=1e-9)
    low, high = across.get_ylim()  # rounding noise (1e-13 N) is drawn flat, not magnified
    assert high - low >= 2.0
    for line in travel.lines:
        assert line.get_ydata()[-1] == pytest.approx(0.8, abs=1e-6)
    _close(fig)


def test_forces_name_the_pushed_people_and_count_the_others(bench):
    pred = bench.synthetic_prediction(people=40, frames=30, fps=30, pushed_every=5)
    fig = plots.forces_figure(pred)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    pushed = {p.person for p in pred.scene.pushes}
    assert len(pushed) == 8 and pushed <= set(labels)
    assert len(labels) == plots.LABELLED + 1 and labels[-1] == "28 others"
    # the 28 others are one line per axis, not 28
    assert len(fig.axes[0].lines) == plots.LABELLED + 1
    _close(fig)


def test_progress_is_reported_for_every_stage_and_ends_at_the_total(bench, tmp_path):
    pred = bench.synthetic_prediction(people=250, frames=40, fps=20)
    seen = []
    plots.plot_preview(pred, tmp_path / "preview.png", progress=lambda d, n: seen.append((d, n)))
    total = 3 + 6 + 1 + 1  # forward kinematics of 3 chunks of people, 6 snapshots, rest, save
    assert seen == [(d, total) for d in range(1, total + 1)]
    seen.clear()
    plots.plot_forces(pred, tmp_path / "forces.png", progress=lambda d, n: seen.append((d, n)))
    assert seen == [(1, 2), (2, 2)]
    for name in ("preview.png", "forces.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_the_old_call_of_predict_io_still_works(bench, tmp_path):
    pred = bench.synthetic_prediction(people=3, frames=30, fps=30)
    plots.plot_forces(pred, tmp_path / "f.png")
    plots.plot_preview(pred, tmp_path / "p.png")
    import matplotlib.pyplot as plt

    assert (tmp_path / "f.png").stat().st_size > 10_000
    assert (tmp_path / "p.png").stat().st_size > 10_000
    assert plt.get_fignums() == []  # closed after saving
