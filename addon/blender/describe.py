"""Summaries of what a file holds (armatures, actions, scene), for ``info``."""
from __future__ import annotations

from collections import Counter

import bpy

from . import compat, files
from .armature import origin
from .channels import bone_name_from_path


def describe_file(path: str) -> dict:
    """The open file's scene, armatures and actions as plain data."""
    scene = bpy.context.scene
    return {
        "file": path,
        "scene": {"name": scene.name, "fps": scene.render.fps, "fps_base": scene.render.fps_base,
                  "effective_fps": scene.render.fps / scene.render.fps_base,
                  "frame_start": scene.frame_start, "frame_end": scene.frame_end},
        "armatures": [describe_armature(ob) for ob in files.armatures()],
        "actions": [describe_action(a) for a in bpy.data.actions],
    }


def describe_armature(ob: bpy.types.Object) -> dict:
    """An armature object's bones, action, slot and rotation modes as plain data."""
    ad = ob.animation_data
    return {
        "name": ob.name_full,       # "Hero [lib.blend]" for a linked one: what --armature takes
        "origin": origin(ob),       # "linked from //lib.blend", "library override from ...", or None
        "bones": [b.name for b in ob.data.bones],
        "parents": [b.parent.name if b.parent else None for b in ob.data.bones],
        "action": ad.action.name_full if ad and ad.action else None,
        "slot": compat.slot_identifier(ob),
        "rotation_modes": dict(Counter(pb.rotation_mode for pb in ob.pose.bones)),
    }


def describe_action(action: bpy.types.Action) -> dict:
    """An action's frame range, F-curve, bone and key counts, channels, slots and users as plain data."""
    curves = compat.all_fcurves(action)
    bones, channels = set(), Counter()
    for fc in curves:
        bone, prop = bone_name_from_path(fc.data_path)
        if bone is not None:
            bones.add(bone)
            channels[prop] += 1
        else:
            channels["object " + fc.data_path] += 1
    lo, hi = action.frame_range
    return {"name": action.name_full, "origin": origin(action), "frame_range": [float(lo), float(hi)],
            "fcurves": len(curves), "bones": len(bones), "keys": sum(len(fc.keyframe_points) for fc in curves),
            "channels": dict(channels), "slots": compat.slot_names(action), "users": action.users,
            "fake_user": action.use_fake_user}
