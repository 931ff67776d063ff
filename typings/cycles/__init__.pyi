# Blender's bpy module has no type information: its attributes are Any to the type checker.
from typing import Any

def __getattr__(name: str) -> Any: ...
