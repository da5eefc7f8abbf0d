"""Measure how much artist scenes move like the FZJ Push recordings (issue 14) → docs/REALISM.md.

For every trial of the split, an artist scene: every person's pose = frame 0 of their recorded
BVH, their mass, 60 fps, the recording's length; the pushed person (person 0) gets the preset
of the trial's label (group trials without one: medium) from behind (direction 0°) at 1.3 m
from frame 0 for the trial's push duration. Four columns are scored against the recording:
the recording itself, the artist scene (``ScenePredictor.predict_many``), the benchmark regime
(the dataset protocol exactly as ``ldp evaluate --model`` predicts it:
``runtime.predictor.load_predictor(...).predict(trial)``) and the frozen pose. The motion
statistics are ``ldp_core.realism``'s. Extra sections: 6 s shots of the same scenes (rest and
the standing pose at the end), side and front pushes, continuity of a 5-person line (and of
three more examples under 1 % stronger and weaker pushes), and
stick figures of a weak, a medium and a strong trial.

Usage: ``.venv/bin/python scripts/reports/realism_report.py [--split validation|eval] [--model DIR]
[--data DIR] [--out docs/REALISM.md] [--json docs/realism.json] [--only single|group]
[--no-figures] [--no-extras]``. Progress goes to stderr. Validation = the training trials
held out by ``carve_validation``; ``--split eval`` is for the closing table only.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import datetime
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ldp_core import realism
from ldp_core import scene as scene_module
from ldp_core.data import add_data_argument, load_trials
from ldp_core.evaluate import FrozenPredictor, prediction_positions
from ldp_core.metrics import MetricAccumulator
from ldp_core.predict import ScenePredictor, default_model_dir, preset_force
from ldp_core.provenance import git_state, script_command
from ldp_core.runtime.predictor import load_predictor
from ldp_core.scene import load_scene
from ldp_core.training.splits import carve_validation

REPO = Path(__file__).resolve().parents[2]
COLUMNS = ("recording", "artist", "benchmark", "frozen")
COLUMN_TITLES = {
    "recording": "recording",
    "artist": "artist",
    "benchmark": "benchmark regime",
    "frozen": "frozen",
}
LABELS = ("weak", "medium", "strong")
PUSH_HEIGHT_M = 1.3
LONG_FRAMES = 360  # 6 s shots
REST_WITHIN_S = 4.0
SIDE_DIRECTIONS = (0.0, 90.0, 180.0, -90.0)
CONTINUITY_SCENE = REPO / "examples" / "line5.json"
CONTINUITY_MOVE_M = 0.001
CONTINUITY_PUSH_SCALE = 1.01
CONTINUITY_LIMIT_M = 0.01
#: More shipped examples whose push is made 1 % stronger and weaker (the full set of 1 mm
#: moves is run on ``CONTINUITY_SCENE`` only): lines and a formation of other sizes.
CONTINUITY_PUSH_SCENES = ("line4.json", "line10_close.json", "diamond13.json")
BYSTANDER_LIMIT_M = 0.003  # docs/SCENES.md: unpushed bystanders, every joint within 3 mm
FIGURE_DIR = Path("img") / "realism"
RELAXED_HIP_DISTANCE_M = 0.15


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- trials and scenes


def split_trials(data, split: str, only: str | None) -> dict[str, list]:
    """{scenario: trials}: validation = ``carve_validation`` of the training split."""
    out = {}
    for scenario in ("single", "group"):
        if only not in (None, scenario):
            continue
        if split == "validation":
            out[scenario] = carve_validation(load_trials(data, scenario, "train"))[1]
        else:
            out[scenario] = load_trials(data, scenario, "eval")
    return out


def trial_label(trial) -> str:
    return trial.push_label or "medium"


def trial_scene(trial, frames: int | None = None, direction_deg: float = 0.0) -> dict:
    """The artist scene of a trial (module docstring), as a dict for ``load_scene``."""
    return {
        "version": 1,
        "fps": 60,
        "frames": int(frames or trial.num_frames),
        "people": [
            {"name": f"p{n}", "mass_kg": float(mass), "pose": motion}
            for n, (mass, motion) in enumerate(zip(trial.masses, trial.motions, strict=True))
        ],
        "pushes": [
            {
                "person": "p0",
                "start_frame": 0,
                "duration_frames": int(trial.push.shape[0]),
                "preset": trial_label(trial),
                "direction_deg": float(direction_deg),
                "height_m": PUSH_HEIGHT_M,
            }
        ],
    }


def close_formation(trial) -> bool:
    """True when the trial's people stand closer at frame 0 than artist scenes allow
    (``scene.LIMITS.min_hip_distance_m``; FZJ group trials: down to 0.25 m)."""
    limits = getattr(scene_module, "LIMITS", None)
    if limits is None or trial.num_people < 2:
        return False
    hips = trial.positions[:, 0, 0, :2]
    dist = np.linalg.norm(hips[:, None] - hips[None], axis=-1)
    return bool(dist[np.triu_indices(len(hips), 1)].min() < limits.min_hip_distance_m)


def load_protocol_scene(spec: dict, close: bool = False):
    """``load_scene`` of a protocol scene; a recorded ``close`` formation is loaded with the
    frame-0 hip distance limit lowered to 0.15 m (the data's overlap test), nothing else."""
    if not close:
        return load_scene(spec)
    limits = dataclasses.replace(scene_module.LIMITS, min_hip_distance_m=RELAXED_HIP_DISTANCE_M)
    return load_scene(spec, limits=limits)


def predict_scenes(predictor: ScenePredictor, scenes: list[dict], close=None) -> list[np.ndarray]:
    """Joint positions (N, T, 22, 3) m of every scene, predicted in one batch; ``close``:
    per scene, a recorded formation closer than the artist limit (``close_formation``)."""
    close = close or [False] * len(scenes)
    loaded = [load_protocol_scene(s, c) for s, c in zip(scenes, close, strict=True)]
    if hasattr(predictor, "predict_many"):
        predictions = predictor.predict_many(loaded)
    else:
        predictions = [predictor.predict(s) for s in loaded]
    return [np.stack([p.positions(name) for name in p.names]) for p in predictions]


# ---------------------------------------------------------------- the main table


def predict_columns(predictor: ScenePredictor, benchmark, trials: list) -> dict:
    """{column: [positions (N, T, 22, 3) per trial]} for the four columns."""
    frozen = FrozenPredictor()
    columns = {"recording": [np.asarray(t.positions) for t in trials]}
    clock = time.perf_counter()
    close = [close_formation(t) for t in trials]
    columns["artist"] = predict_scenes(predictor, [trial_scene(t) for t in trials], close)
    log(f"  artist: {len(trials)} scenes in {time.perf_counter() - clock:.1f} s")
    clock = time.perf_counter()
    columns["benchmark"] = [prediction_positions(t, benchmark.predict(t)) for t in trials]
    log(f"  benchmark regime: {len(trials)} trials in {time.perf_counter() - clock:.1f} s")
    columns["frozen"] = [prediction_positions(t, frozen.predict(t)) for t in trials]
    return columns


def _median(values):
    return float(np.median(values)) if len(values) else None


def _mean(values):
    return float(np.mean(values)) if len(values) else None


def score_column(trials: list, positions: list, scenario: str) -> dict:
    """Pooled metrics (``MetricAccumulator``) and motion statistics of one column."""
    acc = MetricAccumulator()
    per_trial = []
    for trial, pos in zip(trials, positions, strict=True):
        acc.add(pos, trial.positions)
        err = np.linalg.norm(pos[:, 1:] - trial.positions[:, 1:], axis=-1)
        people = [realism.person_stats(p) for p in pos]
        record = {
            "trial": trial.name,
            "label": trial.push_label,
            "push_frames": int(trial.push.shape[0]),
            "mpjpe": float(err.mean()),
            "people": people,
        }
        if scenario == "group":
            record["group"] = realism.group_stats(pos)
        per_trial.append(record)
    pushed = [r["people"][0] for r in per_trial]
    steps = [s for r in per_trial for p in r["people"] for s in p["steps"]]
    summary = {
        **{k: v for k, v in acc.result().items() if k in ("mpjpe", "hip_ade", "hip_fde", "fse")},
        "travel_end_m": _mean([p["travel_end_m"] for p in pushed]),
        "travel_0_25_m": _mean([p["travel_0_25_m"] for p in pushed]),
        "hip_speed_end_m_s": _mean([p["hip_speed_end_m_s"] for p in pushed]),
        "peak_hip_speed_m_s": _mean([p["peak_hip_speed_m_s"] for p in pushed]),
        "first_step_s": _median(
            [min(x["lift_off"] for x in p["steps"]) / 60 for p in pushed if p["steps"]]
        ),
        "steps": len(steps),
        "steps_per_person": len(steps) / sum(len(r["people"]) for r in per_trial),
        "swing_median_s": _median([s["swing_s"] for s in steps]),
        "swing_min_s": min((s["swing_s"] for s in steps), default=None),
        "length_median_m": _median([s["length_m"] for s in steps]),
        "hops": sum(s["hop"] for s in steps),
        "crossed_people": sum(p["crossed_frames"] > 0 for r in per_trial for p in r["people"]),
        "under_floor_people": sum(p["under_floor"] for r in per_trial for p in r["people"]),
        "airborne_people": sum(p["airborne_frames"] > 0 for r in per_trial for p in r["people"]),
        "trials": len(trials),
    }
    if scenario == "group":
        groups = [r["group"] for r in per_trial]
        summary.update(
            front_moves=sum(g["front_moves"] for g in groups),
            pushed_behind=sum(g["pushed_behind"] for g in groups),
            pushed_share_ok=sum(g["pushed_share"] >= 0.8 for g in groups),
            pushed_travel_m=_mean([g["pushed_travel_m"] for g in groups]),
            front_travel_m=_mean([g["front_travel_m"] for g in groups]),
            min_torso_m=min(g["min_torso_m"] for g in groups),
            min_head_m=min(g["min_head_m"] for g in groups),
        )
    return {"summary": summary, "trials": per_trial}


def measure(predictor: ScenePredictor, benchmark, trials: dict[str, list]) -> dict:
    """The protocol's table: {scenario: {column: score_column(...)}}."""
    out = {}
    for scenario, members in trials.items():
        log(f"{scenario}: {len(members)} trials")
        columns = predict_columns(predictor, benchmark, members)
        out[scenario] = {c: score_column(members, columns[c], scenario) for c in COLUMNS}
        out[scenario]["_positions"] = columns
    return out


# ---------------------------------------------------------------- extra sections


def long_shots(predictor: ScenePredictor, trials: dict[str, list]) -> dict:
    """6 s shots of the same artist scenes: rest within 4 s of the push, standing at the end."""
    members = [t for scenario in trials.values() for t in scenario]
    scenes = [trial_scene(t, LONG_FRAMES) for t in members]
    positions = predict_scenes(predictor, scenes, [close_formation(t) for t in members])
    rows = []
    for trial, pos in zip(members, positions, strict=True):
        push_end = trial.push.shape[0]
        group = realism.group_stats(pos)
        rest = None if group["rest_s"] is None else max(0.0, group["rest_s"] - push_end / 60)
        stands = [realism.standing_pose(p) for p in pos]
        rows.append(
            {
                "trial": trial.name,
                "rest_after_push_s": rest,
                "at_rest_in_time": rest is not None and rest <= REST_WITHIN_S,
                "standing": stands,
                "pushed_travel_m": realism.hip_travel(pos[0]),
            }
        )
    people = [s for r in rows for s in r["standing"]]
    summary = {
        "scenes": len(rows),
        "people": len(people),
        "at_rest_in_time": sum(r["at_rest_in_time"] for r in rows),
        "rest_max_s": max(
            (r["rest_after_push_s"] for r in rows if r["rest_after_push_s"] is not None),
            default=None,
        ),  # noqa: E501
        "never_at_rest": sum(r["rest_after_push_s"] is None for r in rows),
        "heels_ok": sum(s["heels_ok"] for s in people),
        "ankles_ok": sum(s["ankles_ok"] for s in people),
        "knees_ok": sum(s["knees_ok"] for s in people),
        "natural": sum(s["natural"] for s in people),
        "heel_rise_max_m": max(s["heel_rise_m"] for s in people),
        "ankle_distance_max_m": max(s["ankle_distance_m"] for s in people),
        "knee_flexion_max_deg": max(s["knee_flexion_deg"] for s in people),
    }
    return {"summary": summary, "scenes": rows}


def built_in_scene(direction_deg: float) -> dict:
    """The built-in body, 75 kg, pushed ``strong`` for 0.2 s from frame 10 (6 s shot)."""
    return {
        "version": 1,
        "fps": 60,
        "frames": LONG_FRAMES,
        "people": [{"name": "p0", "mass_kg": 75.0, "pose": "default"}],
        "pushes": [{"person": "p0", "start_frame": 10, "duration_frames": 12,
                    "preset": "strong", "direction_deg": float(direction_deg),
                    "height_m": PUSH_HEIGHT_M}],
    }  # fmt: skip


def side_pushes(predictor: ScenePredictor, trials: list) -> dict:
    """The single trials' scenes and the built-in body (``built_in_scene``) as 6 s shots
    pushed from behind (0°), towards the left (90°), from the front (180°) and towards the
    right (−90°): travel direction, step directions, crossed legs, floor, hops."""
    out = {}
    scenes = []
    for d in SIDE_DIRECTIONS:
        scenes += [trial_scene(t, LONG_FRAMES, d) for t in trials] + [built_in_scene(d)]
    positions = predict_scenes(predictor, scenes)
    size = len(trials) + 1
    for k, direction in enumerate(SIDE_DIRECTIONS):
        block = positions[k * size : (k + 1) * size]
        stats = [realism.person_stats(p[0], push_deg=direction) for p in block]
        hips = [p[0, :, 0, :2] for p in block]
        travel_dir = [
            realism.angle_between(math.degrees(math.atan2(*(h[-1] - h[0])[::-1])), direction)
            for h in hips
        ]
        steps = [s for st in stats for s in st["steps"]]
        moving = [s["direction_error_deg"] for s in steps if s["length_m"] >= realism.MOVE_M]
        first = [
            next(s["direction_error_deg"] for s in st["steps"] if s["length_m"] >= realism.MOVE_M)
            for st in stats
            if any(s["length_m"] >= realism.MOVE_M for s in st["steps"])
        ]
        out[f"{direction:+.0f}"] = {
            "travel_m": _mean([s["travel_end_m"] for s in stats]),
            "travel_direction_error_max_deg": max(travel_dir),
            "steps": len(steps),
            "step_direction_error_median_deg": _median(moving),
            "step_direction_error_max_deg": max(moving, default=None),
            "first_step_direction_error_max_deg": max(first, default=None),
            "swing_median_s": _median([s["swing_s"] for s in steps]),
            "swing_min_s": min((s["swing_s"] for s in steps), default=None),
            "crossed_people": sum(s["crossed_frames"] > 0 for s in stats),
            "min_lateral_separation_m": min(s["min_lateral_separation_m"] for s in stats),
            "under_floor_people": sum(s["under_floor"] for s in stats),
            "lowest_foot_m": min(s["lowest_foot_m"] for s in stats),
            "hops": sum(s["hops"] for s in stats),
            "airborne_people": sum(s["airborne_frames"] > 0 for s in stats),
            "foot_up_at_end_people": sum(s["feet_up_at_end"] > 0 for s in stats),
            "people": len(stats),
        }
    return out


def _scalable_scene(predictor: ScenePredictor, scene_path: Path) -> tuple[dict, object]:
    """A shipped example as a scene dict whose pushes are all ``force_N`` (presets at the
    model's own force levels, as `ldp predict` uses, so that they can be scaled), BVH paths
    made absolute; and the loaded scene."""
    base = json.loads(scene_path.read_text())
    base.pop("description", None)
    for person in base["people"]:
        if isinstance(person["pose"], dict) and "bvh" in person["pose"]:
            person["pose"]["bvh"] = str((scene_path.parent / person["pose"]["bvh"]).resolve())
    fps = base.get("fps", 60)
    loaded = load_scene(base)
    presets = predictor.presets() if hasattr(predictor, "presets") else None
    for k, push in enumerate(loaded.pushes):
        if push.preset is not None:
            spec = base["pushes"][k]
            spec.pop("preset")
            spec.pop("direction_deg", None)
            spec["force_N"] = [float(v) for v in preset_force(push, fps, presets)]
    return base, loaded


def _scaled_pushes(base: dict) -> list[tuple[str, dict]]:
    out = []
    for scale in (CONTINUITY_PUSH_SCALE, 2 - CONTINUITY_PUSH_SCALE):
        scene = copy.deepcopy(base)
        for spec in scene["pushes"]:
            spec["force_N"] = [v * scale for v in spec["force_N"]]
        out.append((f"push ×{scale:.2f}", scene))
    return out


def push_continuity(predictor: ScenePredictor, names=CONTINUITY_PUSH_SCENES) -> dict:
    """Per example of ``names`` (in examples/): the largest joint change (m) of anybody when
    every push is 1 % stronger / weaker, the person it is and that person's hip change."""
    out = {}
    for name in names:
        base, _ = _scalable_scene(predictor, REPO / "examples" / name)
        variants = [("base", base), *_scaled_pushes(base)]
        positions = predict_scenes(predictor, [s for _, s in variants])
        people = [p["name"] for p in base["people"]]
        row = {}
        for (label, _), pos in zip(variants[1:], positions[1:], strict=True):
            change = np.linalg.norm(pos - positions[0], axis=-1)  # (N, T, 22)
            worst = int(change.max(axis=(1, 2)).argmax())
            row[label] = {"max_change_m": float(change.max()), "person": people[worst],
                          "hip_change_m": float(change[worst, :, 0].max())}  # fmt: skip
        out[f"examples/{name}"] = row
    return out


def continuity(predictor: ScenePredictor, scene_path: Path = CONTINUITY_SCENE) -> dict:
    """Max joint change (m) over everybody of a 5-person line when one person moves by 1 mm
    (each person, along x and y; the moved person's rigid 1 mm shift taken out) and when
    the push is 1 % stronger or weaker."""
    base, loaded = _scalable_scene(predictor, scene_path)
    fps = base.get("fps", 60)
    variants, shifts = [("base", base)], [None]
    for n, person in enumerate(base["people"]):
        for axis in (0, 1):
            scene = copy.deepcopy(base)
            hip = _hip_xy(loaded, n)
            moved = [hip[0], hip[1]]
            moved[axis] += CONTINUITY_MOVE_M
            scene["people"][n]["position_m"] = moved
            variants.append((f"{person['name']} +1 mm {'xy'[axis]}", scene))
            shift = np.zeros(3)
            shift[axis] = CONTINUITY_MOVE_M
            shifts.append((n, shift))
    for label, scene in _scaled_pushes(base):
        variants.append((label, scene))
        shifts.append(None)
    positions = predict_scenes(predictor, [s for _, s in variants])
    reference = positions[0]
    changes, hip_changes = {}, {}
    for (name, _), pos, shift in zip(variants[1:], positions[1:], shifts[1:], strict=True):
        pos = pos.copy()
        if shift is not None:
            pos[shift[0]] -= shift[1]
        change = np.linalg.norm(pos - reference, axis=-1)  # (N, T, 22)
        changes[name] = float(change.max())
        hip_changes[name] = float(change[..., 0].max())
    worst = max(changes, key=changes.get)
    push = base["pushes"][0]
    pushed = [p["name"] for p in base["people"]].index(push["person"])
    fx, fy = push["force_N"][:2]
    line = realism.group_stats(
        reference,
        fps,
        pushed=pushed,
        push_deg=math.degrees(math.atan2(fy, fx)),
        onset_frame=push["start_frame"],
    )
    line["travel_m"] = [realism.hip_travel(p) for p in reference]
    return {"scene": str(scene_path.relative_to(REPO)), "changes_m": changes,
            "hip_changes_m": hip_changes, "max_change_m": changes[worst], "worst": worst,
            "line": line}  # fmt: skip


def bystanders(predictor: ScenePredictor) -> dict:
    """A 75 kg built-in body pushed strong from behind, with three unpushed built-in bodies
    beside (0.6 m left, 0.9 m right) and behind it (0.7 m): the largest distance any of their
    joints moves from frame 0 over a 6 s shot (m)."""
    scene = built_in_scene(0.0)
    places = {"left 0.6 m": (0.0, 0.6), "right 0.9 m": (0.0, -0.9), "behind 0.7 m": (-0.7, 0.0)}
    scene["people"] = scene["people"] + [
        {"name": f"b{k}", "mass_kg": 75.0, "pose": "default", "position_m": list(xy)}
        for k, xy in enumerate(places.values())
    ]
    (pos,) = predict_scenes(predictor, [scene])
    drift = {
        where: float(np.linalg.norm(pos[k + 1] - pos[k + 1, :1], axis=-1).max())
        for k, where in enumerate(places)
    }
    return {
        "drift_m": drift,
        "max_drift_m": max(drift.values()),
        "pushed_travel_m": realism.hip_travel(pos[0]),
    }


VARIATION_SEEDS = (1, 2, 3)


def variations(predictor: ScenePredictor, trials: list, seed0: list, scored0: dict) -> dict:
    """The single trials' artist scenes with seeds ``VARIATION_SEEDS`` (sampled variations
    of the body, docs/SCENES.md ``seed``) against seed 0 (``seed0``: their positions,
    ``scored0``: their ``score_column``):
    MPJPE against the recording, how far a joint moves from seed 0, hops, floor, rest and
    the standing pose at the end of a 6 s shot."""

    def per_trial_mpjpe(scored):
        return float(np.mean([r["mpjpe"] for r in scored["trials"]]))

    rows = []
    for seed in VARIATION_SEEDS:
        scenes = [dict(trial_scene(t), seed=seed) for t in trials]
        positions = predict_scenes(predictor, scenes)
        longs = predict_scenes(predictor, [dict(trial_scene(t, LONG_FRAMES), seed=seed)
                                           for t in trials])  # fmt: skip
        scored = score_column(trials, positions, "single")
        apart = [float(np.linalg.norm(p - b, axis=-1).max())
                 for p, b in zip(positions, seed0, strict=True)]  # fmt: skip
        stands = [realism.standing_pose(p) for pos in longs for p in pos]
        rows.append({
            "seed": seed,
            "mpjpe": per_trial_mpjpe(scored),
            "max_from_seed0_m": max(apart),
            "median_max_from_seed0_m": float(np.median(apart)),
            **{k: scored["summary"][k] for k in ("hops", "under_floor_people", "crossed_people")},
            "natural": sum(s["natural"] for s in stands),
            "people": len(stands),
        })  # fmt: skip
    return {"seed0_mpjpe": per_trial_mpjpe(scored0), "rows": rows}


def _hip_xy(scene, n: int) -> list[float]:
    from ldp_core.kinematics import motion_positions

    hip = motion_positions(scene.people[n].pose)[0, 0]
    return [float(hip[0]), float(hip[1])]


# ---------------------------------------------------------------- figures


def figure_trials(trials: list) -> dict[str, object]:
    """The first trial of each label in split order (their pushes are short in the
    validation split), and as "long push" the trial with the longest push (ties: the one
    whose recorded hip travels furthest): the multi-stride stagger."""
    picks = {}
    for trial in trials:
        if trial.push_label in LABELS and trial.push_label not in picks:
            picks[trial.push_label] = trial
    out = {label: picks[label] for label in LABELS if label in picks}
    if trials:
        longest = max(trials, key=lambda t: (len(t.push), realism.hip_travel(t.positions[0])))
        out["long push"] = longest
    return out


def plot_side_by_side(recorded: np.ndarray, artist: np.ndarray, path: Path, title: str) -> None:
    """Stick figures at 6 evenly spaced frames, recording (left) vs artist (right), side view
    along the push (x–z) above, top view (x–y) below → PNG. positions (T, 22, 3) m."""
    from ldp_core.plots import require_matplotlib
    from ldp_core.skeleton import PARENTS

    plt = require_matplotlib()
    frames = len(recorded)
    picks = np.unique(np.linspace(0, frames - 1, 6).round().astype(int))
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(picks)))
    both = np.concatenate([recorded, artist])
    lo, hi = both.reshape(-1, 3).min(0) - 0.1, both.reshape(-1, 3).max(0) + 0.1
    span = np.maximum(hi - lo, 0.5)
    # equal aspect: ~7 inches of panels high, each column as wide as the x range needs
    width = float(np.clip(7.0 * span[0] / (hi[2] + 0.02 + span[1]), 4.0, 7.0))
    heights = [width * (hi[2] + 0.02) / span[0], width * span[1] / span[0]]
    fig, axes = plt.subplots(
        2,
        2,
        figsize=(2 * width + 0.8, min(sum(heights) + 1.4, 14.0)),
        squeeze=False,
        gridspec_kw={"height_ratios": heights},
        layout="constrained",
    )
    for col, (name, pos) in enumerate((("recording", recorded), ("artist", artist))):
        side, top = axes[0, col], axes[1, col]
        for c, k in zip(colors, picks, strict=True):
            for j, parent in enumerate(PARENTS):
                if parent >= 0:
                    seg = pos[k, [parent, j]]
                    side.plot(seg[:, 0], seg[:, 2], color=c, lw=1.2)
                    top.plot(seg[:, 0], seg[:, 1], color=c, lw=1.0)
        for foot, style in (((16, 17), "-"), ((20, 21), "--")):
            mid = pos[:, list(foot), :2].mean(axis=1)
            top.plot(mid[:, 0], mid[:, 1], color="0.5", lw=0.6, ls=style)
        top.plot(pos[:, 0, 0], pos[:, 0, 1], color="k", lw=0.6, ls=":")
        side.set_title(f"{name}, side (x–z)", fontsize=10)
        top.set_title(f"{name}, above (x–y)", fontsize=10)
        side.set_xlim(lo[0], hi[0])
        side.set_ylim(-0.02, hi[2])
        top.set_xlim(lo[0], hi[0])
        top.set_ylim(lo[1], hi[1])
        for ax in (side, top):
            ax.set_aspect("equal")
            ax.grid(lw=0.3)
        top.set_xlabel("x (m), along the push")
    axes[0, 0].set_ylabel("z (m)")
    axes[1, 0].set_ylabel("y (m)")
    times = ", ".join(f"{k / 60:.2f}" for k in picks)
    fig.suptitle(
        f"{title}\nframes at {times} s (dark → light); hip path dotted, feet grey",
        fontsize=9,
    )
    fig.savefig(path, dpi=80)
    plt.close(fig)


def make_figures(table: dict, trials: list, out_dir: Path) -> list[dict]:
    """Side-by-side figures of a weak, a medium, a strong and a long-push single trial →
    [{file, label, trial}] (``figure_trials``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    index = {t.name: i for i, t in enumerate(trials)}
    made = []
    for label, trial in figure_trials(trials).items():
        i = index[trial.name]
        recorded = table["_positions"]["recording"][i][0]
        artist = table["_positions"]["artist"][i][0]
        path = out_dir / f"{label.replace(' ', '_')}.png"
        title = (
            f"{trial.name} ({trial.push_label}, push {trial.push.shape[0]} frames, "
            f"{trial.masses[0]:.0f} kg): recording vs artist scene"
        )
        plot_side_by_side(recorded, artist, path, title)
        made.append({"file": path.name, "label": label, "trial": trial.name})
    return made


# ---------------------------------------------------------------- the document


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, str):
        return value
    return f"{value:.{digits}f}"


def _count(value, total) -> str:
    return "–" if value is None else f"{value} / {total}"


def table_rows(table: dict) -> list[dict]:
    """The protocol's rows: {"row", "values": {column: text}, "target", "pass"} where
    ``pass`` judges the artist column (None where the issue sets no target)."""
    single = {c: table["single"][c]["summary"] for c in COLUMNS} if "single" in table else None
    group = {c: table["group"][c]["summary"] for c in COLUMNS} if "group" in table else None
    rows = []

    def add(title, values, target="", ok=None):
        ok = None if ok is None else bool(ok)
        rows.append({"row": title, "values": values, "target": target, "pass": ok})

    def ratio_ok(key, low, high):
        rec, art = single["recording"][key], single["artist"][key]
        return bool(low * rec <= art <= high * rec)

    for name, summ, limit in (("single", single, 0.18), ("group", group, 0.14)):
        if summ:
            add(f"{name} MPJPE / hipADE (m)",
                {c: f"{summ[c]['mpjpe']:.3f} / {summ[c]['hip_ade']:.3f}" for c in COLUMNS},
                f"≤ {limit} MPJPE", summ["artist"]["mpjpe"] <= limit)  # fmt: skip
    if single:
        s = single
        add("single hip travel at the recording's end, mean (m)",
            {c: _fmt(s[c]["travel_end_m"]) for c in COLUMNS},
            "×0.6–1.4 of the recording", ratio_ok("travel_end_m", 0.6, 1.4))  # fmt: skip
        add("single hip travel 0.25 s after the onset, mean (m)",
            {c: _fmt(s[c]["travel_0_25_m"]) for c in COLUMNS},
            "≤ ×1.6 of the recording", ratio_ok("travel_0_25_m", 0.0, 1.6))  # fmt: skip
        add(
            "single hip speed at the recording's end, mean (m/s)",
            {c: _fmt(s[c]["hip_speed_end_m_s"], 2) for c in COLUMNS},
        )
        add(
            "single peak hip speed, mean (m/s)",
            {c: _fmt(s[c]["peak_hip_speed_m_s"], 2) for c in COLUMNS},
        )
    for name, summ in (("single", single), ("group", group)):
        if summ is None:
            continue
        add(f"{name}: step swing time, median / shortest (s)",
            {c: f"{_fmt(summ[c]['swing_median_s'], 2)} / {_fmt(summ[c]['swing_min_s'], 2)}"
             for c in COLUMNS},
            "median ≥ 0.25, every step ≥ 0.2",
            summ["artist"]["swing_median_s"] is not None
            and summ["artist"]["swing_median_s"] >= 0.25
            and summ["artist"]["swing_min_s"] >= 0.2)  # fmt: skip
        if name == "single":
            add("single: first step's lift-off after the onset, median (s)",
                {c: _fmt(summ[c]["first_step_s"], 2) for c in COLUMNS})  # fmt: skip
        add(f"{name}: step length, median (m)",
            {c: _fmt(summ[c]["length_median_m"], 2) for c in COLUMNS},
            "≥ 0.25" if name == "single" else "",
            (summ["artist"]["length_median_m"] or 0) >= 0.25
            if name == "single" else None)  # fmt: skip
        add(
            f"{name}: landed steps per person",
            {c: _fmt(summ[c]["steps_per_person"], 2) for c in COLUMNS},
        )
    if single or group:
        both = [x for x in (single, group) if x]
        which = " + ".join(n for n, x in (("single", single), ("group", group)) if x)
        add(f"foot skating FSE (cm), {which}",
            {c: " + ".join(f"{x[c]['fse']:.3f}" for x in both) for c in COLUMNS})  # fmt: skip
        for label, key in (
            ("steps in place (hops)", "hops"),
            ("people with both feet > 4 cm up at once", "airborne_people"),
            ("people with crossed legs", "crossed_people"),
            ("people with a foot > 1 cm under the floor", "under_floor_people"),
        ):  # counts that must be 0
            add(f"{label}, {which}",
                {c: " + ".join(str(x[c][key]) for x in both) for c in COLUMNS},
                "0", sum(x["artist"][key] for x in both) == 0)  # fmt: skip
    if group:
        g, n = group, group["recording"]["trials"]
        add("group: front person moves > 5 cm",
            {c: _count(g[c]["front_moves"], n) for c in COLUMNS},
            "≥ half (7 / 14 on eval)", g["artist"]["front_moves"] * 2 >= n)  # fmt: skip
        add("group: pushed person ends > 2 cm behind the start",
            {c: _count(g[c]["pushed_behind"], n) for c in COLUMNS},
            "0", g["artist"]["pushed_behind"] == 0)  # fmt: skip
        add("group: pushed person travels ≥ 0.8× anybody else",
            {c: _count(g[c]["pushed_share_ok"], n) for c in COLUMNS},
            "all", g["artist"]["pushed_share_ok"] == n)  # fmt: skip
        add(
            "group: pushed / front person travel, mean (m)",
            {c: f"{g[c]['pushed_travel_m']:.2f} / {g[c]['front_travel_m']:.2f}" for c in COLUMNS},
        )
        add("group: closest torsos (hip–neck) / heads (m)",
            {c: f"{g[c]['min_torso_m']:.3f} / {g[c]['min_head_m']:.3f}" for c in COLUMNS},
            "≥ 0.13 / ≥ 0.16",
            g["artist"]["min_torso_m"] >= 0.13 and g["artist"]["min_head_m"] >= 0.16)  # fmt: skip
    return rows


def _verdict(ok) -> str:
    return "" if ok is None else ("pass" if ok else "**fail**")


def render(record: dict) -> str:
    """REALISM.md from the report's record."""
    lines = [
        "# Realism of artist scenes against the recordings (generated)",
        "",
        f"**Model set:** `{record['model_dir']}` (id `{record['model_id']}`); split "
        f"**{record['split']}**; commit `{record['commit']}`; {record['date']}; "
        f"{record['runtime_s']:.0f} s.",
        "",
        f"Generated by `{record['command']}`. The protocol, the statistics and the targets "
        "are those of issue 14; the definitions (steps, hops, rest, standing pose) are in "
        "`ldp_core/realism.py`. Columns: the recording; the artist scene (pose = frame 0 of "
        "each recorded BVH, their masses, the label's preset — group trials without a "
        "label: medium — from behind at 1.3 m from frame 0 for the trial's push duration, "
        "60 fps, the recording's length); the benchmark regime (the dataset protocol, as "
        "`ldp evaluate --model` predicts); the frozen first pose. Travel, speeds and the "
        "group rows are of the pushed person (person 0); steps of everybody. The targets "
        "judge the artist column (issue 14's targets are for the eval split; here they "
        "are applied to validation).",
        "",
    ]
    lines += [
        "Definitions (`ldp_core/realism.py`): hip = joint 0, speeds over 4 frames (1/15 s); a "
        "foot (ankle + toe) is off the floor while both its joints move faster than 0.15 m/s "
        "or it is lifted more than 3 cm; a *step* is such a run that lands again and lifted "
        "> 3 cm or moved > 5 cm; swing = its duration, length = the horizontal travel of the "
        "foot's midpoint; a *hop* is a step with < 5 cm travel or with both feet > 4 cm up at "
        "once. Steps count per foot and only once landed, so steps per trial come out lower "
        "than `REALISM_FACTS.md`'s (the recordings stop mid-stride); swing times and lengths "
        "are of the same order (recording column). The front person is the one farthest "
        "along the push at frame 0.",
        "",
    ]
    counts = ", ".join(f"{k} {v}" for k, v in record["trials"].items())
    lines += [f"Trials: {counts}.", ""]
    if record.get("close_formations"):
        lines += [
            "Recorded formations closer than the artist limit of "
            f"{record['artist_min_hip_distance_m']:g} m between hips at frame 0, "
            f"loaded with that limit at {RELAXED_HIP_DISTANCE_M} m: "
            + ", ".join(f"`{n}`" for n in record["close_formations"])
            + ".",
            "",
        ]
    before = record.get("compare")
    extra = f" | artist before ({before['label']})" if before else ""
    head = "| | " + " | ".join(COLUMN_TITLES[c] for c in COLUMNS) + extra + " | target | artist |"
    lines += [head, "|---" * (len(COLUMNS) + 3 + bool(before)) + "|"]
    for row in record["rows"]:
        cells = " | ".join(row["values"][c] for c in COLUMNS)
        if before:
            cells += " | " + before["artist"].get(row["row"], "–")
        lines.append(f"| {row['row']} | {cells} | {row['target']} | {_verdict(row['pass'])} |")
    lines.append("")
    if before:
        lines += [
            f"Artist before: the artist column of `{before['file']}` ({before['label']}).",
            "",
        ]
    for scenario in ("single", "group"):
        if scenario not in record["per_trial"]:
            continue
        lines += [
            f"### Per {scenario} trial (pushed person)",
            "",
            "| trial | label | push frames | travel m: rec / artist / bench | MPJPE m: artist / "
            "bench | landed steps: rec / artist / bench |",
            "|---|---|---|---|---|---|",
        ]
        shown = ("recording", "artist", "benchmark")
        if scenario == "group":
            lines[-2] += " front person's largest travel m: rec / artist / bench |"
            lines[-1] += "---|"
        for r in record["per_trial"][scenario]:
            line = (
                f"| {r['trial']} | {r['label'] or '–'} | {r['push_frames']} | "
                + " / ".join(f"{r['travel'][c]:.2f}" for c in shown)
                + f" | {r['mpjpe']['artist']:.3f} / {r['mpjpe']['benchmark']:.3f} | "
                + " / ".join(str(r["steps"][c]) for c in shown)
                + " |"
            )
            if "front_travel" in r:
                line += " " + " / ".join(f"{r['front_travel'][c]:.2f}" for c in shown) + " |"
            lines.append(line)
        lines.append("")
    extras = record.get("extras", {})
    if "long_shots" in extras:
        s = extras["long_shots"]["summary"]
        ok_rest = s["at_rest_in_time"] == s["scenes"]
        ok_stand = s["natural"] == s["people"]
        lines += [
            "## (a) 6 s shots of the same scenes (artist)",
            "",
            f"{s['scenes']} scenes, {s['people']} people, {LONG_FRAMES} frames. Rest: "
            "every hip slower than 0.05 m/s from some frame to the end; the time is counted "
            "from the push's end. Standing pose at the last frame: heels (ankle joints) "
            "within 2.5 cm of their frame-0 height, ankles ≤ 0.35 m apart, knees ≤ 20°.",
            "",
            "| criterion | measured | target | |",
            "|---|---|---|---|",
            f"| everybody at rest within 4 s of the push | {s['at_rest_in_time']} / "
            f"{s['scenes']} scenes (latest {_fmt(s['rest_max_s'], 2)} s; never at rest: "
            f"{s['never_at_rest']}) | all | {_verdict(ok_rest)} |",
            f"| heels at standing height | {s['heels_ok']} / {s['people']} (worst "
            f"{s['heel_rise_max_m'] * 100:.1f} cm) | all | "
            f"{_verdict(s['heels_ok'] == s['people'])} |",
            f"| ankles ≤ 0.35 m apart | {s['ankles_ok']} / {s['people']} (widest "
            f"{s['ankle_distance_max_m']:.2f} m) | all | "
            f"{_verdict(s['ankles_ok'] == s['people'])} |",
            f"| knees ≤ 20° | {s['knees_ok']} / {s['people']} (most bent "
            f"{s['knee_flexion_max_deg']:.0f}°) | all | "
            f"{_verdict(s['knees_ok'] == s['people'])} |",
            f"| natural standing pose (all three) | {s['natural']} / {s['people']} | all | "
            f"{_verdict(ok_stand)} |",
            "",
        ]
    if "side_pushes" in extras:
        lines += [
            "## (b) Pushes from behind, the side and the front (artist, single poses)",
            "",
            "The single trials' scenes as 6 s shots, the preset pushed towards the azimuth "
            "given (0° = from behind, 90° = towards +y, the person's left; 180° = from the "
            "front), plus the built-in body (75 kg, strong, 0.2 s from frame 10). Step "
            "direction error: the azimuth of each step ≥ 5 cm vs the push's. Both feet up: "
            "both feet more than 4 cm above their standing height at the same frame.",
            "",
            "| push towards | travel m | travel direction error, max ° | steps | step "
            "direction error median / max ° | first step's, max ° | swing median / shortest s "
            "| crossed legs | foot under floor (lowest m) | hops | both feet up at once | "
            "a foot up at the end |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for d, r in extras["side_pushes"].items():
            lines.append(
                f"| {d}° | {_fmt(r['travel_m'], 2)} | {r['travel_direction_error_max_deg']:.0f} | "
                f"{r['steps']} | {_fmt(r['step_direction_error_median_deg'], 0)} / "
                f"{_fmt(r['step_direction_error_max_deg'], 0)} | "
                f"{_fmt(r['first_step_direction_error_max_deg'], 0)} | "
                f"{_fmt(r['swing_median_s'], 2)} / {_fmt(r['swing_min_s'], 2)} | "
                f"{r['crossed_people']} / {r['people']} | {r['under_floor_people']} / "
                f"{r['people']} ({r['lowest_foot_m']:.3f}) | {r['hops']} | "
                f"{r['airborne_people']} / {r['people']} | {r['foot_up_at_end_people']} / "
                f"{r['people']} |"
            )
        lines += ["", "Targets: steps along the push, no crossed legs, no foot under the floor, "
                  "no hops.", ""]  # fmt: skip
    if "continuity" in extras:
        c = extras["continuity"]
        ok = c["max_change_m"] <= CONTINUITY_LIMIT_M
        lines += [
            "## (c) Continuity",
            "",
            f"`{c['scene']}` with each person moved by 1 mm (along x, along y; the moved "
            "person's own 1 mm shift taken out) and the push 1 % stronger and weaker: the "
            f"largest joint change of anybody is **{c['max_change_m'] * 100:.2f} cm** "
            f"({c['worst']}); target ≤ 1 cm: {_verdict(ok)}.",
            "",
            "The hip column is the largest change of any hip (the pendulums' cart path); where "
            "the joints change by more, the body stage (steps, leg IK) amplifies it.",
            "",
            "| change | max joint change cm | max hip change cm |",
            "|---|---|---|",
        ]
        lines += [
            f"| {k} | {v * 100:.2f} | {c['hip_changes_m'][k] * 100:.2f} |"
            for k, v in c["changes_m"].items()
        ] + [""]
        other = c.get("other_scenes", {})
        if other:
            worst = max(v["max_change_m"] for row in other.values() for v in row.values())
            lines += [
                "Other shipped examples with every push 1 % stronger and weaker: the largest "
                f"joint change of anybody is **{worst * 100:.2f} cm**; target ≤ 1 cm: "
                f"{_verdict(worst <= CONTINUITY_LIMIT_M)}.",
                "",
                "| scene | change | max joint change cm | person | their hip's change cm |",
                "|---|---|---|---|---|",
            ]
            lines += [
                f"| `{scene}` | {label} | {v['max_change_m'] * 100:.2f} | {v['person']} | "
                f"{v['hip_change_m'] * 100:.2f} |"
                for scene, row in other.items()
                for label, v in row.items()
            ] + [""]
        g = c["line"]
        share_ok = g["pushed_share"] >= 0.8
        lines += [
            "The unperturbed line: hip travel per person (m) "
            + ", ".join(f"{t:.2f}" for t in g["travel_m"])
            + f"; the pushed person travels {g['pushed_share']:.2f}× as far as anybody else "
            f"(target ≥ 0.8: {_verdict(share_ok)}); closest torsos {g['min_torso_m']:.3f} m, "
            f"heads {g['min_head_m']:.3f} m (targets ≥ 0.13 / ≥ 0.16: "
            f"{_verdict(g['min_torso_m'] >= 0.13 and g['min_head_m'] >= 0.16)}); everybody at "
            f"rest {_fmt(g['rest_s'], 2)} s after the push's onset.",
            "",
        ]
    if record.get("figures"):
        lines += [
            "## (d) Recording vs artist scene",
            "",
            "The first validation trial of each label, and the one with the longest push; "
            "six frames of the pushed person, dark to light.",
            "",
        ]
        for fig in record["figures"]:
            lines += [
                f"**{fig['label']}** — `{fig['trial']}`",
                "",
                f"![{fig['label']}]({FIGURE_DIR.as_posix()}/{fig['file']})",
                "",
            ]
    if "bystanders" in extras:
        b = extras["bystanders"]
        lines += [
            "## (e) Bystanders",
            "",
            "The built-in body pushed strong from behind (it travels "
            f"{b['pushed_travel_m']:.2f} m), three unpushed bodies beside and behind it; the "
            "largest distance a joint of theirs moves over 6 s: "
            + ", ".join(f"{k}: {v * 1000:.1f} mm" for k, v in b["drift_m"].items())
            + f" (target ≤ {BYSTANDER_LIMIT_M * 1000:.0f} mm: "
            f"{_verdict(b['max_drift_m'] <= BYSTANDER_LIMIT_M)}).",
            "",
        ]
    if "variations" in extras:
        v = extras["variations"]
        lines += [
            "## (f) Sampled variations (the scene's `seed`)",
            "",
            "The single trials' artist scenes with another seed (docs/SCENES.md, `seed`: a "
            "smooth sampled offset of the restoration's latent codes; seed 0 = the artist "
            f"column above, whose MPJPE averaged per trial is {v['seed0_mpjpe']:.3f} m; the "
            "MPJPE below is averaged the same way). The pendulum is the same; the body "
            "varies. Hops, floor and crossing over the recordings' length; the standing pose "
            "at the end of a 6 s shot.",
            "",
            "| seed | MPJPE m, per-trial mean | joint from seed 0, largest / median per trial m "
            "| hops | foot under floor | crossed legs | natural end |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in v["rows"]:
            lines.append(
                f"| {r['seed']} | {r['mpjpe']:.3f} | {r['max_from_seed0_m']:.3f} / "
                f"{r['median_max_from_seed0_m']:.3f} | {r['hops']} | {r['under_floor_people']} "
                f"| {r['crossed_people']} | {r['natural']} / {r['people']} |"
            )
        lines.append("")
    return "\n".join(lines) + "\n"


def per_trial_rows(table: dict) -> dict:
    out = {}
    for scenario, cols in table.items():
        rows = []
        for i, r in enumerate(cols["recording"]["trials"]):
            rows.append(
                {
                    "trial": r["trial"],
                    "label": r["label"],
                    "push_frames": r["push_frames"],
                    "travel": {
                        c: cols[c]["trials"][i]["people"][0]["travel_end_m"] for c in COLUMNS
                    },
                    "mpjpe": {c: cols[c]["trials"][i]["mpjpe"] for c in COLUMNS},
                    "steps": {c: cols[c]["trials"][i]["people"][0]["num_steps"] for c in COLUMNS},
                }  # fmt: skip
            )
            if scenario == "group":
                rows[-1]["front_travel"] = {
                    c: cols[c]["trials"][i]["group"]["front_travel_m"] for c in COLUMNS
                }
        out[scenario] = rows
    return out


def commit_state() -> str:
    """Short commit, with a note when the code or the models differ from it."""
    return git_state(REPO, short=True, paths=("ldp_core", "models"))


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--split",
        default="validation",
        choices=("validation", "eval"),
        help="validation = the held-out training trials; eval only for the closing table",
    )
    parser.add_argument("--model", default=None, help="model folder; none = the shipped models/")
    add_data_argument(parser)
    parser.add_argument("--out", default="docs/REALISM.md", help="the Markdown report")
    parser.add_argument("--json", default="docs/realism.json", help="every number, as JSON")
    parser.add_argument(
        "--only", choices=("single", "group"), default=None, help="one scenario only"
    )  # noqa: E501
    parser.add_argument("--no-figures", action="store_true", help="skip the stick figures")
    parser.add_argument(
        "--compare",
        metavar="JSON",
        default=None,
        help="an earlier run's JSON: its artist column is shown beside this one's",
    )
    parser.add_argument("--no-extras", action="store_true", help="skip sections (a)–(c), (e)")
    return parser.parse_args(argv)


def table_record(table: dict, trials: dict[str, list]) -> dict:
    """The JSON-ready part of ``measure``'s table: rows, per-trial rows, summaries, details."""
    return {
        "trials": {k: len(v) for k, v in trials.items()},
        "close_formations": [t.name for v in trials.values() for t in v if close_formation(t)],
        "artist_min_hip_distance_m": getattr(
            getattr(scene_module, "LIMITS", None), "min_hip_distance_m", None
        ),
        "rows": table_rows(table),
        "per_trial": per_trial_rows(table),
        "summaries": {s: {c: cols[c]["summary"] for c in COLUMNS} for s, cols in table.items()},
        "trials_detail": {s: {c: cols[c]["trials"] for c in COLUMNS} for s, cols in table.items()},
    }


def run(args: argparse.Namespace) -> dict:
    """Measure everything the arguments ask for → the record written as JSON."""
    started = time.perf_counter()
    compare = earlier_artist_column(Path(args.compare)) if args.compare else None
    if args.split == "eval":
        log("eval split: the closing table only — do not tune on these numbers")
    model_dir = Path(args.model) if args.model else default_model_dir()
    predictor = ScenePredictor(model_dir)
    benchmark = load_predictor(model_dir)
    trials = split_trials(args.data, args.split, args.only)
    table = measure(predictor, benchmark, trials)
    extras, timings = {}, {"table": time.perf_counter() - started}
    if not args.no_extras:
        clock = time.perf_counter()
        extras["long_shots"] = long_shots(predictor, trials)
        timings["long_shots"] = time.perf_counter() - clock
        log(f"(a) 6 s shots: {timings['long_shots']:.1f} s")
        if "single" in trials:
            clock = time.perf_counter()
            extras["side_pushes"] = side_pushes(predictor, trials["single"])
            timings["side_pushes"] = time.perf_counter() - clock
            log(f"(b) side and front pushes: {timings['side_pushes']:.1f} s")
        if "group" in trials:
            clock = time.perf_counter()
            extras["continuity"] = continuity(predictor)
            extras["continuity"]["other_scenes"] = push_continuity(predictor)
            timings["continuity"] = time.perf_counter() - clock
            log(f"(c) continuity: {timings['continuity']:.1f} s")
        if "single" in trials:
            clock = time.perf_counter()
            seed0 = table["single"]["_positions"]["artist"]
            extras["variations"] = variations(predictor, trials["single"], seed0,
                                              table["single"]["artist"])  # fmt: skip
            timings["variations"] = time.perf_counter() - clock
            log(f"(f) sampled variations: {timings['variations']:.1f} s")
        clock = time.perf_counter()
        extras["bystanders"] = bystanders(predictor)
        timings["bystanders"] = time.perf_counter() - clock
        log(f"(e) bystanders: {timings['bystanders']:.1f} s")
    figures = []
    if not args.no_figures and "single" in trials:
        clock = time.perf_counter()
        folder = Path(args.out).parent / FIGURE_DIR
        figures = make_figures(table["single"], trials["single"], folder)
        timings["figures"] = time.perf_counter() - clock
        log(f"(d) figures: {timings['figures']:.1f} s")
    model_path = model_dir.resolve()
    try:
        shown_dir = str(model_path.relative_to(REPO)) + "/"
    except ValueError:
        shown_dir = str(model_path)
    record = {
        "command": script_command(__file__, args.argv or []),
        "model_dir": shown_dir,
        "model_id": predictor.model_id,
        "split": args.split,
        "commit": commit_state(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        **table_record(table, trials),
        "extras": extras,
        "figures": figures,
        "timings_s": timings,
    }
    if compare is not None:
        record["compare"] = compare
    record["runtime_s"] = time.perf_counter() - started
    return record


def earlier_artist_column(path: Path) -> dict:
    """{"file", "label", "artist": {row title: text}} of an earlier run's JSON."""
    try:
        earlier = json.loads(path.read_text())
        artist = {r["row"]: r["values"]["artist"] for r in earlier["rows"]}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SystemExit(f"realism_report: --compare {path}: not a report JSON ({exc})") from None
    label = f"model {earlier.get('model_id', '?')}, commit {earlier.get('commit', '?')}"
    return {"file": str(path), "label": label, "artist": artist}


def _rounded(value, digits: int = 5):
    """A record with its floats rounded (the JSON stays readable; 10 µm resolution)."""
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v, digits) for v in value]
    return value


def main(argv=None) -> None:
    args = parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    record = run(args)
    text = render(record)
    Path(args.out).write_text(text)
    Path(args.json).write_text(json.dumps(_rounded(record), indent=1, allow_nan=False) + "\n")
    log(f"wrote {args.out} and {args.json} in {record['runtime_s']:.0f} s")
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
