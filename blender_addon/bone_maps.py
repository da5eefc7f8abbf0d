"""Bone maps: which bone of a rig plays each of the 22 LDP joints (no bpy; pure Python).

A map names, per LDP joint, the rig's bone whose head sits at that joint (``JOINT_KEYS``,
in the order of ``ldp_core.skeleton``: hip 0; spine 1–3; neck 4; head 5; right arm 6–9
clavicle, upper arm, forearm, hand; left arm 10–13; right leg 14–17 thigh, shin, foot, toe;
left leg 18–21). The JSON form, used for the shipped presets (``bone_maps/*.json``) and for
export / import::

    {"format": "ldp-bone-map", "version": 1, "name": "Mixamo",
     "any_namespace": true,                      # optional: match "<any prefix>:Hips"
     "bones": {"hips": "mixamorig:Hips", "spine_1": "mixamorig:Spine", ...}}

Bones between two mapped bones (e.g. UE5's spine_02) follow their parent rigidly during
the bake; every other bone (fingers, face, twist bones, props) keeps its own animation.
The leaf joints ``OPTIONAL_KEYS`` (head, hands, toes) may be left unmapped.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

from ldp_core.errors import SceneError

FORMAT = "ldp-bone-map"
VERSION = 1
PRESET_DIR = Path(__file__).resolve().parent / "bone_maps"
#: LDP joint keys in joint order (joint j is ``JOINT_KEYS[j]``).
JOINT_KEYS: tuple[str, ...] = (
    "hips", "spine_1", "spine_2", "spine_3", "neck", "head",
    "r_clavicle", "r_upper_arm", "r_forearm", "r_hand",
    "l_clavicle", "l_upper_arm", "l_forearm", "l_hand",
    "r_thigh", "r_shin", "r_foot", "r_toe",
    "l_thigh", "l_shin", "l_foot", "l_toe",
)  # fmt: skip
#: Leaf joints a rig may lack (no toe, hand or head bone): their position is then the tail
#: of the parent joint's bone (the foot's, forearm's, neck's), and nothing is keyed for them.
OPTIONAL_KEYS: tuple[str, ...] = ("head", "r_hand", "l_hand", "r_toe", "l_toe")
#: Preset tried first when detecting (the add-on's own rig), then the others by name.
OWN_PRESET = "ldp"


class BoneMapError(SceneError):
    """A bone map that cannot be used on a rig (missing joints, bad file)."""


@dataclass(frozen=True)
class BoneMap:
    """A named map: ``bones[j]`` is the bone of LDP joint j (22 names, ``""`` = unmapped)."""

    name: str
    bones: tuple[str, ...]
    any_namespace: bool = False

    def to_json(self) -> str:
        data = {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "any_namespace": self.any_namespace,
            "bones": dict(zip(JOINT_KEYS, self.bones, strict=True)),
        }
        return json.dumps(data, indent=2) + "\n"

    def missing(self) -> list[str]:
        """Joint keys without a bone."""
        return [k for k, b in zip(JOINT_KEYS, self.bones, strict=True) if not b]


def from_dict(data, source: str) -> BoneMap:
    """A ``BoneMap`` from its JSON dict; ``BoneMapError`` naming ``source`` and the field."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise BoneMapError(f'bone map {source}: expected an object with "format": "{FORMAT}"')
    if data.get("version") != VERSION:
        raise BoneMapError(f"bone map {source}: version: expected {VERSION}, got "
                           f"{data.get('version')!r}")  # fmt: skip
    bones = data.get("bones")
    if not isinstance(bones, dict):
        raise BoneMapError(f"bone map {source}: bones: expected an object joint → bone name")
    unknown = sorted(set(bones) - set(JOINT_KEYS))
    if unknown:
        raise BoneMapError(f"bone map {source}: bones: unknown joint {unknown[0]!r}; joints "
                           f"are {', '.join(JOINT_KEYS)}")  # fmt: skip
    names = []
    for key in JOINT_KEYS:
        value = bones.get(key, "")
        if not isinstance(value, str):
            raise BoneMapError(f"bone map {source}: bones.{key}: expected a bone name")
        names.append(value)
    used = [n for n in names if n]
    dup = next((n for i, n in enumerate(used) if n in used[:i]), None)
    if dup is not None:
        raise BoneMapError(f"bone map {source}: bone {dup!r} is mapped to two joints")
    name = data.get("name", source)
    return BoneMap(str(name), tuple(names), bool(data.get("any_namespace", False)))


def load(path: str | Path) -> BoneMap:
    """Read a bone map JSON file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BoneMapError(f"bone map file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BoneMapError(f"bone map {path} is not valid JSON: {exc}") from None
    return from_dict(data, str(path))


@functools.lru_cache(maxsize=1)
def presets() -> dict[str, BoneMap]:
    """The shipped presets by file stem (``ldp``, ``mixamo``, ``smpl``, ``ue5``);
    read once (the dict must not be changed)."""
    return {p.stem: load(p) for p in sorted(PRESET_DIR.glob("*.json"))}


def _local(name: str) -> str:
    return name.rsplit(":", 1)[-1]


def resolve(bone_map: BoneMap, bone_names) -> tuple[tuple[str, ...], list[str]]:
    """The rig's bone for every joint (``""`` when not found) and the missing joint keys.

    With ``any_namespace`` a map entry ``"ns:Hips"`` also matches ``"other:Hips"`` and
    ``"Hips"`` (Mixamo files come with ``mixamorig:``, ``mixamorig1:`` … prefixes).
    """
    names = list(bone_names)
    present = set(names)
    by_local: dict[str, str] = {}
    if bone_map.any_namespace:
        for n in names:
            by_local.setdefault(_local(n), n)
    found, missing = [], []
    for key, wanted in zip(JOINT_KEYS, bone_map.bones, strict=True):
        bone = wanted if wanted in present else ""
        if not bone and wanted and bone_map.any_namespace:
            bone = by_local.get(_local(wanted), "")
        found.append(bone)
        if not bone:
            missing.append(key)
    return tuple(found), missing


def required(missing: list[str]) -> list[str]:
    """The joints of ``missing`` a rig cannot do without (all but ``OPTIONAL_KEYS``)."""
    return [k for k in missing if k not in OPTIONAL_KEYS]


def detect(bone_names) -> tuple[str, tuple[str, ...]]:
    """The preset that maps the 22 joints of a rig with these bones (the leaf joints of
    ``OPTIONAL_KEYS`` may be absent, ``""``): (preset, bones); of several, the one that
    finds the most joints.

    Raises ``BoneMapError`` listing the joints the closest preset misses and how to map
    them when no preset fits.
    """
    names = list(bone_names)
    table = presets()
    order = [OWN_PRESET] + sorted(k for k in table if k != OWN_PRESET)
    best = None
    for key in order:
        if key not in table:
            continue
        bones, missing = resolve(table[key], names)
        score = (len(required(missing)), len(missing))
        if best is None or score < best[0]:
            best = (score, key, bones, missing)
    if best is None:
        raise BoneMapError("no bone map presets")
    (needed, _), key, bones, missing = best
    if needed:
        raise BoneMapError(missing_message(key, required(missing)))
    return key, bones


def closest(bone_names, preset: str = "") -> tuple[str, tuple[str, ...], list[str]]:
    """(preset, bones, missing joint keys) of the named preset on a rig with these bones,
    or of the detected one, or else of the preset that finds the most joints."""
    names = list(bone_names)
    table = presets()
    if preset and preset not in table:
        raise BoneMapError(f"unknown bone map preset {preset!r}; presets: {', '.join(table)}")
    if not preset:
        try:
            preset = detect(names)[0]
        except BoneMapError:
            preset = min(table, key=lambda k: (len(resolve(table[k], names)[1]), k))
    bones, missing = resolve(table[preset], names)
    return preset, bones, missing


def missing_message(preset: str, missing: list[str]) -> str:
    """One line: which joints a map lacks and how to map them."""
    return (
        f"no bone map fits this rig (closest preset '{preset}' lacks "
        f"{len(missing)} of the 17 joints every rig needs: {', '.join(missing)}); map them "
        "in the LDP panel (Bone Map), or give a bone map JSON file ('bone_map' in the "
        "scene file)"
    )
