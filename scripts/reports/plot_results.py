"""Draw the results as PNG pictures: trajectories, stick figures and learned forces.

    python scripts/reports/plot_results.py --data ../shared/data/fzj_push --models models/ \
        --out docs/img/ [--trials NAME ...] [--every 20]

Needs the ``plots`` extra (matplotlib; ``pip install -e '.[plots]'``). For a few eval
trials (by default the first single-person trial with a weak, a medium and a strong push,
and the first group row trial) it predicts with the model in ``--models`` and writes:

* ``trajectories.png``: hip x(t) and cart x(t) (m) — prediction, ground truth and the
  frozen pose — one row per trial; in groups one colour per person;
* ``skeletons_<trial>.png``: side views (x–z plane, m) of predicted and recorded
  skeletons every ``--every`` frames, all people of the trial;
* ``forces_<trial>.png`` for each group trial: the net generalized force of every
  person's IPM over time (x component in N, θ component in N·m), as simulated by the
  rollout (spec §8, explainability);
* ``index.json``: every picture with its caption, the model, the git commit and this
  command, which ``scripts/reports/make_results.py`` reads to embed the pictures in RESULTS.md.

Time in s at 60 Hz; the shaded band is the dataset's push window (rows that act on
person 0).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ldp_core.data import Trial, add_data_argument, load_trials, resolve_data_dir
from ldp_core.errors import LDPError, one_line_errors
from ldp_core.kinematics import motion_positions
from ldp_core.physics.inputs import batch_trials
from ldp_core.physics.mapping import skeleton_to_pendulum
from ldp_core.physics.rollout import rollout
from ldp_core.provenance import git_state, script_command
from ldp_core.skeleton import BONES, FPS, HIP

REPO_ROOT = Path(__file__).resolve().parents[2]
INDEX = "index.json"
LABELS = ("weak", "medium", "strong")
TRUTH, PREDICTED, FROZEN = "#222222", "#1f77b4", "#999999"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plot_results.py", description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--models", required=True, help="model folder (holds ldp.json)")
    parser.add_argument("--out", required=True, help="folder for the PNG files")
    parser.add_argument(
        "--trials", nargs="+", metavar="NAME", help="eval trial names (default: see above)"
    )
    parser.add_argument(
        "--every", type=int, default=20, help="frames between stick figures (default: %(default)s)"
    )
    return parser


# ----------------------------------------------------------------------------- data


def choose_trials(single: list[Trial], group: list[Trial], names=None) -> list[Trial]:
    """The named eval trials, or one single trial per push label plus the first group row."""
    by_name = {t.name: t for t in single + group}
    if names:
        missing = [n for n in names if n not in by_name]
        if missing:
            raise LDPError(f"not eval trials: {missing}; choose from {sorted(by_name)}")
        return [by_name[n] for n in names]
    chosen = [next(t for t in single if t.push_label == label) for label in LABELS]
    rows = [t for t in group if t.setting.startswith("row")]
    return chosen + rows[:1]


def predict(predictor, trial: Trial) -> dict[str, np.ndarray]:
    """Prediction of one trial with the rollout's forces (the steps of ``predictor.predict``).

    Returns q (N, T, 4), rod (N, T), force (N, T−1, 4) net generalized force per step,
    positions (N, T, 22, 3) m of the restored skeletons.
    """
    batch = batch_trials([trial])
    forces = predictor.forces[trial.scenario]
    out = rollout(batch.inputs, trial.num_frames - 1, forces, predictor.physics(trial.scenario))
    n = trial.num_people
    q, rod = np.asarray(out.q[0, :n]), np.asarray(out.rod[0, :n])
    first = [
        type(m)(m.offsets, m.root_positions[:1], m.rotations[:1], m.frame_time)
        for m in trial.motions
    ]
    motions = predictor.restorer.restore(first, q, rod, batch.cart_height[0, :n])
    return {
        "q": q,
        "rod": rod,
        "force": np.asarray(out.force[0, :n]),
        "positions": np.stack([motion_positions(m) for m in motions]),
    }


def slug(trial: Trial) -> str:
    return trial.name.replace("/", "_")


def title(trial: Trial) -> str:
    push = f"{trial.push_label} push" if trial.push_label else "push"
    if trial.scenario == "single":
        return f"{trial.name} (single person, {push})"
    return f"{trial.name} ({trial.num_people} people, {trial.setting}, {push} on person 0)"


# ----------------------------------------------------------------------------- drawing


def _person_colours(plt, n: int):
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _push_band(ax, trial: Trial, label: bool = False) -> None:
    if trial.push.shape[0]:
        ax.axvspan(
            0,
            trial.push.shape[0] / FPS,
            color="#f2b134",
            alpha=0.25,
            lw=0,
            label="push window" if label else None,
        )


def plot_trajectories(plt, trials: list[Trial], preds: list[dict], path: Path) -> str:
    """Hip x(t) and cart x(t): prediction vs ground truth vs frozen, a row per trial."""
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(len(trials), 2, figsize=(12, 3.1 * len(trials)), squeeze=False)
    for row, (trial, pred) in enumerate(zip(trials, preds, strict=True)):
        t = np.arange(trial.num_frames) / FPS
        true_cart = skeleton_to_pendulum(trial.positions).q[..., 0]
        series = {
            "hip": (trial.positions[:, :, HIP, 0], pred["positions"][:, :, HIP, 0]),
            "cart": (true_cart, pred["q"][..., 0]),
        }
        group = trial.num_people > 1
        colours = _person_colours(plt, trial.num_people) if group else [PREDICTED]
        for col, (what, (truth, predicted)) in enumerate(series.items()):
            ax = axes[row, col]
            _push_band(ax, trial)
            for p in range(trial.num_people):
                c = colours[p]
                ax.plot(t, truth[p], color=c if group else TRUTH, lw=1.6)
                ax.plot(t, predicted[p], color=c, lw=1.6, ls="--")
                ax.plot(
                    t, np.full_like(t, truth[p, 0]), color=c if group else FROZEN, lw=1.0, ls=":"
                )
            if what == "hip":
                ax.set_title(f"{title(trial)}: hip (joint 0)", fontsize=9, loc="left")
            else:
                ax.set_title("cart (ankle midpoint)", fontsize=9, loc="left")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{what} x (m)")
            ax.grid(alpha=0.3)
            styles = [
                Line2D([], [], color=TRUTH, lw=1.6, label="ground truth"),
                Line2D(
                    [],
                    [],
                    color=TRUTH if group else PREDICTED,
                    lw=1.6,
                    ls="--",
                    label="LDP prediction",
                ),
                Line2D(
                    [], [], color=TRUTH if group else FROZEN, lw=1.0, ls=":", label="frozen pose"
                ),
            ]
            styles.append(
                plt.Rectangle((0, 0), 1, 1, color="#f2b134", alpha=0.25, lw=0, label="push window")
            )
            if group and col == 1:
                styles += [
                    Line2D([], [], color=colours[p], lw=3, label=f"person {p}")
                    for p in range(trial.num_people)
                ]
            ax.legend(handles=styles, fontsize=7, loc="best", ncol=2 if group else 1)
    fig.suptitle("Forward motion after the push: hip and cart x position over time", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return (
        "Hip and cart x over time: hip x(t) (left) and cart x(t) (right), m, for "
        + ", ".join(t.name for t in trials)
        + ": ground truth (solid), LDP prediction (dashed), frozen pose (dotted); in the group "
        "trial one colour per person. Shaded: the push window."
    )


def _draw_skeleton(ax, pose: np.ndarray, colour, lw: float, alpha: float, label=None) -> None:
    for i, (parent, child) in enumerate(BONES):
        ax.plot(
            pose[[parent, child], 0],
            pose[[parent, child], 2],
            color=colour,
            lw=lw,
            alpha=alpha,
            solid_capstyle="round",
            label=label if i == 0 else None,
        )
    ax.plot(pose[HIP, 0], pose[HIP, 2], "o", color=colour, ms=3, alpha=alpha)


INCH_PER_M = 1.5  # drawing scale of the stick figures (equal x and z scale)


def _frame_limits(truth: np.ndarray, predicted: np.ndarray, frames: list[int], same_width: bool):
    """x range (lo, hi) in m of each panel: the people drawn there plus a margin."""
    limits = []
    for frame in frames:
        xs = np.concatenate([truth[:, frame, :, 0].ravel(), predicted[:, frame, :, 0].ravel()])
        limits.append((xs.min() - 0.25, xs.max() + 0.25))
    if same_width:
        width = max(hi - lo for lo, hi in limits)
        limits = [((lo + hi - width) / 2, (lo + hi + width) / 2) for lo, hi in limits]
    return limits


def plot_skeletons(plt, trial: Trial, pred: dict, every: int, path: Path) -> str:
    """Side views (x–z) of predicted and recorded skeletons every ``every`` frames."""
    from matplotlib.ticker import MaxNLocator

    frames = list(range(0, trial.num_frames, every))
    if frames[-1] != trial.num_frames - 1:
        frames.append(trial.num_frames - 1)
    truth, predicted = trial.positions, pred["positions"]
    z_hi = max(truth[..., 2].max(), predicted[:, frames, :, 2].max(), 1.8) + 0.2
    group = trial.num_people > 1
    limits = _frame_limits(truth, predicted, frames, same_width=group)
    spans = [hi - lo for lo, hi in limits]
    height = z_hi * INCH_PER_M + 1.0
    if group:  # wide scenes: two columns of equally wide panels
        cols = min(2, len(frames))
        rows = -(-len(frames) // cols)
        size = (cols * (spans[0] * INCH_PER_M + 0.9), rows * height + 0.8)
        fig, axes = plt.subplots(rows, cols, figsize=size, squeeze=False)
    else:  # one row; each panel as wide as what it shows
        size = (sum(spans) * INCH_PER_M + 0.9 * len(frames), height + 0.8)
        fig, axes = plt.subplots(
            1, len(frames), figsize=size, squeeze=False, gridspec_kw={"width_ratios": spans}
        )
    for ax in axes.ravel()[len(frames) :]:
        ax.set_visible(False)
    for ax, frame, (lo, hi) in zip(axes.ravel(), frames, limits, strict=False):
        ax.axhline(0.0, color="#8c6d46", lw=1.5)
        for p in range(trial.num_people):
            _draw_skeleton(ax, truth[p, frame], TRUTH, 2.4, 0.4, "ground truth" if p == 0 else None)
            _draw_skeleton(
                ax, predicted[p, frame], PREDICTED, 1.6, 0.95, "LDP prediction" if p == 0 else None
            )
            if group:
                head = truth[p, frame, 5]
                ax.annotate(str(p), (head[0], head[2] + 0.07), ha="center", fontsize=8)
        ax.set_xlim(lo, hi)
        ax.set_ylim(-0.05, z_hi)
        ax.set_aspect("equal", adjustable="box")
        ax.xaxis.set_major_locator(
            MaxNLocator(nbins=max(2, int((hi - lo) / 0.25)), steps=[1, 2, 5])
        )
        ax.set_title(f"frame {frame} (t = {frame / FPS:.2f} s)", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.grid(alpha=0.25)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", fontsize=9, ncol=2)
    who = "numbers: person index, 0 = pushed" if group else "push towards +x"
    fig.suptitle(
        f"Side view (x–z), predicted vs recorded skeletons — {title(trial)}\n({who})",
        fontsize=10,
        x=0.02,
        ha="left",
    )
    fig.tight_layout(rect=(0, 0.04 if group else 0.08, 1, 0.97 if group else 0.93))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    people = "every person" if group else "the person"
    return (
        f"{trial.name}: side view (x–z, m) of {people}, recorded (grey) and predicted (blue), "
        f"frames {', '.join(map(str, frames))}."
    )


def plot_forces(plt, trial: Trial, pred: dict, path: Path) -> str:
    """Net generalized force of every person's IPM over time: x and θ components."""
    force = pred["force"]  # (N, T-1, 4); row t acts in step t -> t+1
    t = np.arange(force.shape[1]) / FPS
    colours = _person_colours(plt, trial.num_people)
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax, (k, label) in zip(axes, ((0, "F_x (N)"), (2, "τ_θ (N·m)")), strict=True):
        _push_band(ax, trial, label=True)
        ax.axhline(0.0, color="#666666", lw=0.8)
        for p in range(trial.num_people):
            who = " (pushed)" if p == 0 else ""
            ax.plot(t, force[p, :, k], color=colours[p], lw=1.5, label=f"person {p}{who}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title("x component: force on the cart along the push direction", fontsize=9)
    axes[1].set_title(
        "θ component: torque leaning the body forward (θ > 0 = towards +x)", fontsize=9
    )
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8, ncol=3, loc="best")
    fig.suptitle(f"Net force on each person's pendulum (LDP rollout) — {title(trial)}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return (
        f"{trial.name}: net generalized force of each person's IPM in the LDP rollout "
        "(PD balance + learned self-force + friction + interaction; inside the push window "
        "person 0 gets the dataset's push rows), x component in N and θ component in N·m. "
        "At rest the net force holds the person's initial lean against gravity, so τ_θ starts "
        "at a constant that depends on the person."
    )


# ----------------------------------------------------------------------------- entry point


@one_line_errors("plot_results")
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    if args.every < 1:
        _parser().error("--every must be at least 1")
    try:
        import matplotlib
    except ImportError:
        print(
            "plot_results: error: matplotlib is not installed; install the 'plots' extra "
            "(pip install -e '.[plots]')",
            file=sys.stderr,
        )
        return 2
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = lambda message: print(message, file=sys.stderr, flush=True)  # noqa: E731
    from ldp_core.runtime.predictor import load_predictor

    data_dir = resolve_data_dir(args.data)
    predictor = load_predictor(args.models)
    trials = choose_trials(
        load_trials(data_dir, "single", "eval"),
        load_trials(data_dir, "group", "eval"),
        args.trials,
    )
    preds = []
    for trial in trials:
        log(f"[plots] predicting {trial.name}")
        preds.append(predict(predictor, trial))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures = [{"file": "trajectories.png"}]
    figures[0]["caption"] = plot_trajectories(plt, trials, preds, out / "trajectories.png")
    for trial, pred in zip(trials, preds, strict=True):
        name = f"skeletons_{slug(trial)}.png"
        figures.append(
            {"file": name, "caption": plot_skeletons(plt, trial, pred, args.every, out / name)}
        )
    for trial, pred in zip(trials, preds, strict=True):
        if trial.num_people > 1:
            name = f"forces_{slug(trial)}.png"
            figures.append({"file": name, "caption": plot_forces(plt, trial, pred, out / name)})
    index = {
        "model": str(args.models),
        "commit": git_state(REPO_ROOT),
        "command": script_command(__file__, argv),
        "trials": [t.name for t in trials],
        "figures": figures,
    }
    (out / INDEX).write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")
    for figure in figures:
        log(f"[plots] wrote {out / figure['file']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
