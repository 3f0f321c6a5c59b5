"""Extensions from other installed distributions: their entry points, one reader for every
registry that takes them (solvers: ``statetime.solvers``, aerodynamic laws:
``statetime.aero_models``)."""

from __future__ import annotations

import warnings
from importlib import import_module, metadata


def entry_points(group: str, builtin) -> dict[str, str]:
    """The entry points of installed distributions in ``group``: name -> "module:attribute". A
    name that a built-in already has is skipped with a warning: plugins add, they do not replace."""
    found = {}
    for entry in metadata.entry_points(group=group):
        if entry.name in builtin:
            warnings.warn(f"{group}: the plugin {entry.value!r} is named {entry.name!r} like a built-in; skipped",
                          stacklevel=2)  # fmt: skip
            continue
        found[entry.name] = entry.value
    return found


def load(target: str):
    """The object that "module:attribute" names (imported on first use)."""
    module, _, attribute = target.partition(":")
    return getattr(import_module(module), attribute)
