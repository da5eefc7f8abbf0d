"""Train the whole LDP model on FZJ Push and export it as ONNX.

    python scripts/train.py --data ../shared/data/fzj_push --out runs/full
    python scripts/train.py --fraction 0.25 --out runs/fraction_25   # data-efficiency run
    python scripts/train.py --smoke --out /tmp/ldp_smoke              # a few steps per stage
    python scripts/train.py --out models/ --overwrite                  # replace the shipped set

``--out`` is required: training writes nowhere by default. An existing folder that is not
empty (the shipped ``models/`` included) is replaced only with ``--overwrite``. Progress and
losses are printed per stage; ``<out>/training_summary.json`` records the timings and
validation numbers. Needs the training extra (torch).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

from ldp_core.errors import LDPError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None, help="FZJ Push folder (default: $LDP_DATA)")
    parser.add_argument(
        "--out", required=True, help="output model folder (required; e.g. runs/full)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace --out if it exists and is not empty (e.g. the shipped models/)",
    )
    parser.add_argument("--fraction", type=float, default=1.0, help="share of fit trials used")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    parser.add_argument(
        "--select-fde-weight", type=float, default=0.0,
        help="single-person IPM checkpoint: validation hipADE + this weight x hipFDE",
    )  # fmt: skip
    parser.add_argument("--smoke", action="store_true", help="tiny config (a few steps)")
    args = parser.parse_args(argv)
    if not 0 < args.fraction <= 1:
        parser.error("--fraction must be in (0, 1]")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.overwrite:
        shipped = Path(os.path.abspath(out)) == Path(__file__).resolve().parents[1] / "models"
        what = "the shipped model set" if shipped else "not empty"
        parser.error(
            f"--out {out} is {what}; training would replace its files. Give a new folder "
            "(e.g. --out runs/mine) or add --overwrite"
        )
    from ldp_core.training.pipeline import TrainConfig, train_all  # torch: after the checks

    config = TrainConfig.smoke() if args.smoke else TrainConfig()
    config = replace(config, fraction=args.fraction, seed=args.seed)
    if args.select_fde_weight:
        config = replace(
            config, single=replace(config.single, select_fde_weight=args.select_fde_weight)
        )
    if not args.smoke:
        config = replace(config, threads=args.threads)
    try:
        train_all(args.data, args.out, config, log=lambda m: print(m, flush=True))
    except LDPError as exc:
        print(f"train: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
