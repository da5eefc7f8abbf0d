"""Artist scenes, version 1: people, their poses and masses, pushes, frame rate and length.

A scene is a JSON file (``docs/SCENES.md``; JSON Schema ``ldp_core/assets/scene_v1.schema.json``)
or the equivalent dict. ``load_scene`` validates it once and returns an immutable ``Scene``
whose people stand where the file puts them: each pose is rotated by ``heading_deg`` about
the vertical through its hip and moved so that the hip is at ``position_m``. Every error is a
``SceneError`` that names the field (``people[1].mass_kg``) and the value found.

Units: m, kg, N, degrees in the file (radians inside), world +z up. ``fps`` is the rate of
the scene's frames; frame k is at time k / fps s. Pushes count scene frames too, except the
``generalized`` rows, which are 60 Hz steps of the dataset protocol.
"""

from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bvh import Motion, read_bvh
from .errors import LDPError, SceneError
from .kinematics import motion_positions

SCENE_VERSION = 1
SUPPORTED_FPS = (24, 25, 30, 50, 60)
PRESETS = ("weak", "medium", "strong")
MAX_FRAMES = 60 * 60  # one minute at 60 fps
MIN_HIP_DISTANCE = 0.15  # m: two people closer than this at frame 0 overlap
DEFAULT_PUSH_HEIGHT = 1.3  # m above the floor: upper back, as in the FZJ experiments
ASSETS = Path(__file__).resolve().parent / "assets"
DEFAULT_BODY = ASSETS / "default_body.bvh"
SCHEMA = ASSETS / "scene_v1.schema.json"

_TOP_KEYS = {"version", "fps", "frames", "seed", "friction", "people", "pushes", "description"}
_PERSON_KEYS = {"name", "mass_kg", "pose", "position_m", "heading_deg"}
_PUSH_KEYS = {
    "person",
    "start_frame",
    "duration_frames",
    "force_N",
    "height_m",
    "preset",
    "direction_deg",
    "generalized",
}


@dataclass(frozen=True, eq=False)
class Person:
    """One person: name, body mass (kg) and the first pose, one frame placed in the world."""

    name: str
    mass_kg: float
    pose: Motion


@dataclass(frozen=True, eq=False)
class Push:
    """One push on ``person``, from scene frame ``start_frame`` for ``duration_frames``.

    Exactly one kind: ``force_N`` (3,) world N at ``height_m`` above the floor; ``preset``
    ('weak' | 'medium' | 'strong') towards the horizontal azimuth ``direction_deg`` (deg,
    counter-clockwise from +x) at ``height_m``; or ``generalized`` (D, 4) rows
    ``[F_x, F_y, τ_θ, τ_φ]`` per 60 Hz step that replace the other forces (dataset protocol).
    """

    person: str
    start_frame: int
    duration_frames: int
    force_N: np.ndarray | None = None
    height_m: float | None = None
    preset: str | None = None
    direction_deg: float | None = None
    generalized: np.ndarray | None = None

    @property
    def kind(self) -> str:
        if self.generalized is not None:
            return "generalized"
        return "preset" if self.preset is not None else "force"


@dataclass(frozen=True, eq=False)
class Scene:
    """A validated scene (see the module docstring)."""

    fps: int
    frames: int
    seed: int
    friction: float | None
    people: tuple[Person, ...]
    pushes: tuple[Push, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.people)

    @property
    def duration_s(self) -> float:
        return (self.frames - 1) / self.fps


def _fail(field: str, message: str, value=None) -> SceneError:
    shown = "" if value is None else f" (got {value!r})"
    return SceneError(f"scene: {field}: {message}{shown}")


def _number(value, field: str, low=None, high=None, low_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise _fail(field, "expected a number", value)
    x = float(value)
    if not math.isfinite(x):
        raise _fail(field, "must be finite", value)
    if low is not None and (x <= low if low_open else x < low):
        raise _fail(field, f"must be {'>' if low_open else '>='} {low}", value)
    if high is not None and x > high:
        raise _fail(field, f"must be <= {high}", value)
    return x


def _integer(value, field: str, low=None, high=None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise _fail(field, "expected an integer", value)
    if low is not None and value < low:
        raise _fail(field, f"must be >= {low}", value)
    if high is not None and value > high:
        raise _fail(field, f"must be <= {high}", value)
    return int(value)


def _vector(value, field: str, size: int) -> np.ndarray:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != size:
        raise _fail(field, f"expected a list of {size} numbers", value)
    return np.array([_number(v, f"{field}[{i}]") for i, v in enumerate(value)])


def _check_keys(obj, allowed: set[str], field: str) -> None:
    if not isinstance(obj, dict):
        raise _fail(field, "expected an object", obj)
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise _fail(field, f"unknown key {unknown[0]!r}; allowed: {sorted(allowed)}")


@functools.lru_cache(maxsize=1)
def _default_body() -> Motion:
    return read_bvh(DEFAULT_BODY)  # a Motion is immutable (read-only arrays): safe to share


def default_pose(height_m: float | None = None) -> Motion:
    """The built-in standing body (one frame): faces +x, hip at x = y = 0, feet on the floor.

    ``height_m`` scales it so that the head joint (joint_5) is that high above the floor
    (the shipped body: 1.58 m; see ``scripts/make_default_body.py``).
    """
    motion = _default_body()
    if height_m is None:
        return motion
    height = _number(height_m, "height_m", 1.0, 2.3)
    scale = height / float(motion_positions(motion)[0, 5, 2])
    return Motion(motion.offsets * scale, motion.root_positions * scale, motion.rotations)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def place_pose(pose: Motion, heading_deg: float = 0.0, position_m=None, frame: int = 0) -> Motion:
    """One frame of ``pose`` rotated by ``heading_deg`` about the vertical through its hip,
    then moved so that the hip is at ``position_m`` (x, y) m (None keeps it)."""
    root = pose.root_positions[frame]
    rot = pose.rotations[frame].copy()
    hip = motion_positions(Motion(pose.offsets, root[None], rot[None]))[0, 0]
    turn = _rot_z(math.radians(heading_deg))
    rot[0] = turn @ rot[0]
    new_root = hip + turn @ (root - hip)
    if position_m is not None:
        new_root = new_root + np.array([position_m[0] - hip[0], position_m[1] - hip[1], 0.0])
    return Motion(pose.offsets, new_root[None], rot[None], frame_time=pose.frame_time)


def _load_pose(spec, field: str, base_dir: Path | None) -> Motion:
    if isinstance(spec, Motion):
        return spec
    if spec == "default":
        return default_pose()
    if isinstance(spec, dict) and spec.get("default") is True:
        _check_keys(spec, {"default", "height_m"}, field)
        height = spec.get("height_m")
        if height is not None:
            height = _number(height, f"{field}.height_m", 1.0, 2.3)
        return default_pose(height)
    if isinstance(spec, dict) and "bvh" in spec:
        _check_keys(spec, {"bvh", "frame"}, field)
        if not isinstance(spec["bvh"], str) or not spec["bvh"]:
            raise _fail(f"{field}.bvh", "expected a file path", spec["bvh"])
        path = Path(spec["bvh"])
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise _fail(f"{field}.bvh", f"file not found: {path}")
        try:
            motion = read_bvh(path)
        except LDPError as exc:
            raise _fail(f"{field}.bvh", f"{path}: {exc}") from None
        frame = _integer(spec.get("frame", 0), f"{field}.frame", 0, motion.num_frames - 1)
        return Motion(
            motion.offsets,
            motion.root_positions[frame : frame + 1],
            motion.rotations[frame : frame + 1],
        )
    raise _fail(
        field,
        'expected "default", {"default": true, "height_m": h} or {"bvh": path, "frame": k}',
        spec,
    )


def _load_person(obj, i: int, base_dir: Path | None) -> Person:
    field = f"people[{i}]"
    _check_keys(obj, _PERSON_KEYS, field)
    for key in ("name", "mass_kg", "pose"):
        if key not in obj:
            raise _fail(field, f"missing {key!r}")
    name = obj["name"]
    if not isinstance(name, str) or not name.strip() or len(name) > 63 or "/" in name:
        raise _fail(f"{field}.name", "expected a non-empty name without '/' (≤ 63 chars)", name)
    mass = _number(obj["mass_kg"], f"{field}.mass_kg", 0.0, 500.0, low_open=True)
    pose = _load_pose(obj["pose"], f"{field}.pose", base_dir)
    heading = _number(obj.get("heading_deg", 0.0), f"{field}.heading_deg")
    position = obj.get("position_m")
    if position is not None:
        position = _vector(position, f"{field}.position_m", 2)
    placed = place_pose(pose, heading, position)
    pos = motion_positions(placed)[0]
    if not np.all(np.isfinite(pos)):
        raise _fail(f"{field}.pose", "is not finite")
    if pos[0, 2] - 0.5 * (pos[16, 2] + pos[20, 2]) < 0.3:
        raise _fail(
            f"{field}.pose", "is not a standing pose: the hip is less than 0.3 m above the ankles"
        )
    return Person(name=name, mass_kg=mass, pose=placed)


def _load_push(obj, i: int, names: tuple[str, ...], frames: int) -> Push:
    field = f"pushes[{i}]"
    _check_keys(obj, _PUSH_KEYS, field)
    if obj.get("person") not in names:
        raise _fail(
            f"{field}.person", f"unknown person; the scene has {list(names)}", obj.get("person")
        )
    kinds = [k for k in ("force_N", "preset", "generalized") if k in obj]
    if len(kinds) != 1:
        raise _fail(field, "give exactly one of force_N, preset or generalized", kinds or None)
    start = _integer(obj.get("start_frame"), f"{field}.start_frame", 0, frames - 1)
    height = None
    if "height_m" in obj:
        height = _number(obj["height_m"], f"{field}.height_m", 0.3, 2.2)
    if kinds[0] == "generalized":
        rows = obj["generalized"]
        if isinstance(rows, (str, bytes)) or not hasattr(rows, "__len__") or len(rows) == 0:
            raise _fail(f"{field}.generalized", "expected a list of [F_x, F_y, τ_θ, τ_φ] rows")
        arr = np.stack([_vector(r, f"{field}.generalized[{k}]", 4) for k, r in enumerate(rows)])
        for key in ("duration_frames", "height_m", "direction_deg"):
            if key in obj:
                raise _fail(f"{field}.{key}", "not used with generalized rows (60 Hz steps)")
        return Push(obj["person"], start, len(arr), generalized=arr)
    duration = _integer(obj.get("duration_frames"), f"{field}.duration_frames", 1)
    if start + duration > frames:
        raise _fail(
            f"{field}.duration_frames",
            f"the push ends after the last frame ({start} + {duration} > {frames} frames)",
            duration,
        )
    if kinds[0] == "force_N":
        if "direction_deg" in obj:
            raise _fail(f"{field}.direction_deg", "only with a preset (force_N has a direction)")
        force = _vector(obj["force_N"], f"{field}.force_N", 3)
        if np.linalg.norm(force) > 5000.0:
            raise _fail(f"{field}.force_N", "is stronger than 5000 N", obj["force_N"])
        return Push(
            obj["person"],
            start,
            duration,
            force_N=force,
            height_m=DEFAULT_PUSH_HEIGHT if height is None else height,
        )
    preset = obj["preset"]
    if preset not in PRESETS:
        raise _fail(f"{field}.preset", f"expected one of {list(PRESETS)}", preset)
    direction = _number(obj.get("direction_deg", 0.0), f"{field}.direction_deg")
    return Push(
        obj["person"],
        start,
        duration,
        preset=preset,
        direction_deg=direction,
        height_m=DEFAULT_PUSH_HEIGHT if height is None else height,
    )


def _check_overlap(people: tuple[Person, ...]) -> None:
    """Refuse two people whose hips are closer than ``MIN_HIP_DISTANCE`` at frame 0 (the
    cell-grid neighbour search, so a crowd of 10,000 is checked in milliseconds)."""
    if len(people) < 2:
        return
    from .physics.neighbours import find_neighbours

    hips = np.stack([motion_positions(p.pose)[0, 0, :2] for p in people])
    pairs = find_neighbours(hips, radius=MIN_HIP_DISTANCE).pairs
    if len(pairs):
        dist = np.linalg.norm(hips[pairs[:, 0]] - hips[pairs[:, 1]], axis=-1)
        a, b = (int(i) for i in pairs[int(np.argmin(dist))])
        a, b = min(a, b), max(a, b)
        raise _fail(
            f"people[{a}].position_m",
            f"{people[a].name!r} and {people[b].name!r} "
            f"overlap at frame 0: hips {float(dist.min()):.3f} m apart (need >= "
            f"{MIN_HIP_DISTANCE} m)",
        )


def read_scene_json(path: Path):
    """The parsed JSON of a scene file; ``SceneError`` if it is missing or not JSON."""
    if not path.is_file():
        raise SceneError(f"scene: file not found: {path}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SceneError(f"scene: {path} is not valid JSON: {exc}") from None


def load_scene(scene: str | os.PathLike | dict, base_dir: str | os.PathLike | None = None):
    """Read and validate a scene (a JSON file path or a dict) → ``Scene``.

    Relative BVH paths resolve against the scene file's folder (or ``base_dir`` for a dict).
    Raises ``SceneError`` naming the field and value of the first problem.
    """
    if isinstance(scene, dict):
        data = scene
        base = Path(base_dir) if base_dir is not None else None
    else:
        path = Path(scene)
        data = read_scene_json(path)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
    _check_keys(data, _TOP_KEYS, "scene")
    if data.get("version") != SCENE_VERSION:
        raise _fail("version", f"expected {SCENE_VERSION}", data.get("version"))
    fps = data.get("fps", 60)
    if isinstance(fps, bool) or fps not in SUPPORTED_FPS:
        raise _fail("fps", f"expected one of {list(SUPPORTED_FPS)}", fps)
    frames = _integer(data.get("frames"), "frames", 1, MAX_FRAMES)
    seed = _integer(data.get("seed", 0), "seed", 0, 2**31 - 1)
    friction = data.get("friction")
    if friction is not None:
        friction = _number(friction, "friction", 0.0, 5000.0, low_open=True)
    people_data = data.get("people")
    if not isinstance(people_data, list) or not people_data:
        raise _fail("people", "expected a non-empty list of people", people_data)
    people = tuple(_load_person(p, i, base) for i, p in enumerate(people_data))
    names = tuple(p.name for p in people)
    dup = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if dup is not None:
        raise _fail(
            f"people[{names.index(dup, names.index(dup) + 1)}].name",
            "two people have this name",
            dup,
        )
    pushes_data = data.get("pushes", [])
    if not isinstance(pushes_data, list):
        raise _fail("pushes", "expected a list", pushes_data)
    pushes = tuple(_load_push(p, i, names, frames) for i, p in enumerate(pushes_data))
    _check_overlap(people)
    return Scene(int(fps), frames, seed, friction, people, pushes)


def check_scene_file(path: str | os.PathLike) -> None:
    """Validate a scene file as far as possible without Blender (render-farm submission).

    People may name an existing armature (``"armature": "<object>"``, for
    ``scripts/bake_blend.py``) instead of a pose: their pose comes from the .blend, so they
    are checked with a stand-in pose placed out of everybody's way. Raises ``SceneError``.
    """
    path = Path(path)
    data = read_scene_json(path)
    people = data.get("people") if isinstance(data, dict) else None
    if isinstance(people, list):
        stand_ins = []
        for i, person in enumerate(people):
            if isinstance(person, dict) and "armature" in person:
                if not isinstance(person["armature"], str) or not person["armature"]:
                    raise _fail(
                        f"people[{i}].armature", "expected an object name", person["armature"]
                    )
                if "pose" in person:
                    raise _fail(f"people[{i}]", "give either armature or pose, not both")
                person = {k: v for k, v in person.items() if k != "armature"}
                person["pose"] = "default"
                person.setdefault("position_m", [1000.0 + 10.0 * i, 1000.0])
            stand_ins.append(person)
        data = dict(data, people=stand_ins)
    load_scene(data, base_dir=path.resolve().parent)
