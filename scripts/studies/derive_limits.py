"""Derive the scene limits that the current physics can honour (``ldp_core/scene.py``).

    .venv/bin/python scripts/studies/derive_limits.py [--models models/] [--json out/limits.json]

Sweeps one quantity at a time on small scenes (120 frames at 60 fps) and predicts each with
the model (``ScenePredictor.predict``: the IPM rollout of ``ScenePredictor.simulate`` plus the body,
because the joints come from the restored body), loaded and predicted with
``Limits.unbounded()`` (the current limits must not cap a sweep). A scene is *bounded* when
every joint is finite, none is more than ``FLOOR_TOLERANCE_M`` under the floor and no hip is
faster than ``MAX_HIP_SPEED_M_S`` (in a scene without pushes: ``STILL_HIP_SPEED_M_S``).
Each sweep walks
a grid from the safe end, predicts every variant scene at each value and stops at the first
value where any variant is unbounded; the limit is the last bounded value. In this order,
each sweep at the limits found before it:

1. ``max_impulse_ns``, Σ impulse on one person: the heaviest required mass, alone and at
   the back of a line of five 0.33 m apart (the closest in the recordings), one push of 1
   and 10 frames at 1.3 m and at 1.55 m;
2. ``max_delta_v_m_s``, Σ impulse / mass of the pushes on one person (the speed they alone
   would give the body): the same at the light and middle required masses, the impulse at
   most the limit of step 1 (both bind together: a scene is refused by the first it
   breaks; swept alone, 2.5 m/s failed only as 187.5 N·s on 75 kg, beyond that limit);
3. ``max_force_n``, the force acting at once: one-frame pushes at 1.3 m and 1.55 m on the
   heaviest required mass;
4. ``min_mass_kg`` / ``max_mass_kg``: one person alone and the line of five, the back one
   pushed at the limits (1 and 10 frames, at 1.3 m and 1.55 m), outwards from the required
   masses;
5. ``min_height_m`` / ``max_height_m``: the default body scaled (head joint height), one
   person standing still and pushed at the limits, outwards from the shipped 1.58 m; the
   limit is reported as the body's head joint above its lowest joint;
6. ``min_hip_distance_m``: that line at the lightest and heaviest mass, closer and closer,
   each on the learned floor friction and 10 % off it (``ROBUST_FRICTION``);
7. ``min_friction`` / ``max_friction``: the lightest and the heaviest alone and in the
   closest line, pushed at the limits for 10 frames at 1.3 m and for one at 1.55 m (the
   corner that failed at μ = 300 when only the first was swept), outwards from the model's
   learned μ ≈ 100 N·s/m; the step between the last bounded and the first unbounded grid
   value is then walked in tenths (``sweep``'s ``refine``: a walk, not a bisection; in a
   line too close the motion is not monotone in μ: 0.30 m apart, 118.6 was bounded, 120
   not, 121.8 again).

Then every combination of the extremes (lightest / heaviest, the closest line, the model's
/ the lowest / the highest friction, a push at 0.3 m / 1.55 m, as one frame / 60 frames at
the impulse limits) is predicted; the script exits 1 if any is unbounded. It prints the
values to put into ``Limits`` in ``ldp_core/scene.py``. ``--resume limits.json --from-step
7`` takes steps 1-6 from an earlier run's ``--json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

from ldp_core.kinematics import motion_positions
from ldp_core.predict import ScenePredictor
from ldp_core.scene import Limits, default_pose, load_scene

FLOOR_TOLERANCE_M = 0.01
MAX_HIP_SPEED_M_S = 10.0
#: In a scene without pushes nobody may move faster than this (m/s; the rest speed).
STILL_HIP_SPEED_M_S = 0.05
FPS = 60
FRAMES = 120
#: Masses the limits must allow (kg): a light adult, the middle, a heavy adult (the FZJ
#: recordings: 63-120 kg). The push limits are derived on them; the mass sweeps go outwards.
LIGHT, MIDDLE, HEAVY = 40.0, 75.0, 120.0
#: The closest spacing the limits must allow (m): people in the FZJ recordings stand down to
#: 0.33 m apart (``examples/line5.json``).
CLOSE = 0.33
#: Push heights of the sweeps (m): the default upper back and the shipped body's head (a
#: push may act at most at the pushed person's head joint height, ``load_scene``).
HEIGHTS = (1.3, 1.55)
#: The spacing must hold on floors a little off the learned friction too (factors of μ): at
#: the learned μ alone a line 0.30 m apart was bounded by chance (μ = 100: NaN; 0.9 μ: a
#: joint 19 cm under the floor; 0.33 m apart: bounded at all three).
ROBUST_FRICTION = (0.9, 1.0, 1.1)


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


_CHECKED: dict[str, tuple[bool, str]] = {}


def check(predictor: ScenePredictor, data: dict) -> tuple[bool, str]:
    """(bounded?, what was measured) of one scene (each scene predicted once: a capped push
    repeats scenes along a sweep)."""
    key = json.dumps(data, sort_keys=True)
    if key not in _CHECKED:
        _CHECKED[key] = _check(predictor, data)
    return _CHECKED[key]


def _check(predictor: ScenePredictor, data: dict) -> tuple[bool, str]:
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
    if not data["pushes"]:  # nobody pushed: everybody stands still
        ok = ok and fastest <= STILL_HIP_SPEED_M_S
    return ok, f"lowest joint {low:+.3f} m, hip speed {fastest:.2f} m/s"


def sweep(label: str, grid, variants, predictor, refine: bool = False) -> float:
    """The last grid value before the first one at which any variant is unbounded (the grid
    runs from the safe end); ``variants(value)`` → scenes. With ``refine`` the step between
    that value and the first unbounded one is then walked the same way in about ten steps
    (of 1, 2 or 5 × 10^k, ``fine_step``), from the bounded end — a walk, not a bisection:
    the motion need not be monotone in the value — so that the limit is the physics', not
    the grid's step."""

    def bounded(value) -> bool:
        results = [check(predictor, data) for data in variants(value)]
        bad = [info for ok, info in results if not ok]
        worst = bad[0] if bad else max((info for _, info in results), key=len)
        print(f"  {label} {value:g}: {'UNBOUNDED' if bad else 'ok'} ({worst})", flush=True)
        return not bad

    last, first_bad = None, None
    for value in grid:
        if not bounded(value):
            first_bad = value
            break
        last = value
    if last is None:
        raise SystemExit(f"{label}: even the safest value {grid[0]} is unbounded")
    if refine and first_bad is not None:
        step = fine_step(abs(first_bad - last))
        up = first_bad > last
        k = math.floor(last / step) + 1 if up else math.ceil(last / step) - 1
        while (k * step < first_bad) if up else (k * step > first_bad):
            if not bounded(k * step):
                break
            last = k * step
            k += 1 if up else -1
    return float(last)


def fine_step(span: float) -> float:
    """A round step (1, 2 or 5 × 10^k) of about a tenth of ``span``."""
    exponent = math.floor(math.log10(span / 10))
    for mantissa in (1, 2, 5, 10):
        if mantissa * 10.0**exponent >= span / 10 * 0.99:
            return mantissa * 10.0**exponent
    return 10.0 ** (exponent + 1)


def stature(height_m: float, outwards: int) -> float:
    """Head joint above the lowest joint (m) of the default body scaled to ``height_m``: the
    measure ``load_scene`` bounds, for every pose; to the mm, rounded outwards (-1: down,
    +1: up) so that the swept body itself is inside the limit."""
    pos = motion_positions(default_pose(height_m))[0]
    mm = float(pos[5, 2] - pos[:, 2].min()) * 1000
    return (math.floor(mm) if outwards < 0 else math.ceil(mm)) / 1000


def pushed_line(n, spacing, mass, frames, height, dv, impulse=np.inf, force=np.inf, mu=None):
    """A line of ``n``, the back one pushed forward for ``frames`` at ``height`` m with the
    impulse ``min(dv · mass, impulse)``, its force capped at ``force``."""
    newtons = min(min(dv * mass, impulse) * FPS / frames, force)
    return scene(line(n, spacing, mass), [push(newtons, frames, height=height)], mu)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default=None, help="model folder (default: models/)")
    parser.add_argument("--json", help="also write the limits and the corner checks here")
    parser.add_argument("--resume", help="the --json of an earlier run: take its limits for")
    parser.add_argument("--from-step", type=int, default=1,
                        help="first step to measure; earlier ones come from --resume "
                        "(default: %(default)s)")  # fmt: skip
    args = parser.parse_args(argv)
    known = json.loads(Path(args.resume).read_text())["limits"] if args.resume else {}
    if args.from_step > 1 and not known:
        parser.error("--from-step needs --resume")
    # Unbounded: predict() checks the pushes against these limits, not the current ones.
    predictor = ScenePredictor(args.models, limits=Limits.unbounded())
    limits = dict(known)

    def step(number: int, title: str, keys: tuple, derive) -> tuple:
        """Run one step (or take its limits from --resume); returns its limits."""
        if number < args.from_step:
            print(f"{number}. {title}: from {args.resume}", flush=True)
            return tuple(limits[k] for k in keys)
        print(f"{number}. {title}", flush=True)
        values = derive()
        values = values if isinstance(values, tuple) else (values,)
        limits.update(zip(keys, values, strict=True))
        return values

    def run(label, grid, variants, refine=False):
        return sweep(label, grid, variants, predictor, refine)

    learned = float(predictor.core.forces["group"].friction_coefficient())

    (impulse,) = step(
        1,
        f"impulse (N·s): {HEAVY:g} kg, alone and at the back of a line",
        ("max_impulse_ns",),
        lambda: run(
            "impulse",
            [50, 100, 125, 150, 175, 200, 250, 300, 400],
            lambda j: [
                pushed_line(n, CLOSE, HEAVY, f, h, math.inf, j)
                for n in (1, 5)
                for f in (1, 10)
                for h in HEIGHTS
            ],
        ),
    )

    (dv,) = step(
        2,
        f"delta_v (m/s): {LIGHT:g} and {MIDDLE:g} kg, alone and at the back of a line, "
        "at most the impulse limit",
        ("max_delta_v_m_s",),
        lambda: run(
            "delta_v",  # up to where the light mass reaches the impulse limit
            [v for v in (0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 5, 6, 8) if v < impulse / LIGHT]
            + [impulse / LIGHT],
            lambda v: [
                pushed_line(n, CLOSE, m, f, h, v, impulse)
                for n in (1, 5)
                for m in (LIGHT, MIDDLE)
                for f in (1, 10)
                for h in HEIGHTS
            ],
        ),
    )

    def derive_force():
        cap = impulse * FPS
        grid = [f for f in (1000, 2000, 3000, 4000, 5000, 7000, 10000, 15000) if f < cap]
        return run(
            "force",
            grid + [cap],
            lambda f: [pushed_line(1, 0.5, HEAVY, 1, h, dv, impulse, f) for h in HEIGHTS],
        )

    (force,) = step(
        3,
        f"force (N): one frame, {HEAVY:g} kg, at {HEIGHTS[0]} and {HEIGHTS[1]} m",
        ("max_force_n",),
        derive_force,
    )

    def by_mass(m):
        return [pushed_line(n, CLOSE, m, f, h, dv, impulse, force)
                for n in (1, 5) for f in (1, 10) for h in HEIGHTS]  # fmt: skip

    def derive_mass():
        low = run(
            "mass", [LIGHT] + [m for m in (35, 30, 25, 20, 15, 10, 5, 2, 1) if m < LIGHT], by_mass
        )
        high = run(
            "mass", [HEAVY] + [m for m in (175, 200, 250, 300, 400, 500) if m > HEAVY], by_mass
        )
        return low, high

    min_mass, max_mass = step(
        4,
        f"mass (kg): a line of 5, {CLOSE} m apart, the back one pushed at the limits",
        ("min_mass_kg", "max_mass_kg"),
        derive_mass,
    )

    def by_height(h):
        body = {"default": True, "height_m": h}
        still = scene([{"name": "p0", "mass_kg": MIDDLE, "pose": body}], [])
        pushed = pushed_line(1, 0.5, MIDDLE, 10, min(1.3, 0.8 * h), dv, impulse, force)
        pushed["people"][0]["pose"] = body
        return [still, pushed]

    def derive_height():
        low = run("height", [1.58, 1.5, 1.4, 1.3, 1.2, 1.1, 1.0], by_height)
        high = run("height", [1.58, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3], by_height)
        return stature(low, -1), stature(high, +1)

    step(
        5,
        "body height (m, head joint above the floor): one person, still and pushed",
        ("min_height_m", "max_height_m"),
        derive_height,
    )

    (spacing,) = step(
        6,
        "spacing (m): the line of 5 at the lightest and the heaviest mass",
        ("min_hip_distance_m",),
        lambda: run(
            "spacing",
            [CLOSE, 0.3, 0.27, 0.25, 0.22, 0.2, 0.17, 0.15],
            lambda d: [
                pushed_line(5, d, m, f, 1.3, dv, impulse, force, learned * k)
                for m in (min_mass, max_mass)
                for f in (1, 10)
                for k in ROBUST_FRICTION
            ],
        ),
    )

    def by_friction(mu):
        return [pushed_line(n, spacing, m, f, h, dv, impulse, force, mu)
                for n in (1, 5) for m in (min_mass, max_mass)
                for f, h in ((10, HEIGHTS[0]), (1, HEIGHTS[1]))]  # fmt: skip

    def derive_friction():
        grid = [learned] + [mu for mu in (50, 30, 10, 3, 1, 0.3, 0.1, 0.03, 0.01) if mu < learned]
        low = run("friction", grid, by_friction, refine=True)
        grid = [learned] + [mu for mu in (150, 200, 300, 500, 700, 1000, 2000) if mu > learned]
        high = run("friction", grid, by_friction, refine=True)
        return low, high

    min_friction, max_friction = step(
        7,
        "friction (N·s/m): the closest line, lightest and heaviest, pushed at the limits",
        ("min_friction", "max_friction"),
        derive_friction,
    )

    print("8. corners: every combination of the extremes, a line of 5 at the closest spacing")
    corners, failed = [], 0
    for mass, mu, height, frames in itertools.product(
        (min_mass, max_mass), (None, min_friction, max_friction), (0.3, HEIGHTS[1]), (1, 60)
    ):
        data = pushed_line(5, spacing, mass, frames, height, dv, impulse, force, mu)
        ok, info = check(predictor, data)
        failed += not ok
        corners.append(
            {
                "mass_kg": mass,
                "friction": mu,
                "height_m": height,
                "frames": frames,
                "ok": ok,
                "info": info,
            }
        )
        print(
            f"  mass {mass:g} friction {mu} height {height} {frames} frames: "
            f"{'ok' if ok else 'UNBOUNDED'} ({info})",
            flush=True,
        )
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
