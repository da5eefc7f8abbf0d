"""Command-line entry point ``ldp``.

``ldp evaluate --data DIR --scenario {single,group} [--split eval] (--baseline frozen |
--model DIR) [--out results.json] [--save-predictions DIR] [--by-label]`` evaluates a
predictor on FZJ Push (metrics in m, FSE in cm; see ``ldp_core.metrics``). Results go to
stdout as a table, progress to stderr. Errors a user can cause (``LDPError``) are printed
without traceback and exit with status 2; Ctrl-C prints one line and exits with 130, and
SIGTERM is handled the same way (every command cleans up as on Ctrl-C) and exits with 143.
``ldp --version`` prints the package version. The other commands live next to their code:
``ldp predict`` / ``ldp scene-from-trial`` (``predict_cli``), ``ldp train`` (``train_cli``),
``ldp models check|manifest`` (``models_cli``), ``ldp farm submit|commands`` (``farm.cli``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from pathlib import Path

from . import __version__
from .data import add_data_argument, load_trials, resolve_data_dir
from .errors import DataError, LDPError, ModelError
from .evaluate import FrozenPredictor, TrialPredictor, evaluate
from .farm.cli import add_farm_parser
from .fileio import write_atomic
from .models_cli import add_parser as add_models_parser
from .predict_cli import add_parsers as add_predict_parsers
from .train_cli import add_parser as add_train_parser

BASELINES = {"frozen": FrozenPredictor}
_COLUMNS = (
    ("MPJPE m", "mpjpe"),
    ("hipADE m", "hip_ade"),
    ("hipFDE m", "hip_fde"),
    ("MBLE m", "mble"),
    ("FSE cm", "fse"),
    ("GT FSE cm", "fse_ground_truth"),
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ldp", description="LDP motion prediction tools.")
    parser.add_argument("--version", action="version", version=f"ldp {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    ev = commands.add_parser("evaluate", help="Evaluate a predictor on FZJ Push (spec section 7).")
    add_data_argument(ev)
    ev.add_argument(
        "--scenario",
        required=True,
        choices=("single", "group"),
        help="Which FZJ Push trials: single people or groups.",
    )
    ev.add_argument(
        "--split",
        default="eval",
        choices=("train", "eval", "all", "validation"),
        help="Trials of this split of the paper; validation = the trials carved from the "
        "training split (ldp_core/training/splits.py), where designs are chosen "
        "(default: %(default)s).",
    )
    which = ev.add_mutually_exclusive_group(required=True)
    which.add_argument("--baseline", choices=sorted(BASELINES), help="A built-in baseline.")
    which.add_argument("--model", help="Model folder, loaded by ldp_core.runtime.predictor.")
    ev.add_argument("--out", help="Write the results as JSON to this file.")
    ev.add_argument("--save-predictions", metavar="DIR", help="Write predicted BVHs under DIR.")
    ev.add_argument("--by-label", action="store_true", help="Also print weak/medium/strong rows.")
    ev.add_argument(
        "--no-foot-contact",
        action="store_true",
        help="With --model: skip the foot-contact cleanup after restoration.",
    )
    add_farm_parser(commands)
    add_predict_parsers(commands)
    add_train_parser(commands)
    add_models_parser(commands)
    return parser


def _load_model(model_dir: str, foot_contact: bool = True) -> TrialPredictor:
    try:
        from .runtime.predictor import load_predictor
    except ImportError as exc:
        raise ModelError(
            f"--model needs ldp_core.runtime.predictor, which could not be imported: {exc}"
        ) from None
    return load_predictor(model_dir, foot_contact=foot_contact)


def _progress(done: int, total: int, name: str) -> None:
    print(f"[{done}/{total}] {name}", file=sys.stderr, flush=True)


def format_table(results: dict, by_label: bool = False) -> str:
    """A fixed-width table of ``evaluate`` results: one row overall (+ one per push label)."""
    head = f"{'':<8}" + "".join(f"{title:>11}" for title, _ in _COLUMNS)
    head += f"{'trials':>8}{'people':>8}{'frames':>8}"
    rows = [("all", results["metrics"])]
    if by_label:
        rows += list(results["by_label"].items())
    lines = [head]
    for label, m in rows:
        line = f"{label:<8}" + "".join(f"{m[key]:>11.4f}" for _, key in _COLUMNS)
        lines.append(line + f"{m['trials']:>8}{m['sequences']:>8}{m['person_frames']:>8}")
    return "\n".join(lines)


def _write_json(path: Path, payload: dict) -> None:
    write_atomic(path, json.dumps(payload, indent=2) + "\n", what="results")


def _warn_trained_on(model_dir: Path, scenario: str, trials) -> None:
    """Warn (stderr) when the set's IPM for ``scenario`` fitted some of ``trials`` (a set
    trained with ``single_fit`` "all" fits the validation carve too)."""
    from .runtime.model_files import read_sidecar

    try:
        meta = read_sidecar(model_dir / f"ipm_{scenario}_self_force.onnx")["meta"]
    except ModelError:
        return  # the predictor's own load reports a broken set
    fitted = set(meta.get(f"ipm_{scenario}_fit_trials") or ())
    overlap = sum(t.name in fitted for t in trials)
    if overlap:
        print(f"warning: the {scenario}-person IPM of {model_dir} was trained on {overlap} of "
              f"these {len(trials)} validation trials (fixed-iteration recipe on every "
              "training trial): its numbers here are not held out", file=sys.stderr)  # fmt: skip


def _evaluate_command(args: argparse.Namespace) -> int:
    if args.out and Path(args.out).is_dir():
        raise DataError(
            f"--out {args.out} is a folder; give a file name, e.g. {args.out}/results.json"
        )
    data_dir = resolve_data_dir(args.data)
    split = None if args.split == "all" else args.split
    if args.baseline:
        predictor = BASELINES[args.baseline]()
    else:
        predictor = _load_model(args.model, foot_contact=not args.no_foot_contact)
    print(f"loading {args.scenario} trials ({args.split}) from {data_dir}", file=sys.stderr)
    if split == "validation":
        from .training.splits import carve_validation  # numpy only

        trials = carve_validation(load_trials(data_dir, args.scenario, "train"))[1]
        if not args.baseline:
            _warn_trained_on(Path(args.model), args.scenario, trials)
    else:
        trials = load_trials(data_dir, args.scenario, split)
    results = evaluate(trials, predictor, save_dir=args.save_predictions, progress=_progress)
    results.update(
        data_dir=str(data_dir),
        split=args.split,
        predictor=f"baseline:{args.baseline}" if args.baseline else f"model:{args.model}",
        foot_contact=None if args.baseline else not args.no_foot_contact,
    )
    print(f"{args.scenario} / {args.split} — {results['predictor']}")
    print(format_table(results, by_label=args.by_label))
    if args.out:
        _write_json(Path(args.out), results)
        print(f"wrote {args.out}", file=sys.stderr)
    if args.save_predictions:
        print(f"wrote predictions under {args.save_predictions}", file=sys.stderr)
    return 0


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: unwinds like Ctrl-C, so every ``finally`` and cleanup runs."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """While the body runs (main thread only), SIGTERM raises ``Terminated``."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    """Run the ``ldp`` command; returns the exit status (2 for a user error)."""
    args = _parser().parse_args(argv)
    try:
        with _sigterm_as_interrupt():
            if args.command == "evaluate":
                return _evaluate_command(args)
            if args.command in ("predict", "scene-from-trial", "train", "models"):
                return args.run(args)
            if args.command == "farm":
                return args.farm_run(args)
    except LDPError as exc:
        print(f"ldp: error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        print("ldp: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("ldp: interrupted", file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
