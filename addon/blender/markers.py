"""Timeline markers an edit places in the scene (the transition's "Cut" and "Blend end").

The scene records the markers the add-on placed (``MARKERS_KEY``: name and frame of each).
A later run replaces those that still have their recorded name and frame; a marker the user
placed, moved or renamed is the user's and is never deleted. The record is scene data, so
undo restores it with the markers themselves.
"""
from __future__ import annotations

import json
from collections.abc import Sequence

import bpy

MARKERS_KEY = "motion_toolkit_markers"     # scene custom property: JSON [[name, frame], ...] placed by the add-on


def place(scene: bpy.types.Scene, marks: Sequence[tuple[str, int]]) -> list[bpy.types.TimelineMarker]:
    """Put ``marks`` (name, frame) in the scene's timeline, replacing the add-on's earlier ones."""
    remove_placed(scene)
    made = [scene.timeline_markers.new(name, frame=int(frame)) for name, frame in marks]
    for m in made:
        m.select = False
    scene[MARKERS_KEY] = json.dumps([[m.name, int(m.frame)] for m in made])     # ID arrays hold no strings
    return made


def remove_placed(scene: bpy.types.Scene) -> int:
    """Remove the markers the add-on placed that are as it left them; how many."""
    try:
        record = [(str(name), int(frame)) for name, frame in json.loads(str(scene.get(MARKERS_KEY, "[]")))]
    except (ValueError, TypeError):     # a record someone edited: it no longer says what was placed
        record = []
    removed = 0
    for name, frame in record:
        m = next((m for m in scene.timeline_markers if m.name == name and m.frame == frame), None)
        if m is not None:
            scene.timeline_markers.remove(m)
            removed += 1
    if MARKERS_KEY in scene:
        del scene[MARKERS_KEY]
    return removed
