"""The sidebar panel (3D viewport, tab "LDP") and the list of pushes."""

from __future__ import annotations

import bpy

from . import bake, runtime


class LDP_UL_pushes(bpy.types.UIList):
    """The scene's pushes: name, character, start frame."""

    def draw_item(self, _context, layout, _data, item, _icon, _active_data, _active_prop):
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False)
        row.label(text=item.target.name if item.target else "(no character)")
        row.label(text=f"@{item.start_frame}")


class LDP_UL_bone_map(bpy.types.UIList):
    """A rig's bone map: LDP joint → the rig's bone (searchable)."""

    def draw_item(self, _context, layout, data, item, _icon, _active_data, _active_prop):
        row = layout.row(align=True)
        row.label(text=item.name)
        armature = data.id_data.data if data.id_data.type == "ARMATURE" else None
        if armature is not None:
            row.prop_search(item, "bone", armature, "bones", text="")
        else:
            row.prop(item, "bone", text="")


def draw_bone_map(box, obj) -> None:
    """The active armature's bone map: name, the joint → bone list, and its operators."""
    settings = obj.ldp
    row = box.row()
    if len(settings.bone_map):
        row.label(text=f"Bone Map: {settings.bone_map_name or 'custom'}")
        box.template_list("LDP_UL_bone_map", "", settings, "bone_map", settings,
                          "active_bone_index", rows=4)  # fmt: skip
    else:
        row.label(text="Bone Map: detected from the bone names")
    row = box.row(align=True)
    row.operator("ldp.detect_bone_map", icon="VIEWZOOM")
    row.operator("ldp.clear_bone_map", icon="X", text="")
    row = box.row(align=True)
    row.operator("ldp.import_bone_map", icon="IMPORT", text="Import Map")
    row.operator("ldp.export_bone_map", icon="EXPORT", text="Export Map")


def draw_push(col, push) -> None:
    """The settings of one push."""
    col.prop(push, "target")
    row = col.row(align=True)
    row.prop(push, "start_frame")
    row.prop(push, "duration_frames")
    col.prop(push, "kind", expand=True)
    if push.kind == "PRESET":
        col.prop(push, "preset")
        col.prop(push, "direction_deg")
    elif push.kind == "VECTOR":
        col.prop(push, "force_N")
    else:
        col.label(text=f"{len(push.rows)} generalized rows (60 Hz)")
    col.prop(push, "height_m")


class LDP_PT_main(bpy.types.Panel):
    """Characters, pushes and the bake of LDP Push"""

    bl_idname = "LDP_PT_main"
    bl_label = "LDP Push"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "LDP"

    def draw(self, context):
        layout, scene = self.layout, context.scene
        settings = scene.ldp
        problem = runtime.problem(context)
        if problem:
            layout.label(text=problem, icon="ERROR")
        row = layout.row(align=True)
        row.operator("ldp.add_character", icon="ARMATURE_DATA")
        row.operator("ldp.import_bvh", icon="IMPORT")

        box = layout.box()
        box.label(text="Characters")
        for obj in bake.characters(scene):
            row = box.row()
            row.label(text=obj.name, icon="CHECKMARK" if obj.ldp.baked else "ARMATURE_DATA")
            row.prop(obj.ldp, "mass_kg", text="")
        active = context.active_object
        if active is not None and active.type == "ARMATURE":
            box.prop(active.ldp, "is_character")
            if active.ldp.is_character:
                box.label(text="Mass 0 = from the character's height")
                draw_bone_map(box, active)

        box = layout.box()
        box.label(text="Pushes")
        row = box.row()
        row.template_list("LDP_UL_pushes", "", settings, "pushes", settings, "active_push_index")
        col = row.column(align=True)
        col.operator("ldp.add_push", icon="ADD", text="")
        col.operator("ldp.remove_push", icon="REMOVE", text="")
        if 0 <= settings.active_push_index < len(settings.pushes):
            draw_push(box.column(), settings.pushes[settings.active_push_index])
        row = box.row(align=True)
        row.prop(settings, "show_arrows")
        row.operator("ldp.retime_pushes", icon="TIME")

        box = layout.box()
        box.label(text="Shot")
        row = box.row(align=True)
        row.prop(scene, "frame_start")
        row.prop(scene, "frame_end")
        row = box.row(align=True)
        row.prop(settings, "use_friction")
        sub = row.row()
        sub.enabled = settings.use_friction
        sub.prop(settings, "friction", text="")
        box.prop(settings, "seed")
        box.prop(settings, "blend_in_frames")
        box.prop(settings, "blend_back_frames")

        row = layout.row(align=True)
        row.enabled = problem is None
        row.operator("ldp.bake", icon="RENDER_ANIMATION")
        layout.operator("ldp.clear_bake", icon="TRASH")


classes = (LDP_UL_pushes, LDP_UL_bone_map, LDP_PT_main)
register, unregister = bpy.utils.register_classes_factory(classes)
