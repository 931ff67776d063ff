"""Motion Toolkit extension entry point: everything lives in the ``addon`` package."""
from .addon import register, unregister  # noqa: F401
