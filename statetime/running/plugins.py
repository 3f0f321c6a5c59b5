"""Extensions from other installed distributions: their entry points, one reader for every
registry that takes them (solvers: ``statetime.solvers``, aerodynamic laws:
``statetime.aero_models``).

A plugin is isolated: one whose name is not a valid name (it names output folders: letters,
digits, '.', '_', '-', starting with a letter or digit), that is named like a built-in
(without the opt-in ``STATETIME_PLUGIN_OVERRIDE=name,...``), whose import fails or whose
object breaks its registry's contract is skipped with one warning line on stderr, naming its
distribution, its entry point and the error; every command that does not use it works as if
it were not installed, and a command that asks for it by name fails with that line.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
from dataclasses import dataclass
from importlib import import_module, metadata

from statetime.errors import UsageError

NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")  # the scenario names' rule: a plugin's name is a folder
OVERRIDE = "STATETIME_PLUGIN_OVERRIDE"  # comma-separated built-in names a plugin may replace


class PluginError(UsageError):
    """A plugin that cannot be used; the message names its distribution and entry point."""


@dataclass(frozen=True)
class Plugin:
    """One entry point of an installed distribution: ``name = module:attribute``."""

    group: str
    name: str
    target: str
    distribution: str
    version: str

    def describe(self) -> str:
        return f"plugin {self.name!r} ({self.distribution} {self.version}, entry point {self.group}: {self.target})"

    def load(self):
        """The object the entry point names, or PluginError saying why it cannot be imported."""
        try:
            return load(self.target)
        except Exception as exc:  # an import that fails in any way is the plugin's fault, not the command's
            raise PluginError(f"{self.describe()}: cannot be loaded ({type(exc).__name__}: {exc})") from None

    def code_hash(self) -> str | None:
        """SHA-256 of the source file of the entry point's module (None if it has none)."""
        try:
            module = import_module(self.target.partition(":")[0])
            with open(module.__file__, "rb") as handle:
                return hashlib.sha256(handle.read()).hexdigest()
        except Exception:  # a plugin that cannot be loaded has been skipped with its warning
            return None


_SAID: set[str] = set()


def warn(message: str) -> None:
    """One line on stderr, once per process (every registry is read by several commands)."""
    if message not in _SAID:
        _SAID.add(message)
        print(f"statetime: warning: {message}", file=sys.stderr, flush=True)


def overrides() -> set[str]:
    return {n.strip() for n in os.environ.get(OVERRIDE, "").split(",") if n.strip()}


@functools.cache
def plugins(group: str, builtin: tuple[str, ...]) -> dict[str, Plugin]:
    """The entry points of installed distributions in ``group`` whose names may be used: name ->
    Plugin. A name that is not a valid folder name, or that a built-in already has (unless
    ``STATETIME_PLUGIN_OVERRIDE`` names it), is skipped with a warning."""
    found: dict[str, Plugin] = {}
    for entry in metadata.entry_points(group=group):
        dist = getattr(entry, "dist", None)
        plugin = Plugin(group, entry.name, entry.value, dist.name if dist else "?", dist.version if dist else "?")
        if not NAME.fullmatch(entry.name):
            warn(f"{plugin.describe()}: its name must be 1-64 letters, digits, '.', '_' or '-', starting with a "
                 "letter or digit (it names output folders); skipped")  # fmt: skip
            continue
        if entry.name in builtin and entry.name not in overrides():
            warn(f"{plugin.describe()}: named like the built-in {entry.name!r}; skipped (set {OVERRIDE}="
                 f"{entry.name} to let it replace the built-in)")  # fmt: skip
            continue
        if entry.name in found:
            warn(f"{plugin.describe()}: {found[entry.name].describe()} has that name too; skipped")
            continue
        found[entry.name] = plugin
    return found


def load(target: str):
    """The object that "module:attribute" names (imported on first use)."""
    module, _, attribute = target.partition(":")
    return getattr(import_module(module), attribute)
