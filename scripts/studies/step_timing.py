"""Where a 1 mm change of a line goes: each person's hip, joints and planned steps.

    .venv/bin/python scripts/studies/step_timing.py [--models DIR] [--person N]

``examples/line5.json`` with its preset as a Cartesian force, against the same scene with
person 1 moved ``--move-m`` (1 mm) along +y (issue 14's continuity check, the moved person's
own shift taken out). Prints per person the largest change of the hip and of any joint
(cm), and per planned step of ``--person`` (all when omitted) its lift-off and landing
times in both scenes, how far its landing moved, its length and lift, and the value and
slope of the step trigger (``steps.plan_feet``: the larger of the capture point's excess,
the settling margin and the leg strain) at the frame it crosses zero — a slow crossing turns
a millimetre of hip into milliseconds of step timing. A study: it records the planner's
inputs by wrapping ``steps.plan_feet`` and ``steps._first_crossing`` for the run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ldp_core.predict import ScenePredictor, preset_force
from ldp_core.runtime import body_stage, steps
from ldp_core.scene import load_scene

REPO = Path(__file__).resolve().parents[2]
FPS = 60.0


class _Recorder:
    """Wraps the planner for one prediction: per planned person, the plan and the
    (values, t_from, t) of every trigger crossing it looked for."""

    def __init__(self):
        self.people: list[dict] = []

    def __enter__(self):
        self._plan, self._cross = body_stage.plan_feet, steps._first_crossing

        def plan(*args, **kwargs):
            self.people.append({"crossings": []})
            out = self._plan(*args, **kwargs)
            self.people[-1]["plan"] = out
            return out

        def cross(values, t_from):
            t = self._cross(values, t_from)
            if self.people:
                self.people[-1]["crossings"].append((np.array(values), t_from, t))
            return t

        body_stage.plan_feet, steps._first_crossing = plan, cross
        return self

    def __exit__(self, *exc):
        body_stage.plan_feet, steps._first_crossing = self._plan, self._cross


def _crossing(person: dict, step) -> tuple:
    """The trigger crossing that started ``step`` (its lift-off frame)."""
    return next(c for c in person["crossings"]
                if c[2] is not None and abs(c[2] - step.t0 * FPS) < 1e-6)  # fmt: skip


def line5(predictor: ScenePredictor, moved: float) -> dict:
    """examples/line5.json with its preset as the model set's own force (``preset_force``)
    and person 1 moved ``moved`` m along +y."""
    scene = json.loads((REPO / "examples" / "line5.json").read_text())
    push = load_scene(scene).pushes[0]
    spec = scene["pushes"][0]
    spec["force_N"] = [float(v) for v in preset_force(push, scene.get("fps", 60),
                                                      predictor.presets())]  # fmt: skip
    spec.pop("preset")
    spec.pop("direction_deg", None)
    scene["people"][1]["position_m"][1] += moved
    return scene


def run(predictor: ScenePredictor, moved: float):
    with _Recorder() as rec:
        prediction = predictor.predict(load_scene(line5(predictor, moved)))
    pos = np.stack([prediction.positions(name) for name in prediction.names])
    return pos, rec.people


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default=None, help="model folder (default: models/)")
    parser.add_argument("--person", type=int, default=None, help="steps of this person only")
    parser.add_argument("--move-m", type=float, default=0.001,
                        help="person 1's shift (m; default 0.001)")  # fmt: skip
    args = parser.parse_args(argv)
    predictor = ScenePredictor(args.models) if args.models else ScenePredictor()
    base, base_rec = run(predictor, 0.0)
    moved, moved_rec = run(predictor, args.move_m)
    moved[1, ..., 1] -= args.move_m
    change = np.linalg.norm(moved - base, axis=-1)  # (N, T, 22) m
    print(f"examples/line5.json, person 1 moved {args.move_m * 1000:g} mm along +y")
    for n in range(len(change)):
        t, j = np.unravel_index(change[n].argmax(), change[n].shape)
        print(f"person {n}: hip {change[n, :, 0].max() * 100:.2f} cm, any joint "
              f"{change[n].max() * 100:.2f} cm (joint {j}, frame {t})")  # fmt: skip
    people = range(len(change)) if args.person is None else [args.person]
    for n in people:
        a, b = base_rec[n], moved_rec[n]
        print(f"\nperson {n}: {len(a['plan'].steps)} / {len(b['plan'].steps)} steps")
        for sa, sb in zip(a["plan"].steps, b["plan"].steps, strict=False):
            ca, cb = _crossing(a, sa), _crossing(b, sb)
            k = int(ca[2])
            slope = (ca[0][min(k + 1, len(ca[0]) - 1)] - ca[0][k]) * FPS
            print(f"  foot {sa.foot} {sa.kind:7s} lift-off {sa.t0:.4f} → {sb.t0:.4f} s "
                  f"({(sb.t0 - sa.t0) * 1000:+.1f} ms), landing {(sb.t1 - sa.t1) * 1000:+.1f} ms "
                  f"and {np.linalg.norm(sb.end - sa.end) * 100:.2f} cm away; length "
                  f"{np.linalg.norm(sa.end - sa.start) * 100:.1f} cm, lift {sa.lift * 100:.2f} → "
                  f"{sb.lift * 100:.2f} cm; trigger at frame {k}: {ca[0][k]:+.5f} → "
                  f"{cb[0][k]:+.5f}, slope {slope:+.3f} /s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
