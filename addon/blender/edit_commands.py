"""CLI commands that edit motion. Filled in by the edits (resample, freeze, splice)."""
COMMANDS = {}


def add_parsers(sub, add_input, add_pick):
    return None
