"""Errors the user can fix. Messages are one line and name the object at fault."""


class InputError(ValueError):
    """Bad input (wrong object, missing bone, bad option): shown as a report or ``error:`` line."""
