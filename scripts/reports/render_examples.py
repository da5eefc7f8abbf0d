"""Predict every scene of ``examples/`` and draw its pictures into ``docs/img/scenes/``.

For each ``examples/<name>.json``: ``<name>_preview.png`` (stick figures from above and
across the push) and ``<name>_forces.png`` (net force along and across the push, hip travel), plus
``docs/img/scenes/summary.json`` with every prediction's summary. Needs matplotlib (the
``plots`` extra). Usage: ``.venv/bin/python scripts/reports/render_examples.py [--models models/]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ldp_core.plots import plot_forces, plot_preview
from ldp_core.predict import ScenePredictor
from ldp_core.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--models", default=None, help="model folder (default: the shipped models/)"
    )
    parser.add_argument(
        "--out", default=str(ROOT / "docs" / "img" / "scenes"),
        help="folder of the pictures and summary.json (default: %(default)s)",
    )  # fmt: skip
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    predictor = ScenePredictor(args.models)
    summaries = {}
    for path in sorted((ROOT / "examples").glob("*.json")):
        prediction = predictor.predict(load_scene(path))
        plot_preview(prediction, out / f"{path.stem}_preview.png")
        plot_forces(prediction, out / f"{path.stem}_forces.png")
        summary = prediction.summary()
        summary.pop("scene_sha256")
        summaries[path.stem] = summary
        people = summary["people"]
        print(f"{path.stem}: " + ", ".join(f"{k} {v['travel_m']:.2f} m" for k, v in people.items()))
    (out / "summary.json").write_text(json.dumps(summaries, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
