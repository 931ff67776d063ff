"""Operators, menus, and the sidebar panels (3D Viewport > Sidebar > Motion) with their settings."""
from __future__ import annotations

from . import operators, panels, settings, sources

_modules = (settings, sources, operators, panels)


def register() -> None:
    for m in _modules:
        m.register()


def unregister() -> None:
    for m in reversed(_modules):
        m.unregister()
