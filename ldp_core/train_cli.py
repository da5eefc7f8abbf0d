"""``ldp train``: train the whole LDP model on FZJ Push and export it as ONNX.

    ldp train --data ../shared/data/fzj_push --out runs/full
    ldp train --fraction 0.25 --out runs/fraction_25   # data-efficiency run
    ldp train --smoke --out /tmp/ldp_smoke              # every stage, a few steps
    ldp train --out models/ --overwrite                  # replace the shipped set

``--out`` is required: training writes nowhere by default. An existing folder that is not
empty (the shipped ``models/`` included) is replaced only with ``--overwrite``. The
arguments and ``--out`` are checked before torch is imported, so a mistake costs no time.
Progress and losses are printed per stage; ``<out>/training_summary.json`` records the
timings and validation numbers. Needs the training extra (torch); the stages themselves are
``ldp_core.training.pipeline``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from .data import add_data_argument
from .errors import LDPError
from .predict import DEFAULT_MODELS


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``ldp train`` on the ``ldp`` sub-command list."""
    tr = commands.add_parser(
        "train",
        help="Train every stage on FZJ Push and export the ONNX model set (needs torch).",
        description="Train the whole LDP model on FZJ Push and export it as ONNX.",
    )
    add_data_argument(tr)
    tr.add_argument("--out", required=True, help="Output model folder (required; e.g. runs/full).")
    tr.add_argument(
        "--overwrite",
        action="store_true",
        help="Replace --out if it exists and is not empty (e.g. the shipped models/).",
    )
    tr.add_argument(
        "--fraction",
        type=float,
        default=1.0,
        help="Share of the fit trials used, in (0, 1] (default: %(default)s).",
    )
    tr.add_argument("--seed", type=int, default=0, help="Training seed (default: %(default)s).")
    tr.add_argument(
        "--threads",
        type=int,
        default=2,
        help="Torch CPU threads; --smoke keeps its own (default: %(default)s).",
    )
    tr.add_argument(
        "--select-fde-weight",
        type=float,
        default=0.0,
        help="Single-person IPM checkpoint: validation hipADE + this weight x hipFDE "
        "(default: %(default)s).",
    )
    tr.add_argument(
        "--input-noise",
        type=float,
        default=None,
        help="Single-person IPM: sigma of the noise on the networks' state inputs during "
        "training, in units of their input scale; 0 = off (default: the recipe's 0.05).",
    )
    tr.add_argument(
        "--single-fit",
        choices=("carve", "all"),
        default=None,
        help="Single-person IPM: 'carve' fits the fit trials and keeps the best validation "
        "checkpoint; 'all' fits every training trial and keeps --stop-iteration "
        "(default: the recipe's).",
    )
    tr.add_argument(
        "--stop-iteration",
        type=int,
        default=None,
        help="Single-person IPM: end at this iteration of the schedule and keep it; "
        "0 = choose on validation (default: the recipe's).",
    )
    tr.add_argument(
        "--average-from",
        type=int,
        default=None,
        help="Single-person IPM, with a stop: keep the average of the weights from this "
        "iteration to the stop; 0 = the stop's own (default: the recipe's).",
    )
    tr.add_argument("--smoke", action="store_true", help="Tiny configuration (a few steps).")
    tr.set_defaults(run=run)


def check_out(out: Path, overwrite: bool) -> None:
    """Refuse (``LDPError``) an ``--out`` that is a file, or a non-empty folder (the shipped
    set named as such) without ``overwrite``."""
    if out.exists() and not out.is_dir():
        raise LDPError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        shipped = out.resolve() == DEFAULT_MODELS.resolve()
        what = "the shipped model set" if shipped else "not empty"
        raise LDPError(
            f"--out {out} is {what}; training would replace its files. Give a new folder "
            "(e.g. --out runs/mine) or add --overwrite"
        )


def run(args: argparse.Namespace) -> int:
    """Check the arguments, then train every stage into ``args.out``; returns 0."""
    if not 0 < args.fraction <= 1:
        raise LDPError(f"--fraction must be in (0, 1], got {args.fraction}")
    if args.threads < 1:
        raise LDPError(f"--threads must be at least 1, got {args.threads}")
    if args.input_noise is not None and not 0 <= args.input_noise < 1:
        raise LDPError(f"--input-noise must be in [0, 1), got {args.input_noise}")
    for flag in ("stop_iteration", "average_from"):
        value = getattr(args, flag)
        if value is not None and value < 0:
            raise LDPError(f"--{flag.replace('_', '-')} must be >= 0, got {value}")
    check_out(Path(args.out), args.overwrite)
    try:
        from .training.pipeline import TrainConfig, train_all  # torch: after the checks
    except ImportError as exc:
        raise LDPError(
            f"ldp train needs the training extra (torch): {exc}; "
            "install it with scripts/setup_env.sh train"
        ) from None
    config = TrainConfig.smoke() if args.smoke else TrainConfig()
    config = replace(config, seed=args.seed).data_efficiency(args.fraction)
    single: dict = {}
    if args.select_fde_weight:
        single["select_fde_weight"] = args.select_fde_weight
    if args.input_noise is not None:
        single["input_noise"] = args.input_noise
    if args.stop_iteration is not None:  # that iteration's weights, no averaging
        single.update(stop_iteration=args.stop_iteration, average_from=0)
    if args.average_from is not None:
        single["average_from"] = args.average_from
    top = {} if args.single_fit is None else {"single_fit": args.single_fit}
    try:
        config = replace(config, single=replace(config.single, **single), **top)
    except ValueError as exc:  # the configs' own checks, e.g. --single-fit all without a stop
        raise LDPError(f"ldp train: {exc}") from None
    if not args.smoke:
        config = replace(config, threads=args.threads)
    train_all(args.data, args.out, config, log=lambda m: print(m, flush=True))
    return 0
