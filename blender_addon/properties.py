"""Add-on state stored in the .blend file.

* ``Scene.ldp`` (``LDP_PG_scene``): the pushes, floor friction, sampler seed, arrow display.
* ``Object.ldp`` (``LDP_PG_object``): per character: whether the armature takes part, its
  body mass (kg; 0 = from its height), its bone map (LDP joint → bone), and what a bake
  replaced (the user's action, bone values), so that Clear Bake restores the file as it was.

Units: frames are Blender frames, forces N, torques N·m, heights and lengths m, angles
degrees (world azimuth, counter-clockwise from +x seen from above, +z up).
"""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ldp_core.scene import LIMITS

PRESETS = (
    ("weak", "Weak", "A weak push, calibrated on the data's weak trials"),
    ("medium", "Medium", "A medium push, calibrated on the data's medium trials"),
    ("strong", "Strong", "A strong push, calibrated on the data's strong trials"),
)
PUSH_KINDS = (
    ("PRESET", "Preset", "A weak, medium or strong push in a horizontal direction"),
    ("VECTOR", "Force", "A force vector in newtons, in world axes"),
    (
        "GENERALIZED",
        "Generalized",
        "Generalized pendulum forces per 60 Hz step, as read from a scene file",
    ),
)


def _is_armature(_self, obj) -> bool:
    return obj.type == "ARMATURE"


class LDP_PG_force_row(bpy.types.PropertyGroup):
    """One 60 Hz row of a generalized push."""

    value: FloatVectorProperty(
        name="Row",
        size=4,
        description="Generalized force [F_x N, F_y N, tau_theta N·m, tau_phi N·m] of one step.",
    )


class LDP_PG_push(bpy.types.PropertyGroup):
    """A push on one character."""

    target: PointerProperty(
        name="Character",
        type=bpy.types.Object,
        poll=_is_armature,
        description="The character (armature) that is pushed.",
    )
    start_frame: IntProperty(
        name="Start",
        default=10,
        description="The Blender frame at which the push starts.",
    )
    duration_frames: IntProperty(
        name="Duration",
        default=12,
        min=1,
        description="How many Blender frames the push lasts.",
    )
    kind: EnumProperty(
        name="Kind",
        items=PUSH_KINDS,
        default="PRESET",
        description="How the push is given: a preset strength, a force vector or generalized rows.",
    )
    preset: EnumProperty(
        name="Strength",
        items=PRESETS,
        default="medium",
        description="The preset strength of the push.",
    )
    direction_deg: FloatProperty(
        name="Direction",
        default=0.0,
        description="World azimuth the push points to, in degrees (0 = +x, 90 = +y).",
    )
    force_N: FloatVectorProperty(
        name="Force",
        size=3,
        default=(350.0, 0.0, 0.0),
        subtype="XYZ",
        description="The force vector in newtons, in world axes.",
    )
    height_m: FloatProperty(
        name="Height",
        default=1.3,
        min=0.0,
        soft_max=2.2,
        subtype="DISTANCE",
        description="Height above the floor at which the push meets the body, in metres.",
    )
    rows: CollectionProperty(
        type=LDP_PG_force_row,
        description="Generalized force rows per 60 Hz step (scene files only).",
    )
    fps: FloatProperty(
        name="Frame Rate",
        default=0.0,
        min=0.0,
        description="The scene's frame rate when the push was set (0 = unknown); a bake at "
        "another rate is refused until the push is retimed.",
    )


class LDP_PG_bone_entry(bpy.types.PropertyGroup):
    """One entry of a bone map: the LDP joint (its name) and the rig's bone that plays it."""

    bone: StringProperty(
        name="Bone", description="The rig's bone whose head sits at this LDP joint."
    )


class LDP_PG_saved_bone(bpy.types.PropertyGroup):
    """The values of one pose bone before a bake (its name is the bone's)."""

    rotation_mode: StringProperty(description="The bone's rotation mode before the bake.")
    location: FloatVectorProperty(size=3, description="The bone's location before the bake.")
    rotation_quaternion: FloatVectorProperty(
        size=4, description="The bone's quaternion rotation before the bake."
    )
    rotation_euler: FloatVectorProperty(
        size=3, description="The bone's Euler rotation before the bake."
    )
    rotation_axis_angle: FloatVectorProperty(
        size=4, description="The bone's axis-angle rotation before the bake."
    )
    scale: FloatVectorProperty(size=3, description="The bone's scale before the bake.")


class LDP_PG_saved_switch(bpy.types.PropertyGroup):
    """A custom property of a pose bone (its name is the bone's) set by the bake, e.g. a
    Rigify IK/FK switch, and its value before the bake."""

    prop: StringProperty(description="The custom property's name.")
    value: FloatProperty(description="The property's value before the bake.")


class LDP_PG_object(bpy.types.PropertyGroup):
    """Per-object LDP settings: character flag, mass, and what a bake replaced."""

    is_character: BoolProperty(
        name="LDP Character",
        default=False,
        description="Include this armature (any humanoid rig with a bone map) in LDP bakes.",
    )
    mass_kg: FloatProperty(
        name="Mass",
        default=0.0,
        min=0.0,
        soft_max=150.0,
        unit="MASS",
        description="Body mass of the character in kilograms; 0 = from its height "
        "(22 kg/m² × stature², stature = 1.08 × the head joint's height).",
    )
    bone_map: CollectionProperty(
        type=LDP_PG_bone_entry,
        description="LDP joint → bone of this rig; empty = detected from the bone names.",
    )
    bone_map_name: StringProperty(
        name="Bone Map", description="Name of the bone map (a preset's or 'custom')."
    )
    active_bone_index: IntProperty(
        default=0, min=0, description="The bone map entry selected in the list."
    )
    baked: BoolProperty(
        default=False, description="Whether the current action was written by an LDP bake."
    )
    baked_action: PointerProperty(
        type=bpy.types.Action, description="The action written by the last LDP bake."
    )
    previous_action: PointerProperty(
        type=bpy.types.Action, description="The action the character had before the bake."
    )
    previous_slot: StringProperty(
        description="Identifier of the action slot the character used before the bake."
    )
    had_animation_data: BoolProperty(
        description="Whether the character had animation data before the bake."
    )
    saved_bones: CollectionProperty(
        type=LDP_PG_saved_bone, description="Pose bone values before the bake."
    )
    back_action: PointerProperty(
        type=bpy.types.Action,
        description="The root offset the bake added after the reaction (Blend Back).",
    )
    back_frame: IntProperty(
        default=0, description="Frame at which the last bake blends back (0: it does not)."
    )
    saved_switches: CollectionProperty(
        type=LDP_PG_saved_switch, description="Switch properties set by the bake, as before."
    )


class LDP_PG_scene(bpy.types.PropertyGroup):
    """Per-scene LDP settings: the pushes and the floor."""

    pushes: CollectionProperty(type=LDP_PG_push, description="The pushes of this scene.")
    active_push_index: IntProperty(
        name="Active Push", default=0, min=0, description="The push selected in the list."
    )
    use_friction: BoolProperty(
        name="Custom Friction",
        default=False,
        description="Override the floor friction of the model (slippery or sticky floor).",
    )
    friction: FloatProperty(
        name="Friction",
        default=100.0,
        min=LIMITS.min_friction,
        max=LIMITS.max_friction,
        description=f"Floor friction coefficient in N·s/m when Custom Friction is on "
        f"({LIMITS.min_friction:g}–{LIMITS.max_friction:g}, the range the physics is bounded "
        "in).",
    )
    seed: IntProperty(
        name="Seed",
        default=0,
        min=0,
        description=(
            "0: the model's own motion; any other value: a sampled variation of the bodies "
            "(arms and trunk; the same seed gives the same bake)"
        ),
    )
    blend_in_frames: IntProperty(
        name="Blend In",
        default=4,
        min=0,
        soft_max=30,
        description="Frames over which the reaction blends in from a character's own "
        "animation at the bake's first frame.",
    )
    blend_back_frames: IntProperty(
        name="Blend Back",
        default=0,
        min=0,
        soft_max=60,
        description="0: the reaction holds to the end. N: once a character is at rest, its "
        "own animation takes over again over N frames, moved to where the reaction left it "
        "(position and heading on the floor).",
    )
    show_arrows: BoolProperty(
        name="Show Arrows",
        default=True,
        description="Draw an arrow in the viewport at each push that is active now.",
    )


classes = (
    LDP_PG_force_row,
    LDP_PG_push,
    LDP_PG_bone_entry,
    LDP_PG_saved_bone,
    LDP_PG_saved_switch,
    LDP_PG_object,
    LDP_PG_scene,
)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register()
    bpy.types.Scene.ldp = PointerProperty(type=LDP_PG_scene, description="LDP push settings.")
    bpy.types.Object.ldp = PointerProperty(type=LDP_PG_object, description="LDP character.")


def unregister() -> None:
    del bpy.types.Object.ldp
    del bpy.types.Scene.ldp
    _unregister()
