"""Motion Toolkit: skeleton-level motion editing for Blender armatures.

``addon.core`` is pure numpy; ``addon.blender`` is the bpy adapter; ``addon.ui``
holds operators and panels; ``addon.cli`` is the command line (also registered as
``blender --command motion`` where Blender has CLI commands). bpy is imported only
inside register()/unregister(), so ``import addon.core`` works without Blender.
"""
from __future__ import annotations

from typing import Any

_registered: list[Any] = []   # the ui module and CLI command handles, in registration order


def register() -> None:
    import bpy
    from . import ui
    ui.register()
    _registered.append(ui)
    if hasattr(bpy.utils, "register_cli_command"):
        from .cli import blender_command
        _registered.append(bpy.utils.register_cli_command("motion", blender_command))


def unregister() -> None:
    import bpy
    while _registered:
        item = _registered.pop()
        if hasattr(item, "unregister"):
            item.unregister()
        else:
            bpy.utils.unregister_cli_command(item)
