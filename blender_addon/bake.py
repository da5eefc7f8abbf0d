"""The bake: Blender data → scene → ``ScenePredictor`` → keyframes. One code path for the Bake
button (synchronous or as a background job with Esc) and ``scripts/bake_blend.py``.

The bake starts at the first push's frame F (``frame_start`` without pushes): the scene is
built from the LDP characters' evaluated poses at F (their own animation there), their
masses (from their height when 0), the pushes, the friction override and the frame rate
``fps / fps_base``; scene frame k is Blender frame ``F + k`` and the scene has
``frame_end − F + 1`` frames. Before F every character plays its own animation.
Everything that can fail (reading, validation, prediction, cancelling) happens before the
first change to the file, so a failed bake leaves the file unchanged.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.errors import LDPError, SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.scene import LIMITS, load_scene

from . import adapter, bone_maps, pushes, retarget


@dataclass
class Prepared:
    """What a bake needs from Blender, read before the prediction."""

    characters: list
    scene: object  # ldp_core.scene.Scene
    frame_start: int
    rigs: dict  # character name -> adapter.Rig
    blend_in: int
    blender_scene: object  # the bpy Scene, re-evaluated after writing
    #: Frames over which a character at rest blends back into its own animation (0: off).
    blend_back: int = 0
    #: character name -> (s, centre (3,)) for characters predicted scaled by s about the
    #: floor point under their hip (``into_stature_range``); absent: not scaled.
    scaled: dict = None
    #: character name -> (its mass kg, the mass predicted) for masses outside the model's.
    clamped: dict = None


def in_mass_range(mass_kg: float) -> float:
    """``mass_kg`` clamped into the masses the physics is bounded for (``LIMITS``)."""
    return min(max(float(mass_kg), LIMITS.min_mass_kg), LIMITS.max_mass_kg)


#: How far inside the model's stature range ``LIMITS`` a character is scaled (m).
STATURE_MARGIN_M = 0.002


def stature(pose: Motion) -> float:
    """Height m of the head joint above the lowest joint in the first frame (what
    ``ldp_core.scene`` bounds by ``LIMITS.min_height_m`` … ``max_height_m``)."""
    pos = motion_positions(pose)[0]
    return float(pos[5, 2] - pos[:, 2].min())


def into_stature_range(pose: Motion) -> tuple[Motion, float, np.ndarray]:
    """The one-frame ``pose`` scaled about the floor point under its hip ``c = (x, y, 0)``
    so that its stature lies in the model's range (1 when it does): (pose, s, c).

    The physics is bounded for the statures of its data (``LIMITS``, about 1.39–1.78 m of
    head joint height, i.e. people of about 1.50–1.92 m); a taller or shorter character is
    predicted as the same body scaled into the range, and ``from_stature_range`` scales the
    result back (joint paths and root motion by 1/s, i.e. by the leg-length ratio)."""
    height = stature(pose)
    low, high = LIMITS.min_height_m + STATURE_MARGIN_M, LIMITS.max_height_m - STATURE_MARGIN_M
    scale = min(max(height, low), high) / height
    centre = np.array([pose.root_positions[0, 0], pose.root_positions[0, 1], 0.0])
    if scale == 1.0:
        return pose, 1.0, centre
    root = centre + scale * (pose.root_positions - centre)
    return Motion(scale * pose.offsets, root, pose.rotations, pose.frame_time), scale, centre


def from_stature_range(motion: Motion, scale: float, centre: np.ndarray) -> Motion:
    """Undo ``into_stature_range`` on a predicted ``motion``: every joint position p goes
    to ``c + (p − c) / s`` (rotations unchanged)."""
    if scale == 1.0:
        return motion
    root = centre + (motion.root_positions - centre) / scale
    return Motion(motion.offsets / scale, root, motion.rotations, motion.frame_time)


def characters(scene) -> list:
    """The scene's LDP characters (armatures marked as such), sorted by name."""
    found = [o for o in scene.objects if o.type == "ARMATURE" and o.ldp.is_character]
    return sorted(found, key=lambda o: o.name)


def scene_fps(scene) -> int:
    """The scene's frame rate ``fps / fps_base`` as a whole number of frames per second."""
    fps = scene.render.fps / scene.render.fps_base
    if abs(fps - round(fps)) > 1e-3:
        raise SceneError(f"frame rate {fps:.4f} fps: LDP needs a whole number of frames per s")
    return round(fps)


def prepare(scene) -> Prepared:
    """Read the characters and pushes and validate them into an ``ldp_core`` Scene."""
    chars = characters(scene)
    if not chars:
        raise SceneError("no LDP characters in the scene: add a character or import a BVH")
    fps = scene_fps(scene)
    first, end = scene.frame_start, scene.frame_end
    settings = scene.ldp
    names = {o.name for o in chars}
    entries = [
        pushes.scene_entry(p, i, first, end, names, fps) for i, p in enumerate(settings.pushes)
    ]
    start = first + min((e["start_frame"] for e in entries), default=0)
    for entry in entries:
        entry["start_frame"] -= start - first
    current = scene.frame_current
    try:
        with adapter.pre_bake_state(chars):
            scene.frame_set(start)
            read = {o.name: adapter.read_rig(o, 1.0 / fps) for o in chars}
    finally:
        scene.frame_set(current)
    people, scaled, clamped = [], {}, {}
    for o in chars:
        pose = read[o.name][0]
        mass = o.ldp.mass_kg or retarget.mass_from_height(adapter.head_height(pose))
        if not LIMITS.min_mass_kg <= mass <= LIMITS.max_mass_kg:
            clamped[o.name] = (mass, in_mass_range(mass))
            mass = clamped[o.name][1]
        pose, scale, centre = into_stature_range(pose)
        if scale != 1.0:
            scaled[o.name] = (scale, centre)
        people.append({"name": o.name, "mass_kg": mass, "pose": pose})
    for entry in entries:  # a push on a scaled character lands at the scaled height
        if entry["person"] in scaled and "height_m" in entry:
            entry["height_m"] *= scaled[entry["person"]][0]
    data = {
        "version": 1,
        "fps": fps,
        "frames": end - start + 1,
        "seed": settings.seed,
        "friction": settings.friction if settings.use_friction else None,
        "people": people,
        "pushes": entries,
    }
    rigs = {name: rig for name, (_, rig) in read.items()}
    blend = (settings.blend_in_frames, scene, settings.blend_back_frames)
    return Prepared(chars, load_scene(data), start, rigs, *blend, scaled, clamped)


def apply(prepared: Prepared, prediction) -> str:
    """Write ``prediction`` onto the characters; returns a one-line summary."""
    scaled = prepared.scaled or {}
    for obj in prepared.characters:
        motion = prediction.motions[obj.name]
        if obj.name in scaled:
            motion = from_stature_range(motion, *scaled[obj.name])
        adapter.write_bake(
            prepared.rigs[obj.name],
            motion,
            prediction.net_force(obj.name),
            prepared.frame_start,
            prepared.blend_in,
            prepared.blend_back,
        )
    scene = prepared.blender_scene
    scene.frame_set(scene.frame_current)  # show the baked pose now
    count, frames = len(prepared.characters), prepared.scene.frames
    notes = "".join(_controls_note(prepared.rigs[o.name], prepared.frame_start)
                    for o in prepared.characters)  # fmt: skip
    for obj in prepared.characters:
        if obj.ldp.back_frame:
            notes += f"; '{obj.name}' back to its animation from frame {obj.ldp.back_frame}"
    for name, (mass, used) in sorted((prepared.clamped or {}).items()):
        notes += f"; '{name}' weighs {mass:.1f} kg, predicted at {used:g} kg (the model's range)"
    for name, (scale, _) in sorted(scaled.items()):
        notes += (f"; '{name}' is outside the model's statures and was predicted "
                  f"{scale:.2f}× its size, then scaled back")  # fmt: skip
    return f"LDP: baked {count} character{'s' * (count != 1)} over {frames} frames{notes}"


def _controls_note(rig, frame_start: int) -> str:
    """What a bake through controls changed besides the motion (the IK/FK switches)."""
    if rig.controls is None:
        return ""
    preset = bone_maps.with_controls(rig.map_name)
    name = preset.name if preset is not None else rig.map_name
    note = f"; '{rig.obj.name}' keyed on its {name} controls"
    if rig.controls.switches:
        labels = ", ".join(label for _, _, _, label in rig.controls.switches)
        note += f" with its switches set to FK from frame {frame_start} (keyed: {labels})"
    return note


def bake(scene, predictor, progress=None) -> str:
    """Prepare, predict and apply in one go (background mode, scripts, the sync button)."""
    prepared = prepare(scene)
    prediction = predictor.predict(prepared.scene, progress=progress)
    return apply(prepared, prediction)


def clear(scene) -> int:
    """Clear the LDP bake of every character in ``scene``; returns how many were baked."""
    baked = [o for o in characters(scene) if o.ldp.baked]
    for obj in baked:
        adapter.clear_bake(obj)
    return len(baked)


class BakeJob:
    """A bake whose prediction runs in a worker thread (no Blender data is touched there);
    ``cancel`` makes the prediction's progress callback return False."""

    def __init__(self, scene, predictor):
        self.prepared = prepare(scene)
        self._predictor = predictor
        self._cancel = threading.Event()
        self.fraction = 0.0
        self._result = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="ldp-bake", daemon=True)

    def _progress(self, done: int, total: int) -> bool:
        self.fraction = done / max(total, 1)
        return not self._cancel.is_set()

    def _run(self) -> None:
        try:
            self._result = self._predictor.predict(self.prepared.scene, progress=self._progress)
        except BaseException as exc:  # handed to the main thread by finish()
            self._error = exc

    def start(self) -> None:
        self._thread.start()

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def finish(self) -> str:
        """Apply the prediction (main thread); re-raises the worker's error."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        if self._result is None:
            raise LDPError("the bake ended without a prediction")
        return apply(self.prepared, self._result)
