"""Pictures of a prediction (matplotlib, the ``plots`` extra; imported only when asked for).

``plot_forces``: each person's net forward force F_x (N) and lean torque τ_θ (N·m) over time,
in their own frame (the paper's Fig. 5, bottom). ``plot_preview``: stick figures at a few
times, seen from above (x–y) and from the side (x–z). Units: m, s, N.
"""

from __future__ import annotations

import numpy as np

from .errors import LDPError
from .skeleton import PARENTS

_TIMES = 6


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


def plot_forces(prediction, path) -> None:
    """Net F_x and τ_θ per person over time → PNG at ``path``."""
    plt = require_matplotlib()
    net = prediction.forces["net"]
    t = np.arange(net.shape[1]) / 60.0
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for n, name in enumerate(prediction.names):
        axes[0].plot(t, net[n, :, 0], label=name, lw=1)
        axes[1].plot(t, net[n, :, 2], lw=1)
    for p in prediction.scene.pushes:
        start = p.start_frame / prediction.scene.fps
        dur = p.duration_frames / (60.0 if p.generalized is not None else prediction.scene.fps)
        for ax in axes:
            ax.axvspan(start, start + dur, color="0.85", zorder=0)
    axes[0].set_ylabel("net F_x (N)")
    axes[1].set_ylabel("net τ_θ (N·m)")
    axes[1].set_xlabel("time (s)")
    if len(prediction.names) <= 13:
        axes[0].legend(fontsize=7, ncol=4)
    fig.suptitle("Net IPM force per person, own frame (grey: pushes)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_preview(prediction, path) -> None:
    """Stick figures at a few evenly spaced frames, top and side views → PNG at ``path``."""
    plt = require_matplotlib()
    frames = prediction.scene.frames
    picks = np.unique(np.linspace(0, frames - 1, _TIMES).round().astype(int))
    fig, (top, side) = plt.subplots(2, 1, figsize=(9, 7))
    colors = plt.cm.viridis(np.linspace(0, 1, len(picks)))
    for name in prediction.names:
        pos = prediction.positions(name)
        for c, k in zip(colors, picks, strict=True):
            for j, parent in enumerate(PARENTS):
                if parent >= 0:
                    seg = pos[k, [parent, j]]
                    top.plot(seg[:, 0], seg[:, 1], color=c, lw=1)
                    side.plot(seg[:, 0], seg[:, 2], color=c, lw=1)
        top.plot(pos[:, 0, 0], pos[:, 0, 1], color="k", lw=0.5, ls=":")
    for ax, ylab in ((top, "y (m)"), (side, "z (m)")):
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel(ylab)
    fps = prediction.scene.fps
    top.set_title(
        "from above; frames "
        + ", ".join(f"{k / fps:.1f} s" for k in picks)
        + " (dark → light); hip paths dotted"
    )
    side.set_title("from the side")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
