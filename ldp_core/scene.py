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

import difflib
import functools
import json
import math
import os
import stat
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bvh import Motion, read_bvh
from .errors import LDPError, SceneError
from .kinematics import forward_kinematics, motion_positions

SCENE_VERSION = 1
SUPPORTED_FPS = (24, 25, 30, 50, 60)
PRESETS = ("weak", "medium", "strong")
MAX_FRAMES = 60 * 60  # one minute at 60 fps
DEFAULT_PUSH_HEIGHT = 1.3  # m above the floor: upper back, as in the FZJ experiments
ASSETS = Path(__file__).resolve().parent / "assets"
DEFAULT_BODY = ASSETS / "default_body.bvh"
PRESETS_FILE = ASSETS / "presets.json"
#: The shipped model set's manifest: its artist stage (if any) has the presets as force levels.
DEFAULT_MANIFEST = Path(__file__).resolve().parent.parent / "models" / "ldp.json"
SCHEMA = ASSETS / "scene_v1.schema.json"


@dataclass(frozen=True)
class Limits:
    """What a scene may ask of the physics (``docs/SCENES.md``, "Limits").

    The physics limits are *derived*, not chosen: ``scripts/studies/derive_limits.py`` predicts
    sweeps of each quantity with the shipped model and reports the last value at which the
    motion stays bounded (finite, no joint more than 1 cm under the floor, hip speed at most
    10 m/s); rerun it after retraining and paste its output into ``LIMITS`` below. The
    others bound what a file can hold (positions, poses, sizes).
    """

    #: Physics (derived): body mass kg; the speed the pushes on one person would give their
    #: body alone, Σ impulse / mass (m/s); their summed impulse (N·s); the sum of their
    #: forces acting at once (N); hips at frame 0 (m); floor friction μ (N·s/m).
    min_mass_kg: float = 40.0
    max_mass_kg: float = 120.0
    max_delta_v_m_s: float = 3.5
    max_impulse_ns: float = 150.0
    max_force_n: float = 9000.0
    min_hip_distance_m: float = 0.33
    #: The body's stature: its head joint (joint_5) above its lowest joint (m).
    min_height_m: float = 1.385
    max_height_m: float = 1.782
    min_friction: float = 7.0
    max_friction: float = 120.0
    #: Dataset-protocol scenes (``generalized`` rows: recorded trials, other physics): hips
    #: at frame 0 (m; the recordings stand down to 0.25 m apart), and the torques of a row
    #: (N·m: the strongest force at the highest push point). Rows count towards neither
    #: ``max_delta_v_m_s`` nor the spacing above, only towards the force of a row.
    min_hip_distance_dataset_m: float = 0.15
    max_torque_nm: float = 9000.0 * 2.2
    #: Bounds of the file (chosen): |x|, |y| of a hip (m; float64 keeps 1e-12 m there);
    #: the lowest joint of a pose within this of the floor z = 0 (m); people, pushes;
    #: scene file and BVH sizes (bytes); JSON nesting.
    max_position_m: float = 1.0e4
    max_floor_offset_m: float = 0.3
    max_people: int = 100_000
    max_pushes: int = 1_000_000
    max_scene_bytes: int = 256 * 2**20
    max_json_depth: int = 64

    @classmethod
    def unbounded(cls) -> Limits:
        """No physics limits (``scripts/studies/derive_limits.py`` sweeps beyond them)."""
        inf = math.inf
        return cls(min_mass_kg=1e-3, max_mass_kg=inf, max_delta_v_m_s=inf, max_impulse_ns=inf,
                   max_force_n=inf, min_hip_distance_m=0.15, min_height_m=0.0,
                   max_height_m=inf, min_friction=1e-6, max_friction=inf,
                   max_torque_nm=inf)  # fmt: skip


#: People ``load_scene`` checks at once (their poses in one forward kinematics) and reports.
LOAD_CHUNK = 1024
#: The limits ``load_scene`` enforces (rederive with ``scripts/studies/derive_limits.py``).
LIMITS = Limits()
#: Two people closer than this at frame 0 overlap (m); an alias of ``LIMITS``.
MIN_HIP_DISTANCE = LIMITS.min_hip_distance_m

#: Names become file names (``<name>.bvh``) on every OS: at most 63 characters and 200 bytes
#: of UTF-8, none of these characters, no control character, no leading dot or space, no
#: trailing dot or space (Windows drops them), and not a reserved Windows device name
#: (``CON``, ``NUL``, ``COM1`` …, with any extension); unique even ignoring case.
NAME_MAX_CHARS = 63
NAME_MAX_BYTES = 200
NAME_FORBIDDEN = set('/\\:*?"<>|')
_RESERVED = {"CON", "PRN", "AUX", "NUL"} | {
    f"{dev}{k}" for dev in ("COM", "LPT") for k in (*"0123456789", "\u00b9", "\u00b2", "\u00b3")
}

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


def _shown(value) -> str:
    """``value`` for a message: its repr, at most 80 characters (a huge integer by size)."""
    if isinstance(value, int) and value.bit_length() > 256:
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(field: str, message: str, value=None) -> SceneError:
    shown = "" if value is None else f" (got {_shown(value)})"
    return SceneError(f"scene: {field}: {message}{shown}")


def _number(value, field: str, low=None, high=None, low_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise _fail(field, "expected a number", value)
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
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


def _check_name(name, field: str) -> str:
    """A person's name, if it is a safe file name on every OS (``NAME_*`` above)."""
    rule = (
        f"a name is 1-{NAME_MAX_CHARS} characters and at most {NAME_MAX_BYTES} bytes of "
        'UTF-8, without control characters or any of / \\ : * ? " < > |, not starting with '
        "'.' or a space, not ending with '.' or a space, and not a Windows device name "
        "(CON, PRN, AUX, NUL, COM1-9, LPT1-9)"
    )
    if not isinstance(name, str) or not name or len(name) > NAME_MAX_CHARS:
        raise _fail(field, rule, name)
    try:
        size = len(name.encode("utf-8"))
    except UnicodeEncodeError:  # a lone surrogate
        raise _fail(field, f"is not valid Unicode; {rule}", name) from None
    bad = next((c for c in name if c in NAME_FORBIDDEN or unicodedata.category(c) == "Cc"), None)
    stem = name.split(".", 1)[0].strip().upper()
    if (
        size > NAME_MAX_BYTES
        or bad is not None
        or name[0] in ". "
        or name[-1] in ". "
        or stem in _RESERVED
        or not name.strip()
    ):
        raise _fail(field, rule, name)
    return name


def _file_key(name: str) -> str:
    """The name as a case-insensitive file system sees it (NFC, case folded)."""
    return unicodedata.normalize("NFC", name).casefold()


def _vector(value, field: str, size: int) -> np.ndarray:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != size:
        raise _fail(field, f"expected a list of {size} numbers", value)
    return np.array([_number(v, f"{field}[{i}]") for i, v in enumerate(value)])


def _check_keys(obj, allowed: set[str], field: str) -> None:
    if not isinstance(obj, dict):
        raise _fail(field, "expected an object", obj)
    unknown = sorted(set(obj) - allowed, key=str)
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), sorted(allowed), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise _fail(field, f"unknown key {unknown[0]!r}; {hint}allowed: {sorted(allowed)}")


@functools.lru_cache(maxsize=1)
def _default_body() -> Motion:
    return read_bvh(DEFAULT_BODY)  # a Motion is immutable (read-only arrays): safe to share


def default_pose(height_m: float | None = None) -> Motion:
    """The built-in standing body (one frame): faces +x, hip at x = y = 0, feet on the floor.

    ``height_m`` scales it so that the head joint (joint_5) is that high above the floor
    (the shipped body: 1.58 m; see ``scripts/studies/make_default_body.py``).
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
    hip = root + pose.offsets[0]  # joint 0's position (forward kinematics, the same bits)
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
        if "\0" in spec["bvh"]:
            raise _fail(f"{field}.bvh", "a file path cannot contain a NUL character")
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            motion = read_bvh(path)
        except LDPError as exc:
            text = str(exc)
            raise _fail(f"{field}.bvh", text if str(path) in text else f"{path}: {text}") from None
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


def _load_person(obj, i: int, base_dir: Path | None, limits: Limits) -> Person:
    field = f"people[{i}]"
    _check_keys(obj, _PERSON_KEYS, field)
    for key in ("name", "mass_kg", "pose"):
        if key not in obj:
            raise _fail(field, f"missing {key!r}")
    name = _check_name(obj["name"], f"{field}.name")
    mass = _number(obj["mass_kg"], f"{field}.mass_kg", limits.min_mass_kg, limits.max_mass_kg)
    pose = _load_pose(obj["pose"], f"{field}.pose", base_dir)
    heading = _number(obj.get("heading_deg", 0.0), f"{field}.heading_deg", -3600.0, 3600.0)
    position = obj.get("position_m")
    bound = limits.max_position_m
    if position is not None:
        position = _vector(position, f"{field}.position_m", 2)
        for k, x in enumerate(position):
            if abs(x) > bound:
                raise _fail(f"{field}.position_m[{k}]", f"must be within ±{bound:g} m", x)
    return Person(name=name, mass_kg=mass, pose=place_pose(pose, heading, position))


def _check_bodies(people: list[Person], first: int, limits: Limits) -> None:
    """The placed poses of ``people`` (``people[first]`` … of the scene) are finite, near the
    origin, standing on the floor and of a stature the physics honours; raises for the first
    that is not. One forward kinematics for all of them (a crowd of 10,000 in a fraction of a
    second, not one Python loop over the joints per person)."""
    if not people:
        return
    positions = forward_kinematics(
        np.stack([p.pose.offsets for p in people]),
        np.stack([p.pose.root_positions for p in people]),
        np.stack([p.pose.rotations for p in people]),
    )[:, 0]
    bound = limits.max_position_m
    with np.errstate(invalid="ignore"):  # NaN poses: refused first, as not finite
        lowest = positions[..., 2].min(axis=1)
        stature = positions[:, 5, 2] - lowest
        hip_above_ankles = positions[:, 0, 2] - 0.5 * (positions[:, 16, 2] + positions[:, 20, 2])
        hip = positions[:, 0, :2]
        # (holds for each person, what the first who fails it is told), in this order
        rules = (
            (np.isfinite(positions).all(axis=(1, 2)), lambda k: "is not finite"),
            (np.abs(hip).max(axis=1) <= bound,
             lambda k: f"its hip is at ({hip[k, 0]:.6g}, {hip[k, 1]:.6g}) m; give position_m "
                       f"within ±{bound:g} m"),
            (np.abs(lowest) <= limits.max_floor_offset_m,
             lambda k: f"its lowest joint is {lowest[k]:+.3f} m from the floor z = 0; a standing "
                       f"pose has it within ±{limits.max_floor_offset_m:g} m (is the BVH in "
                       "millimetres, z up?)"),
            ((limits.min_height_m <= stature) & (stature <= limits.max_height_m),
             lambda k: f"the body is {stature[k]:.3f} m tall (head joint above its lowest "
                       f"joint); the physics is bounded for {limits.min_height_m:g}-"
                       f"{limits.max_height_m:g} m"),
            (hip_above_ankles >= 0.3,
             lambda k: "is not a standing pose: the hip is less than 0.3 m above the ankles"),
        )  # fmt: skip
    fine = np.logical_and.reduce([holds for holds, _ in rules])
    for k in np.flatnonzero(~fine)[:1]:  # the first person who fails: the first rule they fail
        message = next(message for holds, message in rules if not holds[k])
        raise _fail(f"people[{first + k}].pose", message(k))


def _load_push(obj, i: int, names: dict, frames: int, limits: Limits) -> Push:
    field = f"pushes[{i}]"
    _check_keys(obj, _PUSH_KEYS, field)
    if not isinstance(obj.get("person"), str) or obj.get("person") not in names:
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
        force = np.hypot(arr[:, 0], arr[:, 1])
        torque = np.abs(arr[:, 2:]).max(axis=1)
        for value, limit, what in ((force, limits.max_force_n, "force |[F_x, F_y]|"),
                                   (torque, limits.max_torque_nm, "torque")):  # fmt: skip
            if value.max() > limit:
                k = int(np.argmax(value))
                raise _fail(f"{field}.generalized[{k}]", f"{what} above {limit:g}", rows[k])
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
        if not np.linalg.norm(force) <= limits.max_force_n:
            raise _fail(
                f"{field}.force_N", f"is stronger than {limits.max_force_n:g} N", obj["force_N"]
            )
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
    direction = _number(obj.get("direction_deg", 0.0), f"{field}.direction_deg", -3600.0, 3600.0)
    return Push(
        obj["person"],
        start,
        duration,
        preset=preset,
        direction_deg=direction,
        height_m=DEFAULT_PUSH_HEIGHT if height is None else height,
    )


def read_presets(path: Path = PRESETS_FILE) -> dict:
    """The calibrated push presets (``scripts/studies/calibrate_presets.py``), read once and kept
    until the file changes. Do not modify the returned dict. ``SceneError`` if unreadable."""
    try:
        st = os.stat(path)
        return _presets_cached(str(path), st.st_mtime_ns, st.st_size)
    except OSError as exc:
        raise SceneError(f"push presets {path} cannot be read: {exc}") from None


@functools.lru_cache(maxsize=4)
def _presets_cached(path: str, mtime_ns: int, size: int) -> dict:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SceneError(f"push presets {path} cannot be read: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("impulse_Ns"), dict):
        raise SceneError(f"push presets {path}: expected an object with 'impulse_Ns'")
    return data


def _check_push_heights(people: tuple[Person, ...], pushes: tuple[Push, ...]) -> None:
    """A push acts on the body: at most at the pushed person's head joint (joint_5) height
    above the floor (a higher point would be a lever arm beyond the body). The pushed
    people's head heights come from one forward kinematics per ``LOAD_CHUNK`` of them, found
    by name in a dict: linear in people and pushes (a search of ``people`` per pushed person
    took minutes for a crowd of 100,000 people pushed once each)."""
    index = {p.name: n for n, p in enumerate(people)}
    rows = [(k, index[push.person], push.height_m) for k, push in enumerate(pushes)
            if push.height_m is not None]  # fmt: skip
    if not rows:
        return
    order, who, height = (np.array(column) for column in zip(*rows, strict=True))
    head = np.full(len(people), np.nan)
    pushed = np.unique(who)
    for start in range(0, len(pushed), LOAD_CHUNK):
        chunk = pushed[start : start + LOAD_CHUNK]
        poses = [people[n].pose for n in chunk]
        head[chunk] = forward_kinematics(
            np.stack([pose.offsets for pose in poses]),
            np.stack([pose.root_positions for pose in poses]),
            np.stack([pose.rotations for pose in poses]),
        )[:, 0, 5, 2]
    above = np.flatnonzero(height > head[who])
    if above.size:
        k, n = int(order[above[0]]), int(who[above[0]])
        raise _fail(
            f"pushes[{k}].height_m",
            f"is above {people[n].name!r}'s head joint ({head[n]:.2f} m); a push acts on the body",
            float(height[above[0]]),
        )


def check_push_limits(scene: Scene, presets: dict | None = None, limits: Limits | None = None):
    """Refuse a scene whose pushes ask more than ``limits`` (default ``LIMITS``) allow, with
    the presets of the model that will predict it: ``{"impulse_Ns": {label: N·s}}`` (the
    calibrated ``presets.json``) or ``{"force_N": {label: N}}`` (force levels held for the
    push's duration); default: the shipped model set's (``default_presets``). ``load_scene``
    checks with the default; ``ldp predict`` checks again with the model it loads. Raises
    ``SceneError``."""
    limits = LIMITS if limits is None else limits
    _check_push_totals(scene.people, scene.pushes, scene.fps, limits, presets)


def default_presets() -> dict:
    """The presets the shipped model set uses (``predict.model_presets`` of ``models/``):
    ``{"force_N": …}`` from its artist stage, else ``read_presets()`` (also when the manifest
    cannot be read). Cached until the manifest changes."""
    try:
        st = os.stat(DEFAULT_MANIFEST)
        levels = _manifest_presets(str(DEFAULT_MANIFEST), st.st_mtime_ns, st.st_size)
    except OSError:
        levels = None
    return {"force_N": levels} if levels else read_presets()


@functools.lru_cache(maxsize=2)
def _manifest_presets(path: str, mtime_ns: int, size: int) -> dict | None:
    try:
        artist = json.loads(Path(path).read_text(encoding="utf-8"))["ipm"].get("artist") or {}
        levels = {str(k): float(v) for k, v in artist.get("presets_N", {}).items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return levels if set(levels) >= set(PRESETS) else None


def _check_push_totals(
    people: tuple[Person, ...],
    pushes: tuple[Push, ...],
    fps: int,
    limits: Limits,
    presets: dict | None = None,
) -> None:
    """Per person: the force and preset pushes' summed impulse / mass ≤ ``max_delta_v_m_s``
    and the sum of their forces acting at once ≤ ``max_force_n`` (time in units of
    1 / (60 · fps) s). ``generalized`` rows are bounded row by row in ``_load_push``."""
    if not any(p.generalized is None for p in pushes):
        return
    if any(p.preset for p in pushes) and not presets:
        presets = default_presets()
    index = {p.name: n for n, p in enumerate(people)}
    impulse = np.zeros(len(people))
    first: dict[int, int] = {}
    events: list[tuple[int, int, float]] = []  # (person, time, +force at start / − at end)
    for k, push in enumerate(pushes):
        if push.generalized is not None:
            continue
        n = index[push.person]
        first.setdefault(n, k)
        seconds = push.duration_frames / fps
        if push.preset is not None and "force_N" in presets:
            magnitude = float(presets["force_N"][push.preset])
        elif push.preset is not None:
            magnitude = float(presets["impulse_Ns"][push.preset]) / seconds
        else:
            magnitude = float(np.linalg.norm(push.force_N))
        impulse[n] += magnitude * seconds
        start, end = push.start_frame * 60, (push.start_frame + push.duration_frames) * 60
        events += [(n, start, magnitude), (n, end, -magnitude)]
    mass = np.array([p.mass_kg for p in people])
    for value, limit, unit in (
        (impulse / mass, limits.max_delta_v_m_s, "m/s"),
        (impulse, limits.max_impulse_ns, "N·s"),
    ):
        worst = int(np.argmax(value))
        if value[worst] > limit:
            what = "impulse / mass" if unit == "m/s" else "impulse"
            raise _fail(
                f"pushes[{first[worst]}]",
                f"the pushes on {people[worst].name!r} add up to {impulse[worst]:.1f} N·s, "
                f"{impulse[worst] / mass[worst]:.2f} m/s for their {mass[worst]:g} kg; the "
                f"physics is bounded up to {limit:g} {unit} of {what} (docs/SCENES.md "
                '"Limits")',
            )
    events.sort(key=lambda e: (e[0], e[1], e[2]))  # ends before starts at the same time
    person, total = -1, 0.0
    for n, _, delta in events:
        total = delta if n != person else total + delta
        person = n
        if total > limits.max_force_n * (1 + 1e-9):
            raise _fail(
                f"pushes[{first[n]}]",
                f"the pushes on {people[n].name!r} add up to {total:.0f} N at once; at most "
                f'{limits.max_force_n:g} N (docs/SCENES.md "Limits")',
            )


def _check_overlap(people: tuple[Person, ...], radius: float) -> None:
    """Refuse two people whose hips are closer than ``MIN_HIP_DISTANCE`` at frame 0 (the
    cell-grid neighbour search, so a crowd of 10,000 is checked in milliseconds)."""
    if len(people) < 2:
        return
    from .physics.neighbours import find_neighbours

    hips = np.stack([(p.pose.root_positions[0] + p.pose.offsets[0])[:2] for p in people])
    pairs = find_neighbours(hips, radius=radius).pairs
    if len(pairs):
        dist = np.linalg.norm(hips[pairs[:, 0]] - hips[pairs[:, 1]], axis=-1)
        a, b = (int(i) for i in pairs[int(np.argmin(dist))])
        a, b = min(a, b), max(a, b)
        raise _fail(
            f"people[{b}].position_m",
            f"{people[a].name!r} and {people[b].name!r} "
            f"overlap at frame 0: hips {float(dist.min()):.3f} m apart (need >= "
            f"{radius:g} m)",
        )


class _DuplicateKey(ValueError):
    pass


def _no_duplicates(pairs: list) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set = set()
        key = next(k for k, _ in pairs if k in seen or seen.add(k))
        where = (
            f" (in the object of name {obj['name']!r})" if isinstance(obj.get("name"), str) else ""
        )
        raise _DuplicateKey(f"key {key!r} appears twice in one object{where}")
    return obj


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > 30:
        raise _DuplicateKey(f"integer of {len(text)} digits; numbers have at most 30")
    return int(text)


def _json_depth(value, limit: int) -> int:
    """Nesting depth of parsed JSON, without recursion; stops past ``limit``."""
    stack, depth = [(value, 1)], 0
    while stack:
        item, level = stack.pop()
        if isinstance(item, (dict, list)):
            depth = max(depth, level)
            if depth > limit:
                return depth
            stack += [(v, level + 1) for v in (item.values() if isinstance(item, dict) else item)]
    return depth


def read_scene_json(path: Path, limits: Limits | None = None):
    """The parsed JSON of a scene file; ``SceneError`` if it is missing, not a regular file,
    too large, nested too deeply or not JSON (duplicate keys and integers of more than 30
    digits are refused too)."""
    limits = LIMITS if limits is None else limits
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise SceneError(f"scene: file not found: {path}") from None
    except (OSError, ValueError) as exc:
        raise SceneError(f"scene: cannot read {path}: {exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise SceneError(f"scene: {path} is a folder, expected a scene file (.json)")
    if not stat.S_ISREG(info.st_mode):
        raise SceneError(f"scene: {path} is not a regular file (a device or a pipe?)")
    if info.st_size > limits.max_scene_bytes:
        raise SceneError(
            f"scene: {path} has {info.st_size} bytes; at most {limits.max_scene_bytes} "
            f"({limits.max_scene_bytes // 2**20} MiB)"
        )
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_parse_int)
    except _DuplicateKey as exc:
        raise SceneError(f"scene: {path}: {exc}") from None
    except RecursionError:
        data = None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SceneError(f"scene: {path} is not valid JSON: {exc}") from None
    if data is None or _json_depth(data, limits.max_json_depth) > limits.max_json_depth:
        raise SceneError(f"scene: {path} is nested more than {limits.max_json_depth} levels deep")
    return data


def load_scene(
    scene: str | os.PathLike | dict,
    base_dir: str | os.PathLike | None = None,
    limits: Limits | None = None,
    progress=None,
):
    """Read and validate a scene (a JSON file path or a dict) → ``Scene``.

    Relative BVH paths resolve against the scene file's folder (or ``base_dir`` for a dict).
    ``limits``: what the scene may ask (default ``LIMITS``). ``progress(done, total)``:
    optional, after every ``LOAD_CHUNK`` people loaded (a crowd of 100,000 takes seconds).
    Raises ``SceneError`` naming the field and value of the first problem.
    """
    limits = LIMITS if limits is None else limits
    if isinstance(scene, dict):
        data = scene
        base = Path(base_dir) if base_dir is not None else None
    else:
        path = Path(scene)
        data = read_scene_json(path, limits)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
    _check_keys(data, _TOP_KEYS, "scene")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version != SCENE_VERSION:
        raise _fail("version", f"expected {SCENE_VERSION}", version)
    fps = data.get("fps", 60)
    if isinstance(fps, bool) or fps not in SUPPORTED_FPS:
        raise _fail("fps", f"expected one of {list(SUPPORTED_FPS)}", fps)
    frames = _integer(data.get("frames"), "frames", 1, MAX_FRAMES)
    seed = _integer(data.get("seed", 0), "seed", 0, 2**31 - 1)
    friction = data.get("friction")
    if friction is not None:
        friction = _number(friction, "friction", limits.min_friction, limits.max_friction)
    people_data = data.get("people")
    if not isinstance(people_data, list) or not people_data:
        raise _fail("people", "expected a non-empty list of people", people_data)
    if len(people_data) > limits.max_people:
        raise _fail("people", f"{len(people_data)} people; at most {limits.max_people}")
    people, names, checked = [], {}, 0
    for i, obj in enumerate(people_data):
        try:
            person = _load_person(obj, i, base, limits)
        except SceneError:
            _check_bodies(people[checked:], checked, limits)  # an earlier person's first
            raise
        key = _file_key(person.name)
        if key in names:
            other = people[names[key]].name
            same = "this name" if other == person.name else f"the same file name as {other!r}"
            _check_bodies(people[checked:], checked, limits)
            raise _fail(f"people[{i}].name", f"two people have {same}", person.name)
        names[key] = i
        people.append(person)
        if len(people) - checked == LOAD_CHUNK or i == len(people_data) - 1:
            _check_bodies(people[checked:], checked, limits)
            checked = len(people)
            if progress is not None:
                progress(checked, len(people_data))
    people = tuple(people)
    by_name = {p.name: i for i, p in enumerate(people)}
    pushes_data = data.get("pushes", [])
    if not isinstance(pushes_data, list):
        raise _fail("pushes", "expected a list", pushes_data)
    if len(pushes_data) > limits.max_pushes:
        raise _fail("pushes", f"{len(pushes_data)} pushes; at most {limits.max_pushes}")
    pushes = tuple(_load_push(p, i, by_name, frames, limits) for i, p in enumerate(pushes_data))
    _check_push_heights(people, pushes)
    _check_push_totals(people, pushes, int(fps), limits)
    protocol = any(p.generalized is not None for p in pushes)
    _check_overlap(
        people, limits.min_hip_distance_dataset_m if protocol else limits.min_hip_distance_m
    )
    return Scene(int(fps), frames, seed, friction, people, pushes)


def check_scene_file(path: str | os.PathLike, limits: Limits | None = None) -> None:
    """Validate a scene file as far as possible without Blender (render-farm submission).

    People may name an existing armature (``"armature": "<object>"``, for
    ``scripts/bake_blend.py``) instead of a pose: their pose comes from the .blend, so they
    are checked with a stand-in pose placed out of everybody's way. Raises ``SceneError``.
    """
    path = Path(path)
    data = read_scene_json(path, limits)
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
                # a 1 m grid from (-9000, -9000) m: inside the bounds, away from the shot
                person.setdefault("position_m", [-9000.0 + i % 1000, -9000.0 + i // 1000])
            stand_ins.append(person)
        data = dict(data, people=stand_ins)
    load_scene(data, base_dir=path.resolve().parent, limits=limits)
