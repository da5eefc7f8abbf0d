"""Pictures of a prediction (matplotlib, the ``plots`` extra; imported only when asked for).

Both pictures are drawn in the frame of the **main push direction** ``u`` (``push_direction``:
the horizontal direction of the summed push impulse of the scene, world axes; +x when the
scene has no push), so that a push from any side shows the motion:

* ``plot_forces``: each person's net horizontal force along ``u`` and across it (N, world
  axes, rotated from each person's own frame) and the hip's travel along ``u`` (m) over time;
  the pushed people and those with the largest forces are named (at most ``LABELLED``).
* ``plot_preview``: stick figures at a few times, seen from above (x–y, hip paths dotted,
  pushes as arrows) and from the side **across the push** (the vertical plane containing
  ``u``: distance along ``u`` against height z).

Drawing cost does not grow with calls: every snapshot of a view is one line (all people,
all bones, chains separated by NaN gaps), the unnamed people of a force plot another, and
overlapping push bands are merged, so a 1000-person scene draws in a few seconds. Both
functions take an optional ``progress(done, total)`` callback, called after each stage.
Units: m, s, N; angles in degrees counter-clockwise from +x.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .errors import LDPError
from .kinematics import forward_kinematics
from .skeleton import FPS

_TIMES = 6
#: At most this many people are named in a picture (pushed people first).
LABELLED = 12
#: People per forward-kinematics batch of the preview (one progress report each).
_CHUNK = 100

#: The skeleton as chains of joints from the hip (spine and head, arms, legs).
_CHAINS = (
    (0, 1, 2, 3, 4, 5),
    (3, 6, 7, 8, 9),
    (3, 10, 11, 12, 13),
    (0, 14, 15, 16, 17),
    (0, 18, 19, 20, 21),
)

#: Smallest half range of the force picture's y axes: forces (N), travel (m); below it a
#: curve is rounding noise and is drawn flat, not blown up to fill the axis.
_MIN_HALF_SPAN_N, _MIN_HALF_SPAN_M = 1.0, 0.01

Progress = Callable[[int, int], object] | None


def require_matplotlib():
    """Import matplotlib with a non-interactive backend, or raise a clear ``LDPError``."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise LDPError(
            "--plot needs matplotlib: install the plots extra (scripts/setup_env.sh test,plots)"
        ) from None
    return plt


# ----------------------------------------------------------------------------- geometry


def _push_vector(push) -> np.ndarray:
    """Horizontal direction (2,) of one push, world axes, scaled by its length (frames)."""
    if push.generalized is not None:
        return np.asarray(push.generalized, dtype=float)[:, :2].sum(axis=0)
    if push.preset is not None:
        angle = math.radians(push.direction_deg)
        return push.duration_frames * np.array([math.cos(angle), math.sin(angle)])
    return push.duration_frames * np.asarray(push.force_N, dtype=float)[:2]


def push_direction(prediction) -> np.ndarray:
    """Unit vector (2,) of the main push direction in world axes (+x without a push).

    The applied push force of the rollout (``forces["push"]``, each person's own frame,
    rotated by their heading) summed over people and steps; without that component, the
    scene's pushes (preset directions, force vectors and generalized rows, by duration)."""
    total = np.zeros(2)
    push = prediction.forces.get("push")
    if push is not None and push.shape[1] > 0:
        total = _to_world(np.asarray(push, dtype=float)[..., :2].sum(axis=1), prediction.heading)
        total = total.sum(axis=0)
    if not np.all(np.isfinite(total)) or np.linalg.norm(total) < 1e-9:
        total = sum((_push_vector(p) for p in prediction.scene.pushes), np.zeros(2))
    norm = float(np.linalg.norm(total))
    if not math.isfinite(norm) or norm < 1e-9:
        return np.array([1.0, 0.0])
    return total / norm


def _angle_deg(u: np.ndarray) -> float:
    return math.degrees(math.atan2(u[1], u[0]))


def _to_world(local: np.ndarray, heading) -> np.ndarray:
    """Horizontal vectors (N, ..., 2) in each person's own frame → world axes, turned by
    each person's heading (N,) rad about +z."""
    psi = np.asarray(heading, dtype=float).reshape(-1, *([1] * (local.ndim - 2)))
    c, s = np.cos(psi), np.sin(psi)
    x, y = local[..., 0], local[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def _world_net(prediction) -> np.ndarray:
    """Net horizontal force (N, S, 2) N per 60 Hz step in world axes."""
    return _to_world(np.asarray(prediction.forces["net"], dtype=float)[..., :2], prediction.heading)


def _hips(prediction) -> np.ndarray:
    """Hip positions (N, frames, 3) m at the scene's frames (the root joint of each motion)."""
    return np.stack(
        [m.offsets[0] + m.root_positions for m in (prediction.motions[n] for n in prediction.names)]
    )


def _named(prediction, score: np.ndarray) -> list[int]:
    """Indices of the people to name: the pushed ones, then by ``score`` (N,), descending;
    at most ``LABELLED``."""
    pushed = {p.person for p in prediction.scene.pushes}
    names = prediction.names
    order = sorted(range(len(names)), key=lambda n: (names[n] not in pushed, -float(score[n]), n))
    return sorted(order[:LABELLED])


def _merged(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Overlapping or touching intervals joined (one band per busy time, not per push)."""
    out: list[list[float]] = []
    for start, end in sorted(spans):
        if out and start <= out[-1][1]:
            out[-1][1] = max(out[-1][1], end)
        else:
            out.append([start, end])
    return [(a, b) for a, b in out]


def _push_spans(prediction) -> list[tuple[float, float]]:
    """(start s, end s) of every push."""
    spans = []
    for p in prediction.scene.pushes:
        start = p.start_frame / prediction.scene.fps
        dur = p.duration_frames / (FPS if p.generalized is not None else prediction.scene.fps)
        spans.append((start, start + dur))
    return spans


class _Steps:
    """Counts the stages of one picture and reports each to ``progress(done, total)``."""

    def __init__(self, progress: Progress, total: int):
        self.progress, self.total, self.done = progress, total, 0

    def step(self) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total)


# ----------------------------------------------------------------------------- forces


def forces_figure(prediction, progress: Progress = None):
    """The figure of ``plot_forces`` (not saved): three axes sharing time (s)."""
    return _forces_figure(prediction, _Steps(progress, 1))


def _forces_figure(prediction, steps: _Steps):
    plt = require_matplotlib()
    u = push_direction(prediction)
    across = np.array([-u[1], u[0]])
    world = _world_net(prediction)  # (N, S, 2)
    along_f, across_f = world @ u, world @ across
    hips = _hips(prediction)
    travel = (hips[..., :2] - hips[:, :1, :2]) @ u  # (N, frames)
    t_force = np.arange(world.shape[1]) / FPS
    t_frame = np.arange(hips.shape[1]) / prediction.scene.fps
    score = np.abs(along_f).max(axis=1) if world.shape[1] else np.abs(travel).max(axis=1)
    named = _named(prediction, score)
    chosen = set(named)
    others = [n for n in range(len(prediction.names)) if n not in chosen]

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    series = (
        (t_force, along_f, _MIN_HALF_SPAN_N),
        (t_force, across_f, _MIN_HALF_SPAN_N),
        (t_frame, travel, _MIN_HALF_SPAN_M),
    )
    colors = plt.cm.tab20(np.linspace(0, 1, max(len(named), 1)))
    for ax, (t, values, min_half) in zip(axes, series, strict=True):
        if others and len(t):
            rest = values[others]
            lines = _polylines(np.stack([np.broadcast_to(t, rest.shape), rest], axis=-1))
            ax.plot(lines[:, 0], lines[:, 1], color="0.7", lw=0.6, zorder=1)
        for c, n in zip(colors, named, strict=False):
            ax.plot(t, values[n], color=c, lw=1.2, label=prediction.names[n], zorder=2)
        for start, end in _merged(_push_spans(prediction)):
            ax.axvspan(start, end, color="0.9", zorder=0)
        low, high = ax.get_ylim()
        if high - low < 2 * min_half:
            mid = 0.5 * (low + high)
            ax.set_ylim(mid - min_half, mid + min_half)
    deg = _angle_deg(u)
    axes[0].set_ylabel("along the push (N)")
    axes[1].set_ylabel("across it (N)")
    axes[2].set_ylabel("hip travel along\nthe push (m)")
    axes[2].set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    if others:
        handles.append(plt.Line2D([], [], color="0.7", lw=0.6))
        labels.append(f"{len(others)} others")
    if handles:
        axes[0].legend(handles, labels, fontsize=7, ncol=4, loc="upper right")
    fig.suptitle(
        f"Net horizontal force per person along the push ({deg:.0f}° from +x) and across it "
        "(90° to its left), world axes; grey bands: pushes",
        fontsize=9,
    )
    fig.tight_layout()
    steps.step()
    return fig


def plot_forces(prediction, path, progress: Progress = None) -> None:
    """Net force along / across the main push and hip travel per person → PNG at ``path``.

    ``progress(done, total)``: optional, called after each stage (saving included)."""
    plt = require_matplotlib()
    steps = _Steps(progress, 2)
    fig = _forces_figure(prediction, steps)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    steps.step()


# ----------------------------------------------------------------------------- preview


def _snapshot_positions(prediction, picks: np.ndarray, steps: _Steps):
    """World joint positions (N, len(picks), 22, 3) m at the picked frames."""
    motions = [prediction.motions[n] for n in prediction.names]
    out = np.empty((len(motions), len(picks), 22, 3))
    for a in range(0, len(motions), _CHUNK):
        part = motions[a : a + _CHUNK]
        offsets = np.stack([m.offsets for m in part])
        root = np.stack([m.root_positions[picks] for m in part])
        rot = np.stack([m.rotations[picks] for m in part])
        out[a : a + len(part)] = forward_kinematics(offsets, root, rot)
        steps.step()
    return out


def _polylines(points: np.ndarray) -> np.ndarray:
    """(M, L, d) polylines → (M·(L+1), d) vertices with a NaN row after each (gaps)."""
    m, length, d = points.shape
    out = np.full((m, length + 1, d), np.nan)
    out[:, :length] = points
    return out.reshape(-1, d)


def _skeleton_lines(pos: np.ndarray, u: np.ndarray | None) -> np.ndarray:
    """Vertices (V, 2) of every person's skeleton (N, 22, 3) as NaN-separated chains:
    x–y, or with ``u`` (2,) the distance along ``u`` and z."""
    flat = pos if u is None else np.stack([pos[..., :2] @ u, pos[..., 2]], axis=-1)
    flat = flat[..., :2]
    parts = [_polylines(flat[:, chain]) for chain in _CHAINS]
    return np.concatenate(parts)


def preview_figure(prediction, progress: Progress = None):
    """The figure of ``plot_preview`` (not saved): ``(fig, (top, side))``.

    Each axis holds one line per snapshot (all people, all bones, NaN-separated chains:
    one artist, however big the crowd), the top view one more for the hip paths and one
    quiver for the pushes."""
    fig, axes, _ = _preview_figure(prediction, progress, saving=False)
    return fig, axes


def _picks(frames: int) -> np.ndarray:
    return np.unique(np.linspace(0, frames - 1, _TIMES).round().astype(int))


def _preview_figure(prediction, progress: Progress, saving: bool):
    plt = require_matplotlib()

    picks = _picks(prediction.scene.frames)
    n_people = len(prediction.names)
    # stages: forward kinematics per chunk of people, one per snapshot, the rest, saving
    steps = _Steps(progress, math.ceil(n_people / _CHUNK) + len(picks) + 1 + saving)
    pos = _snapshot_positions(prediction, picks, steps)  # (N, K, 22, 3)
    u = push_direction(prediction)

    fig, (top, side) = plt.subplots(2, 1, figsize=(9, 8))
    colors = plt.cm.viridis(np.linspace(0, 1, len(picks)))
    for k, c in enumerate(colors):
        for ax, along in ((top, None), (side, u)):
            xy = _skeleton_lines(pos[:, k], along)
            ax.plot(xy[:, 0], xy[:, 1], color=c, lw=0.8)
        steps.step()

    hips = _hips(prediction)
    paths = _polylines(hips[..., :2])
    top.plot(paths[:, 0], paths[:, 1], color="k", lw=0.5, ls=":")
    _draw_pushes(top, prediction, hips)
    start = hips[:, 0, :2]
    travel = np.linalg.norm(hips[:, -1, :2] - start, axis=1)
    for n in _named(prediction, travel):
        top.annotate(
            prediction.names[n], start[n], xytext=(3, 3), textcoords="offset points", fontsize=6
        )
    for ax in (top, side):
        ax.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    deg = _angle_deg(u)
    side.set_xlabel(f"distance along the push direction {deg:.0f}° from +x (m)")
    side.set_ylabel("z (m)")
    fps = prediction.scene.fps
    named_note = f"; {LABELLED} of {n_people} named" if n_people > LABELLED else ""
    top.set_title(
        "from above; frames "
        + ", ".join(f"{k / fps:.1f} s" for k in picks)
        + f" (dark → light); hip paths dotted, pushes red{named_note}",
        fontsize=9,
    )
    side.set_title(
        f"from the side, across the push (the vertical plane along {deg:.0f}°)", fontsize=9
    )
    fig.tight_layout()
    steps.step()
    return fig, (top, side), steps


def _draw_pushes(ax, prediction, hips: np.ndarray) -> None:
    """One quiver of all pushes at the pushed person's hip at the push's start frame."""
    index = {name: n for n, name in enumerate(prediction.names)}
    points, arrows = [], []
    for p in prediction.scene.pushes:
        v = _push_vector(p)
        norm = float(np.linalg.norm(v))
        if not math.isfinite(norm) or norm < 1e-12:
            continue
        frame = min(p.start_frame, hips.shape[1] - 1)
        tip = hips[index[p.person], frame, :2]
        arrows.append(0.4 * v / norm)
        points.append(tip - 0.4 * v / norm)
    if points:
        pts, arr = np.array(points), np.array(arrows)
        ax.quiver(pts[:, 0], pts[:, 1], arr[:, 0], arr[:, 1], color="tab:red",
                  angles="xy", scale_units="xy", scale=1, width=0.004)  # fmt: skip
        ax.update_datalim(np.concatenate([pts, pts + arr]))


def plot_preview(prediction, path, progress: Progress = None) -> None:
    """Stick figures at a few evenly spaced frames, from above and from the side across the
    main push → PNG at ``path``. ``progress(done, total)``: optional, after each stage."""
    plt = require_matplotlib()
    fig, _, steps = _preview_figure(prediction, progress, saving=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    steps.step()
