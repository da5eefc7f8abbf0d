"""Fuzz the scene loader, the predictor and ``ldp predict`` with mutated scenes.

    .venv/bin/python scripts/studies/fuzz_scenes.py [--count 2200] [--seed 0] [--cli-every 5]

Every case is a small valid scene (1-4 people, 2-30 frames; 2 s for half of the pushes
inside the limits, so that their reaction is predicted, not only its start) with one to
three mutations:
numbers at and beyond the limits (masses, positions, forces, frictions, frame counts,
spacings, stacked pushes), wrong types, missing and unknown keys, unsafe person names,
broken JSON text (duplicate keys, deep nesting, huge integers) and bad BVH poses (far from
the floor, a frame time of 2.5 s, a folder, ``/dev/zero``, a missing or too long path).
Each case must end one of two ways:

* **refused**: ``load_scene`` raises ``SceneError``, one line starting ``scene: ``;
* **predicted**: ``ScenePredictor.predict`` gives finite motion, no joint more than 1 cm under the
  floor, no hip faster than 10 m/s.

Anything else is a failure: another exception (**crash**), a case that takes longer than
``--timeout`` s (**hang**), an error raised by the prediction after loading passed (**late**)
or unbounded motion (**absurd**). Every ``--cli-every``-th case also runs through ``ldp
predict --out <tmp>/new/parents/out``: it must exit 0 with a complete folder or 2 with one
``ldp: error:`` line, and leave no parent folder behind when it fails. Prints a summary;
exits 1 if anything failed. ``tests/core/test_fuzz_scenes.py`` runs a few hundred cases.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ldp_core.bvh import Motion, write_bvh
from ldp_core.errors import SceneError
from ldp_core.scene import LIMITS, default_pose, load_scene

FLOOR_TOLERANCE_M = 0.01
MAX_HIP_SPEED_M_S = 10.0
OUTCOMES = ("refused", "predicted", "crash", "hang", "late", "absurd", "cli")


class Case(NamedTuple):
    """One mutated scene: its JSON text and what was done to it."""

    text: str
    mutations: list[str]


def bvh_fixtures(folder: Path) -> dict[str, str]:
    """BVH pose paths of every kind the mutations use (written into ``folder``)."""
    body = default_pose()
    paths = {"good": folder / "good.bvh", "sunk": folder / "sunk.bvh", "high": folder / "high.bvh"}
    write_bvh(paths["good"], body)
    for key, dz in (("sunk", -5.0), ("high", 100.0)):
        write_bvh(paths[key], Motion(body.offsets, body.root_positions + [0, 0, dz],
                                     body.rotations))  # fmt: skip
    slow = folder / "slow.bvh"
    slow.write_text(paths["good"].read_text().replace("Frame Time: 0.016667", "Frame Time: 2.5"))
    (folder / "dir.bvh").mkdir(exist_ok=True)
    out = {key: str(path) for key, path in paths.items()}
    out.update(slow=str(slow), folder=str(folder / "dir.bvh"), missing=str(folder / "no.bvh"),
               device="/dev/zero", long="x" * 5000 + ".bvh")  # fmt: skip
    return out


def base_scene(rng: np.random.Generator) -> dict:
    n = int(rng.integers(1, 5))
    fps = int(rng.choice([24, 25, 30, 50, 60]))
    people = [{"name": f"p{i}", "mass_kg": float(rng.uniform(50, 110)), "pose": "default",
               "position_m": [0.6 * i, float(rng.uniform(-0.1, 0.1))],
               "heading_deg": float(rng.uniform(-30, 30))} for i in range(n)]  # fmt: skip
    frames = int(rng.integers(2, 31))
    pushes = []
    for _ in range(int(rng.integers(0, 3))):
        start = int(rng.integers(0, frames - 1))
        push = {"person": f"p{int(rng.integers(0, n))}", "start_frame": start,
                "duration_frames": int(rng.integers(1, frames - start + 1))}  # fmt: skip
        if rng.random() < 0.5:
            push.update(preset=str(rng.choice(["weak", "medium", "strong"])),
                        direction_deg=float(rng.uniform(-180, 180)))  # fmt: skip
        else:
            push["force_N"] = [float(v) for v in rng.normal(0, 200, size=3)]
        pushes.append(push)
    return {"version": 1, "fps": fps, "frames": frames, "people": people, "pushes": pushes}


_NUMBERS = [5e-324, 0, -5, 1e-9, 1e308, 10**400, 1e4 + 1, 19.9, 1000, 5000, 1e6, "80", True,
            None, [80], float("nan")]  # fmt: skip
_NAMES = ["a\\b", "c:d", "e/f", "CON", "nul.x", ".", "..", "lone\ud800", "n\x00b", "t\tab",
          "\U0001f600" * 63, "x" * 64, "trail.", " lead", "", 7]  # fmt: skip


def _pick(rng: np.random.Generator, options: list):
    return options[int(rng.integers(0, len(options)))]


def _mutate(data: dict, rng: np.random.Generator, bvh: dict[str, str]) -> str:
    """Apply one random mutation to ``data`` in place (or mark a text mutation); its name."""
    people, pushes = data["people"], data["pushes"]
    person = people[int(rng.integers(0, len(people)))]
    pick = int(rng.integers(0, 30))
    if pick == 0:
        person["mass_kg"] = _NUMBERS[int(rng.integers(0, len(_NUMBERS)))]
        return f"mass={person['mass_kg']!r:.40}"
    if pick == 1:
        person["mass_kg"] = float(rng.choice([LIMITS.min_mass_kg, LIMITS.max_mass_kg]))
        return "mass at a limit"
    if pick == 2:
        person["position_m"] = [float(rng.choice([1e308, 2e4, -1e4, 9999.0])), 0.0]
        return "far position"
    if pick == 3:
        spacing = float(rng.uniform(0.0, 0.6))
        for i, p in enumerate(people):
            p["position_m"] = [spacing * i, 0.0]
        return f"spacing {spacing:.2f}"
    if pick == 4 and pushes:
        push = pushes[int(rng.integers(0, len(pushes)))]
        if "force_N" in push:
            push["force_N"] = [
                v * float(rng.choice([5, 10, 30, 100, 1e6])) for v in push["force_N"]
            ]
        return "strong force"
    if pick == 5 and pushes:
        data["pushes"] = pushes * int(rng.choice([2, 5, 10, 50]))
        return "stacked pushes"
    if pick == 6:
        data["friction"] = _NUMBERS[int(rng.integers(0, len(_NUMBERS)))]
        return f"friction={data['friction']!r:.40}"
    if pick == 7:
        data["friction"] = float(rng.choice([LIMITS.min_friction, LIMITS.max_friction]))
        return "friction at a limit"
    if pick == 8:
        data["frames"] = _pick(rng, [0, 1, -3, 3601, 10**40, 2.5, "60"])
        return f"frames={data['frames']!r:.30}"
    if pick == 9:
        data["fps"] = _pick(rng, [0, 29, 60.0, True, "60"])
        return f"fps={data['fps']!r}"
    if pick == 10:
        person["name"] = _NAMES[int(rng.integers(0, len(_NAMES)))]
        return f"name={person['name']!r:.20}"
    if pick == 11:
        data["version"] = _pick(rng, [True, 2, "1", 1.0])
        return f"version={data['version']!r}"
    if pick == 12:
        key = str(rng.choice(["bvh_good", "sunk", "high", "slow", "folder", "missing",
                              "device", "long"]))  # fmt: skip
        person["pose"] = {"bvh": bvh["good" if key == "bvh_good" else key]}
        return f"bvh {key}"
    if pick == 13:
        person["pose"] = {"default": True, "height_m": float(rng.choice([0.5, 1.0, 2.3, 3]))}
        return "height"
    if pick == 14 and pushes:
        push = pushes[int(rng.integers(0, len(pushes)))]
        push["height_m"] = float(rng.choice([0.0, 0.3, 2.2, 5.0]))
        return "push height"
    if pick == 15 and pushes:
        push = pushes[int(rng.integers(0, len(pushes)))]
        push["start_frame"] = _pick(rng, [-1, data["frames"], 10**30])
        return "start frame"
    if pick == 16 and pushes:
        push = pushes[int(rng.integers(0, len(pushes)))]
        push["duration_frames"] = _pick(rng, [0, 1, 10**30])
        return "duration"
    if pick == 17:
        rows = [[float(v) for v in rng.normal(0, float(rng.choice([100, 3000, 1e6])), 4)]
                for _ in range(int(rng.integers(1, 30)))]  # fmt: skip
        data["pushes"] = [
            {"person": people[0].get("name", "p0"), "start_frame": 0, "generalized": rows}
        ]
        return "generalized rows"
    if pick == 18:
        person.pop(str(rng.choice(["name", "mass_kg", "pose"])), None)
        return "missing key"
    if pick == 19:
        person[str(rng.choice(["heading", "mass", "x"]))] = 1
        return "unknown key"
    if pick == 20:
        data["_text"] = str(rng.choice(["duplicate", "deep", "huge int", "truncated"]))
        return f"text {data['_text']}"
    if pick == 21:
        person["heading_deg"] = float(rng.choice([1e308, 4000.0, -720.0]))
        return "heading"
    if pick == 22 and pushes:
        push = pushes[int(rng.integers(0, len(pushes)))]
        push["preset"] = str(rng.choice(["strong", "huge", ""]))
        push.pop("force_N", None)
        return "preset"
    if 24 <= pick <= 26:  # a push inside the limits, up to them
        frames, fps = data["frames"], data["fps"]
        if isinstance(frames, bool) or not isinstance(frames, int) or not 2 <= frames <= 3600:
            frames = 2  # an earlier mutation broke it: the scene is refused anyway
        if fps not in (24, 25, 30, 50, 60) or isinstance(fps, bool):
            fps = 60
        mass = person.get("mass_kg")
        if isinstance(mass, bool) or not isinstance(mass, (int, float)) or not 1 < mass < 1e3:
            mass = 70.0
        if data["frames"] == frames and rng.random() < 0.5:  # 2 s: the reaction, not its start
            data["frames"] = frames = max(frames, 2 * fps)
        start = int(rng.integers(0, frames))
        duration = int(rng.integers(1, frames - start + 1))
        impulse = float(rng.uniform(0.3, 1.0)) * min(
            LIMITS.max_delta_v_m_s * mass, LIMITS.max_impulse_ns
        )
        force = min(impulse * fps / duration, LIMITS.max_force_n)
        angle = float(rng.uniform(-np.pi, np.pi))
        pushes.append({"person": person.get("name", "p0"), "start_frame": start,
                       "duration_frames": duration, "height_m": float(rng.uniform(0.3, 2.2)),
                       "force_N": [force * np.cos(angle), force * np.sin(angle), 0.0]})  # fmt: skip
        return f"push at {force:.0f} N for {duration} frames"
    if pick == 27:
        for i, p in enumerate(people):
            p["position_m"] = [LIMITS.min_hip_distance_m * 1.001 * i, 0.0]
        return "closest line"
    count = int(rng.choice([10, 20, 30]))
    for i in range(len(people), count):
        people.append({"name": f"q{i}", "mass_kg": 70.0, "pose": "default",
                       "position_m": [0.5 * (i % 8), 1.0 + 0.5 * (i // 8)]})  # fmt: skip
    return f"{count} people"


def _text(data: dict) -> str:
    kind = data.pop("_text", None)
    text = json.dumps(data, allow_nan=True)
    if kind == "duplicate":
        return text.replace('"mass_kg": ', '"mass_kg": -5, "mass_kg": ', 1)
    if kind == "deep":
        return text[:-1] + ', "description": ' + "[" * 3000 + "]" * 3000 + "}"
    if kind == "huge int":
        return text.replace('"version": 1', '"version": ' + "1" * 5000, 1)
    if kind == "truncated":
        return text[: len(text) // 2]
    return text


def mutated_scenes(count: int, seed: int, bvh: dict[str, str]) -> list[Case]:
    """``count`` cases from ``seed`` (the same seed gives the same cases)."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(count):
        data = base_scene(rng)
        done = [_mutate(data, rng, bvh) for _ in range(int(rng.integers(1, 4)))]
        try:
            text = _text(copy.deepcopy(data))
        except (ValueError, TypeError):  # e.g. a lone surrogate name stays a str: dumps works
            text = "{}"
        cases.append(Case(text, done))
    return cases


def motion_problem(prediction) -> str | None:
    """Why a prediction is not bounded, or None."""
    fps = prediction.scene.fps
    for name in prediction.names:
        pos = prediction.positions(name)
        if not np.all(np.isfinite(pos)):
            return f"{name!r}: not finite"
        if pos[..., 2].min() < -FLOOR_TOLERANCE_M:
            return f"{name!r}: a joint {-pos[..., 2].min():.3f} m under the floor"
        speed = np.linalg.norm(np.diff(pos[:, 0], axis=0), axis=-1) * fps
        if speed.size and speed.max() > MAX_HIP_SPEED_M_S:
            return f"{name!r}: hip speed {speed.max():.3g} m/s"
    return None


class _Timeout(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float):
    if seconds <= 0 or not hasattr(signal, "SIGALRM"):
        yield
        return

    def alarm(signum, frame):
        raise _Timeout()

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_case(case: Case, path: Path, predictor, timeout_s: float = 60.0) -> tuple[str, str]:
    """(outcome, detail) of one case through ``load_scene`` and ``predictor.predict``."""
    path.write_text(case.text, encoding="utf-8", errors="surrogatepass")
    stage = "load"
    try:
        with _time_limit(timeout_s):
            try:
                scene = load_scene(path)
            except SceneError as exc:
                text = str(exc)
                if "\n" in text or not text.startswith("scene: "):
                    return "crash", f"refusal not one 'scene: ' line: {text[:200]!r}"
                return "refused", text
            stage = "predict"
            prediction = predictor.predict(scene)
    except _Timeout:
        return "hang", f"more than {timeout_s:g} s in {stage}"
    except Exception as exc:  # noqa: BLE001 - every other exception is what we look for
        kind = "crash" if stage == "load" else "late"
        return kind, f"{type(exc).__name__}: {str(exc)[:200]}"
    problem = motion_problem(prediction)
    return ("absurd", problem) if problem else ("predicted", "")


def run_cli(path: Path, work: Path) -> str | None:
    """Why ``ldp predict`` on the scene misbehaved, or None."""
    from ldp_core.cli import main

    parent = work / "new"
    out = parent / "parents" / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(["predict", str(path), "--out", str(out)])
        except Exception as exc:  # noqa: BLE001
            status, trace = -1, traceback.format_exc(limit=3)
            err.write(f"{type(exc).__name__}: {exc}\n{trace}")
    lines = [line for line in err.getvalue().splitlines() if not line.startswith("[")]  # progress
    problem = None
    if status == 0:
        marker = out / ".ldp-output.json"
        if not marker.is_file() or not all(
            (out / f).is_file() for f in json.loads(marker.read_text())["files"]
        ):
            problem = "exit 0 without a complete folder"
    elif status == 2:
        if len(lines) != 1 or not lines[0].startswith("ldp: error: "):
            problem = f"exit 2 without one error line: {lines[:3]}"
        elif parent.exists():
            problem = "a failed run left its --out parent folders"
    else:
        problem = f"exit {status}: {' | '.join(lines)[:300]}"
    if parent.exists():
        import shutil

        shutil.rmtree(parent)
    return problem


def fuzz(count: int, seed: int, cli_every: int = 5, timeout_s: float = 60.0, log=print) -> dict:
    """Run ``count`` cases; returns ``{"counts": {outcome: n}, "failures": [...]}``."""
    from ldp_core.predict import ScenePredictor

    predictor = ScenePredictor()
    counts = dict.fromkeys(OUTCOMES, 0)
    failures = []
    with tempfile.TemporaryDirectory(prefix="ldp_fuzz_") as tmp:
        work = Path(tmp)
        bvh = bvh_fixtures(work)
        cases = mutated_scenes(count, seed, bvh)
        for k, case in enumerate(cases):
            path = work / "scene.json"
            outcome, detail = run_case(case, path, predictor, timeout_s)
            counts[outcome] += 1
            if outcome not in ("refused", "predicted"):
                failures.append({"case": k, "outcome": outcome, "detail": detail,
                                 "mutations": case.mutations})  # fmt: skip
            if cli_every and k % cli_every == 0 and outcome in ("refused", "predicted"):
                problem = run_cli(path, work)
                if problem:
                    counts["cli"] += 1
                    failures.append({"case": k, "outcome": "cli", "detail": problem,
                                     "mutations": case.mutations})  # fmt: skip
            if log and (k + 1) % 100 == 0:
                log(f"[fuzz] {k + 1}/{count}: " + ", ".join(f"{o} {n}" for o, n in
                                                          counts.items() if n))  # fmt: skip
    return {"counts": counts, "failures": failures}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=2200, help="cases (default 2200)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--cli-every",
        type=int,
        default=5,
        help="run every N-th case through ldp predict too (default 5; 0: none)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="seconds per case before it counts as a hang (default 60)",
    )
    parser.add_argument("--json", help="also write the summary and the failures here")
    args = parser.parse_args(argv)  # fmt: skip
    start = time.perf_counter()
    result = fuzz(args.count, args.seed, args.cli_every, args.timeout,
                  log=lambda m: print(m, file=sys.stderr, flush=True))  # fmt: skip
    counts = result["counts"]
    cli_runs = len(range(0, args.count, args.cli_every)) if args.cli_every else 0
    print(f"{args.count} cases (seed {args.seed}) in {time.perf_counter() - start:.0f} s: "
          f"{counts['refused']} refused at load, {counts['predicted']} predicted bounded; "
          f"failures: {counts['crash']} crashed, {counts['hang']} hung, {counts['late']} "
          f"failed after loading, {counts['absurd']} absurd motion, {counts['cli']} of up "
          f"to {cli_runs} CLI runs misbehaved")  # fmt: skip
    for failure in result["failures"][:40]:
        print(f"  case {failure['case']} {failure['outcome']}: {failure['detail']} "
              f"({'; '.join(failure['mutations'])})")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1, default=str) + "\n")
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
