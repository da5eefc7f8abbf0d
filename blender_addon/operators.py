"""Operators (all under ``ldp.``). Each gathers its properties, calls one function, reports;
they catch only ``ldp_core`` errors (``LDPError``), report them and return CANCELLED with
the file unchanged."""

from __future__ import annotations

import dataclasses
import math

import bpy
from bpy.props import EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import adapter, bake, bone_maps, pushes, rig, runtime
from .properties import PRESETS, PUSH_KINDS
from .runtime import LDPError


def _failed(op, exc: Exception) -> set:
    op.report({"ERROR"}, f"LDP: {exc}")
    return {"CANCELLED"}


class LDP_OT_add_character(bpy.types.Operator):
    """Add a character (22-joint rig with a mannequin) standing at the 3D cursor"""

    bl_idname = "ldp.add_character"
    bl_label = "Add Character"
    bl_options = {"REGISTER", "UNDO"}

    name: StringProperty(name="Name", default="Person", description="Name of the new character.")
    height_m: FloatProperty(
        name="Height",
        default=0.0,
        min=0.0,
        soft_max=2.2,
        subtype="DISTANCE",
        description="Body height in metres; 0 keeps the default body's height.",
    )
    mass_kg: FloatProperty(
        name="Mass", default=75.0, min=0.0, description="Body mass of the character in kilograms."
    )
    heading_deg: FloatProperty(
        name="Heading",
        default=0.0,
        description="Direction the character faces, degrees from +x towards +y.",
    )

    def execute(self, context):
        try:
            from ldp_core.scene import default_pose

            motion = default_pose(self.height_m or None)
            obj = rig.build_character(context, self.name, motion, self.mass_kg)
        except LDPError as exc:
            return _failed(self, exc)
        obj.location += context.scene.cursor.location
        obj.rotation_euler = (0.0, 0.0, math.radians(self.heading_deg))
        self.report({"INFO"}, f"LDP: added character '{obj.name}'")
        return {"FINISHED"}


class LDP_OT_import_bvh(bpy.types.Operator, ImportHelper):
    """Import an FZJ BVH file (millimetres, Z-up, 22 joints) as a character"""

    bl_idname = "ldp.import_bvh"
    bl_label = "Import FZJ BVH"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    mass_kg: FloatProperty(
        name="Mass", default=75.0, min=0.0, description="Body mass of the character in kilograms."
    )

    def execute(self, context):
        try:
            obj = rig.import_fzj_bvh(context, self.filepath, self.mass_kg)
        except LDPError as exc:
            return _failed(self, exc)
        self.report({"INFO"}, f"LDP: imported character '{obj.name}'")
        return {"FINISHED"}


class LDP_OT_add_push(bpy.types.Operator):
    """Push the active character, starting at the current frame (direction from the view
    when invoked in a 3D viewport)"""

    bl_idname = "ldp.add_push"
    bl_label = "Add Push"
    bl_options = {"REGISTER", "UNDO"}

    kind: EnumProperty(name="Kind", items=PUSH_KINDS[:2], description="How the push is given.")
    preset: EnumProperty(
        name="Strength", items=PRESETS, default="medium", description="Preset push strength."
    )
    direction_deg: FloatProperty(
        name="Direction", default=0.0, description="World azimuth of the push in degrees."
    )
    force_N: FloatVectorProperty(
        name="Force",
        size=3,
        default=(350.0, 0.0, 0.0),
        description="Force vector in newtons (world axes).",
    )
    height_m: FloatProperty(
        name="Height",
        default=1.3,
        min=0.0,
        subtype="DISTANCE",
        description="Contact height above the floor in metres.",
    )
    start_frame: IntProperty(
        name="Start", default=-1, description="First Blender frame; -1 uses the current frame."
    )
    duration_frames: IntProperty(
        name="Duration",
        default=0,
        min=0,
        description="Length of the push in Blender frames; 0 lasts 0.2 s at the scene's frame "
        "rate (12 frames at 60 fps, 6 at 30, 5 at 24).",
    )

    def invoke(self, context, event):
        # The sidebar has no view of its own; the 3D view's main region has.
        view = context.region_data or getattr(context.space_data, "region_3d", None)
        if view is not None:  # the top view pushes towards the screen's up, not +x
            self.direction_deg = pushes.view_direction_deg(view.view_rotation)
            force = math.hypot(self.force_N[0], self.force_N[1])
            angle = math.radians(self.direction_deg)
            self.force_N = (force * math.cos(angle), force * math.sin(angle), self.force_N[2])
        return self.execute(context)

    def execute(self, context):
        scene = context.scene
        start = scene.frame_current if self.start_frame < 0 else self.start_frame
        fps = scene.render.fps / scene.render.fps_base
        values = self.as_keywords(ignore=("start_frame",))
        values["duration_frames"] = self.duration_frames or pushes.default_duration(fps)
        try:
            push = pushes.add_push(scene.ldp, context.active_object, start_frame=start, **values)
        except LDPError as exc:
            return _failed(self, exc)
        push.fps = fps
        self.report({"INFO"}, f"LDP: added {push.name} on '{push.target.name}' at frame {start}")
        return {"FINISHED"}


class LDP_OT_remove_push(bpy.types.Operator):
    """Remove the selected push"""

    bl_idname = "ldp.remove_push"
    bl_label = "Remove Push"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return len(context.scene.ldp.pushes) > 0

    def execute(self, context):
        settings = context.scene.ldp
        settings.pushes.remove(min(settings.active_push_index, len(settings.pushes) - 1))
        settings.active_push_index = max(0, settings.active_push_index - 1)
        return {"FINISHED"}


class LDP_OT_bake(bpy.types.Operator):
    """Predict how the characters react to the pushes and bake it into a new action per
    character (their previous actions are kept); Esc cancels"""

    bl_idname = "ldp.bake"
    bl_label = "Bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            summary = bake.bake(context.scene, runtime.predictor(context), self._progress(wm))
        except LDPError as exc:
            return _failed(self, exc)
        finally:
            wm.progress_end()
        self.report({"INFO"}, summary)
        return {"FINISHED"}

    @staticmethod
    def _progress(wm):
        def progress(fraction: float, _stage: str) -> bool:
            wm.progress_update(fraction)
            return True

        return progress

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._job = bake.BakeJob(context.scene, runtime.predictor(context))
        except LDPError as exc:
            return _failed(self, exc)
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        self._job.start()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
        elif event.type == "TIMER":
            self._job.advance(0.08)  # the control solves (Rigify) run here, in slices
        wm = context.window_manager
        wm.progress_update(self._job.fraction)
        context.workspace.status_text_set(
            f"LDP: {self._job.stage} ({100 * self._job.fraction:.0f}%), Esc cancels"
        )
        if not self._job.done:
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        try:
            summary = self._job.finish()
        except LDPError as exc:
            return _failed(self, exc)
        self.report({"INFO"}, summary)
        return {"FINISHED"}


class LDP_OT_clear_bake(bpy.types.Operator):
    """Remove the LDP bake and give every character back the action it had before"""

    bl_idname = "ldp.clear_bake"
    bl_label = "Clear Bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        count = bake.clear(context.scene)
        self.report({"INFO"}, f"LDP: cleared the bake of {count} character(s)")
        return {"FINISHED"}


class LDP_OT_retime_pushes(bpy.types.Operator):
    """Convert pushes set at another frame rate to the scene's (same times in seconds)"""

    bl_idname = "ldp.retime_pushes"
    bl_label = "Retime Pushes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        render = context.scene.render
        fps = render.fps / render.fps_base
        count = sum(pushes.retime(p, fps) for p in context.scene.ldp.pushes)
        self.report({"INFO"}, f"LDP: retimed {count} push(es) to {fps:g} fps")
        return {"FINISHED"}


def _active_armature(context):
    obj = context.active_object
    if obj is None or obj.type != "ARMATURE":
        raise bone_maps.BoneMapError("select an armature first")
    return obj


class LDP_OT_detect_bone_map(bpy.types.Operator):
    """Fill the active armature's bone map from a preset (detected from the bone names, or
    the one chosen); joints the preset does not find stay empty for you to pick (head,
    hands, toes and all but one spine joint may stay empty)"""

    bl_idname = "ldp.detect_bone_map"
    bl_label = "Detect Bone Map"
    bl_options = {"REGISTER", "UNDO"}

    preset: StringProperty(
        name="Preset",
        default="",
        description="Preset name (ldp, mixamo, rigify, smpl, ue5); empty = detect from the "
        "bone names.",
    )

    def execute(self, context):
        try:
            obj = _active_armature(context)
            key, bones, missing = bone_maps.closest([b.name for b in obj.data.bones], self.preset)
        except LDPError as exc:
            return _failed(self, exc)
        name = bone_maps.presets()[key].name
        adapter.store_map(obj, name, bones)
        note = bone_maps.missing_note(missing)
        self.report({"INFO"}, f"LDP: bone map '{name}' on '{obj.name}'{note}")
        return {"FINISHED"}


class LDP_OT_clear_bone_map(bpy.types.Operator):
    """Forget the active armature's stored bone map (it is detected from the names again)"""

    bl_idname = "ldp.clear_bone_map"
    bl_label = "Clear Bone Map"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            obj = _active_armature(context)
        except LDPError as exc:
            return _failed(self, exc)
        obj.ldp.bone_map.clear()
        obj.ldp.bone_map_name = ""
        return {"FINISHED"}


class LDP_OT_export_bone_map(bpy.types.Operator, ExportHelper):
    """Save the active armature's bone map (stored or detected) as a JSON file"""

    bl_idname = "ldp.export_bone_map"
    bl_label = "Export Bone Map"

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        try:
            obj = _active_armature(context)
            name, bones = adapter.bone_map(obj)
        except LDPError as exc:
            return _failed(self, exc)
        spec = bone_maps.with_controls(name)  # a Rigify map keeps its controls
        chosen = bone_maps.BoneMap(name, bones)
        if spec is not None:
            chosen = dataclasses.replace(spec, name=name, bones=bones)
        with open(self.filepath, "w", encoding="utf-8") as handle:
            handle.write(chosen.to_json())
        self.report({"INFO"}, f"LDP: wrote bone map '{name}' to {self.filepath}")
        return {"FINISHED"}


class LDP_OT_import_bone_map(bpy.types.Operator, ImportHelper):
    """Load a bone map JSON file onto the active armature"""

    bl_idname = "ldp.import_bone_map"
    bl_label = "Import Bone Map"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        try:
            obj = _active_armature(context)
            loaded = bone_maps.load(self.filepath)
            bones, missing = bone_maps.resolve(loaded, [b.name for b in obj.data.bones])
        except LDPError as exc:
            return _failed(self, exc)
        adapter.store_map(obj, loaded.name, bones)
        note = bone_maps.missing_note(missing)
        self.report({"INFO"}, f"LDP: bone map '{loaded.name}' on '{obj.name}'{note}")
        return {"FINISHED"}


classes = (
    LDP_OT_add_character,
    LDP_OT_import_bvh,
    LDP_OT_add_push,
    LDP_OT_remove_push,
    LDP_OT_bake,
    LDP_OT_clear_bake,
    LDP_OT_retime_pushes,
    LDP_OT_detect_bone_map,
    LDP_OT_clear_bone_map,
    LDP_OT_export_bone_map,
    LDP_OT_import_bone_map,
)
register, unregister = bpy.utils.register_classes_factory(classes)
