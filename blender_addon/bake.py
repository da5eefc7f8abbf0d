"""The bake: Blender data → scene → ``ScenePredictor`` → keyframes. One code path for the Bake
button (synchronous or as a background job with Esc) and ``scripts/bake_blend.py``.

The bake starts at the first push's frame F (``frame_start`` without pushes): the scene is
built from the LDP characters' evaluated poses at F (their own animation there), their
masses (from their height when 0), the pushes, the friction override and the frame rate
``fps / fps_base``; scene frame k is Blender frame ``F + k`` and the scene has
``frame_end − F + 1`` frames. Before F every character plays its own animation.
Everything that can fail (reading, validation, prediction, a rig's control solve,
cancelling) happens before the first change to the file, so a failed bake leaves the file
unchanged.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.errors import LDPError, SceneError
from ldp_core.kinematics import motion_positions
from ldp_core.predict import Cancelled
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


#: A bake's progress callback: ``progress(fraction, stage)`` with the fraction 0 … 1 of the
#: whole bake done and what it does now ("predicting", or which rig's controls it solves);
#: returning False cancels the bake (``Cancelled``), leaving the file as it was.
Progress = Callable[[float, str], object]
#: The share of a bake's time a control solve (Rigify) gets in its progress, per rig, as a
#: multiple of the prediction's: a solved frame takes about 7× as long as a predicted one
#: (``scripts/bench/bench_bake.py --rigs rigify --people 1``: ~50 ms against ~7 ms a frame).
SOLVE_COST = 7.0


def solve_share(prepared: Prepared) -> float:
    """The fraction of the bake's progress that the control solves take (0 without any)."""
    solved = sum(prepared.rigs[o.name].controls is not None for o in prepared.characters)
    return SOLVE_COST * solved / (1.0 + SOLVE_COST * solved)


def applying(prepared: Prepared, prediction):
    """``apply`` as a generator: while rigs keyed through their controls are solved (Blender
    evaluates them frame by frame, ~30 ms a frame on Rigify's human rig), it yields
    (fraction of the solves done, stage) after each frame; it returns the summary. Nothing
    is written before every solve is done, so closing it early leaves the file unchanged."""
    scaled = prepared.scaled or {}
    motions, keys = {}, {}
    solving = [o for o in prepared.characters if prepared.rigs[o.name].controls is not None]
    total = max(1, sum(prediction.motions[o.name].num_frames for o in solving))
    done = 0
    for obj in (*solving, *(o for o in prepared.characters if o not in solving)):
        motion = prediction.motions[obj.name]
        if obj.name in scaled:
            motion = from_stature_range(motion, *scaled[obj.name])
        motions[obj.name] = motion
        rig = prepared.rigs[obj.name]
        steps = adapter.keys_for(rig, motion)
        stage = f"keying '{obj.name}' on its {_map_label(rig)} controls"
        while True:
            try:
                frames = next(steps)
            except StopIteration as finished:
                keys[obj.name] = finished.value
                break
            yield (done + frames) / total, f"{stage}, frame {frames} of {motion.num_frames}"
        if rig.controls is not None:
            done += motion.num_frames
    for obj in prepared.characters:
        adapter.write_bake(
            prepared.rigs[obj.name],
            motions[obj.name],
            prediction.net_force(obj.name),
            prepared.frame_start,
            prepared.blend_in,
            prepared.blend_back,
            keys[obj.name],
        )
    return _summary(prepared)


def apply(prepared: Prepared, prediction, progress: Progress | None = None) -> str:
    """Write ``prediction`` onto the characters; returns a one-line summary. ``progress``
    (fraction of the control solves done, stage) is called after each solved frame;
    returning False stops before anything is written and raises ``Cancelled``."""
    steps = applying(prepared, prediction)
    while True:
        try:
            fraction, stage = next(steps)
        except StopIteration as finished:
            return finished.value
        if progress is not None and progress(fraction, stage) is False:
            steps.close()
            raise Cancelled(f"bake cancelled while {stage}; nothing was changed")


def _summary(prepared: Prepared) -> str:
    scaled = prepared.scaled or {}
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


def _map_label(rig) -> str:
    preset = bone_maps.with_controls(rig.map_name)
    return preset.name if preset is not None else rig.map_name


def _controls_note(rig, frame_start: int) -> str:
    """What a bake through controls changed besides the motion (the IK/FK switches)."""
    if rig.controls is None:
        return ""
    note = f"; '{rig.obj.name}' keyed on its {_map_label(rig)} controls"
    if rig.controls.switches:
        labels = ", ".join(label for _, _, _, label in rig.controls.switches)
        note += f" with its switches set to FK from frame {frame_start} (keyed: {labels})"
    return note


def bake(scene, predictor, progress: Progress | None = None) -> str:
    """Prepare, predict and apply in one go (background mode, scripts, the sync button);
    ``progress`` (``Progress``) sees the prediction, then the control solves."""
    prepared = prepare(scene)
    share = solve_share(prepared)
    predicting = None
    if progress is not None:

        def predicting(done: int, total: int) -> object:
            return progress((1.0 - share) * done / max(total, 1), "predicting")

    prediction = predictor.predict(prepared.scene, progress=predicting)
    solving = None
    if progress is not None:

        def solving(fraction: float, stage: str) -> object:
            return progress(1.0 - share + share * fraction, stage)

    return apply(prepared, prediction, solving)


def clear(scene) -> int:
    """Clear the LDP bake of every character in ``scene``; returns how many were baked."""
    baked = [o for o in characters(scene) if o.ldp.baked]
    for obj in baked:
        adapter.clear_bake(obj)
    return len(baked)


class BakeJob:
    """A bake whose prediction runs in a worker thread (no Blender data is touched there),
    then its control solves (if any) in steps on the main thread (``advance``, from a modal
    operator's timer); ``cancel`` stops either before anything is written."""

    def __init__(self, scene, predictor):
        self.prepared = prepare(scene)
        self._predictor = predictor
        self._cancel = threading.Event()
        self._share = solve_share(self.prepared)
        #: Fraction 0 … 1 of the whole bake done, and what it does now.
        self.fraction = 0.0
        self.stage = "predicting"
        self._result = None
        self._error: BaseException | None = None
        self._steps = None
        self._summary: str | None = None
        self._thread = threading.Thread(target=self._run, name="ldp-bake", daemon=True)

    def _progress(self, done: int, total: int) -> bool:
        self.fraction = (1.0 - self._share) * done / max(total, 1)
        return not self._cancel.is_set()

    def _run(self) -> None:
        try:
            self._result = self._predictor.predict(self.prepared.scene, progress=self._progress)
        except BaseException as exc:  # handed to the main thread by advance() / finish()
            self._error = exc

    def start(self) -> None:
        self._thread.start()

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def predicted(self) -> bool:
        """The prediction is over (done, failed or cancelled)."""
        return not self._thread.is_alive()

    @property
    def done(self) -> bool:
        """Nothing is left but ``finish``."""
        return self.predicted and (self._error is not None or self._summary is not None)

    def advance(self, seconds: float = 0.1) -> bool:
        """Main thread, after the prediction: run the control solves and then the writing
        for about ``seconds`` (one solved frame at least); returns ``done``. A cancel or an
        error stops the solves with the file unchanged (``finish`` raises it)."""
        if not self.predicted or self.done:
            return self.done
        if self._steps is None:
            if self._result is None:
                self._error = LDPError("the bake ended without a prediction")
                return True
            self._steps = applying(self.prepared, self._result)
        until = time.perf_counter() + seconds
        try:
            while not self._cancel.is_set():
                fraction, self.stage = next(self._steps)
                self.fraction = 1.0 - self._share + self._share * fraction
                if time.perf_counter() >= until:
                    return False
            self._steps.close()
            self._error = Cancelled(f"bake cancelled while {self.stage}; nothing was changed")
        except StopIteration as finished:
            self._summary, self.fraction = finished.value, 1.0
        except BaseException as exc:
            self._steps.close()
            self._error = exc
        return True

    def finish(self) -> str:
        """Finish the bake on the main thread (``advance`` to the end) and return its
        summary; re-raises the prediction's or the solve's error (``Cancelled`` too)."""
        self._thread.join()
        while not self.advance(float("inf")):
            pass
        if self._error is not None:
            raise self._error
        return self._summary
