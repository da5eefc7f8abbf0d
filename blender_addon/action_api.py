"""The adapter's shim over Blender's three Action APIs.

* 4.2–4.3: legacy actions only (``action.fcurves``, ``action.groups``).
* 4.4–4.5: slotted, layered actions, legacy API still present.
* 5.x: slotted, layered actions only (``strip.channelbag(slot).fcurves``).

Everything that depends on the version is here; ``adapter.py`` calls these functions and
never looks at ``action.fcurves`` or slots itself.
"""

from __future__ import annotations

import math

import bpy

#: Slotted/layered actions exist (Blender 4.4 and later).
LAYERED = "layers" in bpy.types.Action.bl_rna.properties
#: ``channelbag.fcurves.new`` takes ``group_name`` (5.0 and later).
_NEW_TAKES_GROUP = LAYERED and (
    "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions["new"].parameters
)


class CurveSet:
    """Creates F-curves of one action for one object, grouped by channel group name."""

    def __init__(self, obj, action):
        if LAYERED:
            slot = obj.animation_data.action_slot
            layer = action.layers[0] if action.layers else action.layers.new("Layer")
            strip = layer.strips[0] if layer.strips else layer.strips.new(type="KEYFRAME")
            bag = strip.channelbag(slot, ensure=True)
            self._curves, self._groups = bag.fcurves, bag.groups
        else:
            self._curves = action.fcurves
            self._groups = action.groups

    def new(self, data_path: str, index: int, group: str):
        """A new, empty F-curve for ``data_path[index]`` in channel group ``group``."""
        if LAYERED and _NEW_TAKES_GROUP:
            return self._curves.new(data_path, index=index, group_name=group)
        if LAYERED:  # 4.4–4.5: the group is set on the new curve
            fcurve = self._curves.new(data_path, index=index)
            fcurve.group = self._groups.get(group) or self._groups.new(group)
            return fcurve
        if group not in self._groups:
            self._groups.new(group)
        return self._curves.new(data_path, index=index, action_group=group)


def slot_identifier(obj) -> str:
    """Identifier of the object's current action slot ('' before 4.4 or when none)."""
    adt = obj.animation_data
    if not LAYERED or adt is None or adt.action_slot is None:
        return ""
    return adt.action_slot.identifier


def assign(obj, action, slot_id: str = "") -> None:
    """Make ``action`` (or None) the object's active action, with slot ``slot_id`` if given."""
    adt = obj.animation_data_create()
    adt.action = action
    if LAYERED and action is not None and slot_id:
        slot = next((s for s in action.slots if s.identifier == slot_id), None)
        if slot is not None:
            adt.action_slot = slot


def new_action(obj, name: str):
    """A new empty action, assigned to ``obj`` (with its own object slot on 4.4+)."""
    action = bpy.data.actions.new(name)
    adt = obj.animation_data_create()
    if LAYERED:
        slot = action.slots.new(id_type="OBJECT", name=obj.name)
        adt.action = action
        adt.action_slot = slot
    else:
        adt.action = action
    return action


def add_strip(obj, track_name: str, action, slot_id: str, span, fade=None):
    """Put ``action`` on a new NLA track ``track_name`` (on top), as a REPLACE strip that
    plays the action's own frames ``span`` = (first, last) one to one and holds outside.

    ``fade`` = (f0, f1): the strip's influence is keyed 0 at f0 and 1 at f1 (and later; for
    f1 = f0, 0 at f0 − 1 and 1 at f0); None: influence 1 everywhere. Returns the track.
    """
    adt = obj.animation_data_create()
    track = adt.nla_tracks.new()
    track.name = track_name
    first, last = float(span[0]), float(span[1])
    strip = track.strips.new(action.name, int(math.floor(first)), action)
    if LAYERED and slot_id and hasattr(strip, "action_slot"):
        slot = next((s for s in action.slots if s.identifier == slot_id), None)
        if slot is not None:
            strip.action_slot = slot
    strip.use_sync_length = False
    strip.action_frame_start, strip.action_frame_end = first, max(last, first + 1.0)
    strip.frame_start_ui = first
    strip.blend_type = "REPLACE"
    strip.extrapolation = "HOLD"
    if fade is not None:
        strip.use_animated_influence = True
        curve = strip.fcurves.find("influence")
        curve.keyframe_points.clear()
        f0, f1 = float(fade[0]), float(fade[1])
        curve.keyframe_points.insert(f0 if f1 > f0 else f0 - 1.0, 0.0, options={"FAST"})
        curve.keyframe_points.insert(f1, 1.0, options={"FAST"})
        for point in curve.keyframe_points:
            point.interpolation = "LINEAR"
        curve.update()
    return track


def remove_track(obj, track_name: str) -> None:
    """Remove the NLA track ``track_name`` (no-op when absent)."""
    adt = obj.animation_data
    if adt is None:
        return
    track = adt.nla_tracks.get(track_name)
    if track is not None:
        adt.nla_tracks.remove(track)
