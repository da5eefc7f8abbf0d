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

from ldp_core.errors import LDPError, SceneError
from ldp_core.scene import load_scene

from . import adapter, pushes, retarget


@dataclass
class Prepared:
    """What a bake needs from Blender, read before the prediction."""

    characters: list
    scene: object  # ldp_core.scene.Scene
    frame_start: int
    rigs: dict  # character name -> adapter.Rig
    blend_in: int
    blender_scene: object  # the bpy Scene, re-evaluated after writing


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
    people = []
    for o in chars:
        pose = read[o.name][0]
        mass = o.ldp.mass_kg or retarget.mass_from_height(adapter.head_height(pose))
        people.append({"name": o.name, "mass_kg": mass, "pose": pose})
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
    return Prepared(chars, load_scene(data), start, rigs, settings.blend_in_frames, scene)


def apply(prepared: Prepared, prediction) -> str:
    """Write ``prediction`` onto the characters; returns a one-line summary."""
    for obj in prepared.characters:
        adapter.write_bake(
            prepared.rigs[obj.name],
            prediction.motions[obj.name],
            prediction.net_force(obj.name),
            prepared.frame_start,
            prepared.blend_in,
        )
    scene = prepared.blender_scene
    scene.frame_set(scene.frame_current)  # show the baked pose now
    count, frames = len(prepared.characters), prepared.scene.frames
    return f"LDP: baked {count} character{'s' * (count != 1)} over {frames} frames"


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
