"""Derive the scene limits that the current physics can honour (``ldp_core/scene.py``).

    .venv/bin/python scripts/derive_limits.py [--models models/] [--json out/limits.json]

Sweeps one quantity at a time on small scenes and predicts each with the shipped model
(``Predictor.predict``: the IPM rollout of ``Predictor.simulate`` plus restoration, because
the joints come from the restored body). A scene is *bounded* when every joint position is
finite, no joint is more than ``FLOOR_TOLERANCE_M`` under the floor and no hip moves faster
than ``MAX_HIP_SPEED_M_S``. Sweeps, in this order (each uses the limits found before it):

1. ``delta_v``: one push of impulse ``J`` on a 75 kg person alone and at the back of a line
   of five 0.45 m apart; the limit is on ``J / m`` (m/s,
   the speed the push alone would give the body), checked at 1, 10 and 60 frames;
2. ``force``: the shortest push (one frame at 60 fps) on the heaviest person, up to the
   force at which the ``delta_v`` limit is reached;
3. ``mass``: a line of five 0.45 m apart, the back one pushed at the ``delta_v`` limit;
4. ``spacing``: the same line at the lightest mass, closer and closer;
5. ``friction``: one person under a 300 N push for 10 frames.

Each sweep walks a grid from the safe end and stops at the first unbounded value; the limit
is the last bounded grid value. Then every combination of the extremes (lightest/heaviest,
closest line, strongest impulse as one short and as one long push, lowest/highest push
height, lowest/highest friction) is predicted; the script exits 1 if any fails.
Prints the constants to paste into ``ldp_core/scene.py`` (section "Limits").
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import warnings

import numpy as np

from ldp_core.predict import Predictor
from ldp_core.scene import Limits, load_scene

FLOOR_TOLERANCE_M = 0.01
MAX_HIP_SPEED_M_S = 10.0
FPS = 60
FRAMES = 120
#: The delta_v limit is the last bounded value divided by this (the other sweeps and the
#: corners run at the limit, so they have no margin of their own).
SAFETY = 2.0
#: Masses the limits must allow (kg): light and heavy adults and the middle. The delta_v
#: limit is derived over them; the mass sweeps then go outwards from them.
REQUIRED_MASS_KG = (40.0, 75.0, 150.0)
#: The mass of the force sweep (kg): the heaviest required.
HEAVY = 150.0


def scene(people, pushes, friction=None) -> dict:
    data = {"version": 1, "fps": FPS, "frames": FRAMES, "people": people, "pushes": pushes}
    if friction is not None:
        data["friction"] = friction
    return data


def line(n: int, spacing: float, mass: float) -> list[dict]:
    return [
        {"name": f"p{i}", "mass_kg": mass, "pose": "default", "position_m": [spacing * i, 0.0]}
        for i in range(n)
    ]


def push(force: float, frames: int, person: str = "p0", height: float = 1.3) -> dict:
    return {"person": person, "start_frame": 5, "duration_frames": frames,
            "force_N": [force, 0.0, 0.0], "height_m": height}  # fmt: skip


def check(predictor: Predictor, data: dict) -> tuple[bool, str]:
    """(bounded?, what was measured) of one scene."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prediction = predictor.predict(load_scene(data, limits=Limits.unbounded()))
        except Exception as exc:  # noqa: BLE001 - a blow-up is a measurement here
            return False, f"{type(exc).__name__}: {str(exc)[:60]}"
    low, fastest = np.inf, 0.0
    for name in prediction.names:
        pos = prediction.positions(name)
        if not np.all(np.isfinite(pos)):
            return False, "not finite"
        low = min(low, float(pos[..., 2].min()))
        fastest = max(fastest, float(np.linalg.norm(np.diff(pos[:, 0], axis=0), axis=-1).max()))
    fastest *= FPS
    ok = low >= -FLOOR_TOLERANCE_M and fastest <= MAX_HIP_SPEED_M_S
    return ok, f"lowest joint {low:+.3f} m, hip speed {fastest:.2f} m/s"


def sweep(label: str, grid, variants, predictor) -> float:
    """The last grid value before the first one at which any variant is unbounded (the grid
    runs from the safe end); ``variants(value)`` → scenes."""
    last = None
    for value in grid:
        results = [check(predictor, data) for data in variants(value)]
        bad = [info for ok, info in results if not ok]
        worst = bad[0] if bad else max((info for _, info in results), key=len)
        print(f"  {label} {value:g}: {'UNBOUNDED' if bad else 'ok'} ({worst})", flush=True)
        if bad:
            break
        last = value
    if last is None:
        raise SystemExit(f"{label}: even the safest value {grid[0]} is unbounded")
    return float(last)


def pushed_line(n, spacing, mass, dv, frames, height, max_force=np.inf, friction=None):
    """A line of ``n``, the back one pushed forward with impulse ``dv · mass`` (force capped)."""
    force = min(dv * mass * FPS / frames, max_force)
    return scene(line(n, spacing, mass), [push(force, frames, height=height)], friction)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=None, help="model folder (default: models/)")
    parser.add_argument("--json", help="also write the limits and the corner checks here")
    args = parser.parse_args(argv)
    predictor = Predictor(args.models)

    masses = ", ".join(f"{m:g}" for m in REQUIRED_MASS_KG)
    print(f"1. delta_v = impulse / mass (m/s), {masses} kg, alone and at the back of a line")
    grid = [0.25, 0.5, 0.75, 1, 1.25, 1.5, 2, 2.5, 3, 3.5, 4, 5, 6, 8]
    dv_bounded = sweep(
        "delta_v",
        grid,
        lambda dv: [
            pushed_line(n, 0.45, m, dv, f, 1.3)
            for n in (1, 5)
            for m in REQUIRED_MASS_KG
            for f in (1, 10, 60)
        ],
        predictor,
    )
    max_dv = dv_bounded / SAFETY

    print(f"2. force (N): one frame at 60 fps, {HEAVY:g} kg, at 1.3 and 2.2 m")
    cap = max_dv * HEAVY * FPS
    grid = [f for f in (1000, 2000, 3000, 5000, 7000, 10000, 15000, 20000) if f < cap] + [cap]
    max_force = sweep(
        "force",
        grid,
        lambda f: [scene(line(1, 0.5, HEAVY), [push(f, 1, height=h)]) for h in (1.3, 2.2)],
        predictor,
    )

    print("3. mass (kg): a line of 5, 0.45 m apart, the back one pushed at the limits")

    def by_mass(m):
        return [
            pushed_line(5, 0.45, m, max_dv, f, h, max_force) for f in (1, 10) for h in (1.3, 2.2)
        ]

    low, high = min(REQUIRED_MASS_KG), max(REQUIRED_MASS_KG)
    grid = [low] + [m for m in (35, 30, 25, 20, 15, 10, 7, 5, 3, 2, 1) if m < low]
    min_mass = sweep("mass", grid, by_mass, predictor)
    grid = [high] + [m for m in (175, 200, 250, 300, 400, 500) if m > high]
    max_mass = sweep("mass", grid, by_mass, predictor)

    print("4. spacing (m): the line of 5 at the lightest and the heaviest mass")
    min_spacing = sweep(
        "spacing",
        [0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2, 0.15],
        lambda s: [
            pushed_line(5, s, m, max_dv, f, 1.3, max_force)
            for m in (min_mass, max_mass)
            for f in (1, 10)
        ],
        predictor,
    )

    print("5. friction (N·s/m): one person, lightest and heaviest, pushed at the limit")

    def by_friction(mu):
        return [
            pushed_line(1, 0.5, m, max_dv, 10, 1.3, max_force, mu) for m in (min_mass, max_mass)
        ]

    grid = [100, 150, 200, 300, 500, 700, 1000, 2000, 5000]
    max_friction = sweep("friction", grid, by_friction, predictor)
    grid = [10, 3, 1, 0.3, 0.1, 0.03, 0.01]
    min_friction = sweep("friction", grid, by_friction, predictor)

    limits = {
        "max_delta_v_m_s": max_dv,
        "min_mass_kg": min_mass,
        "max_mass_kg": max_mass,
        "max_force_n": max_force,
        "min_hip_distance_m": min_spacing,
        "min_friction": min_friction,
        "max_friction": max_friction,
    }
    print("6. corners: every combination of the extremes, a line of 5 at the closest spacing")
    corners, failed = [], 0
    for mass, mu, height, frames in itertools.product(
        (min_mass, max_mass), (None, min_friction, max_friction), (0.3, 2.2), (1, 60)
    ):
        data = pushed_line(5, min_spacing, mass, max_dv, frames, height, max_force, mu)
        ok, info = check(predictor, data)
        failed += not ok
        corners.append({"mass_kg": mass, "friction": mu, "height_m": height,
                        "frames": frames, "ok": ok, "info": info})  # fmt: skip
        print(f"  mass {mass:g} friction {mu} height {height} {frames} frames: "
              f"{'ok' if ok else 'UNBOUNDED'} ({info})", flush=True)  # fmt: skip
    print("\n# Limits (ldp_core/scene.py, Limits):")
    for key, value in limits.items():
        print(f"{key}: float = {value:g}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"limits": limits, "corners": corners}, handle, indent=1)
    if failed:
        print(f"{failed} corner scene(s) unbounded: tighten the limits", file=sys.stderr)
        return 1
    print("all corners bounded")
    return 0


if __name__ == "__main__":
    sys.exit(main())
