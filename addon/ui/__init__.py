"""Operators, sidebar panels (3D Viewport > Sidebar > Motion) and menus."""
from . import operators, panels, settings

_modules = (settings, operators, panels)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
