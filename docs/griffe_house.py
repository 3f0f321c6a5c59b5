"""A griffe extension for the API pages: the house's docstrings in one rendered style.

The code's docstrings are numpydoc with two habits of their own that mkdocstrings' numpy parser
does not read: Sphinx roles (``:func:`statetime.solve```) and double-backtick literals, which it
prints as they are, and one-line entries ``name : type - description`` (a unit or a meaning after
the dash), whose description it puts in the type column. Before parsing, this rewrites roles and
literals as Markdown code (a role whose target is rendered on the API page as a cross-reference
to it) and splits a one-line entry into numpydoc's type line and indented description (an entry
``name : description``, whose first word is no type's, into the name and its description).
"""

from __future__ import annotations

import re
from pathlib import Path

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|obj|exc|const):`~?\.?([^`]+)`")
LITERAL = re.compile(r"``([^`]+?)``")
SECTIONS = {"Parameters", "Returns", "Attributes", "Yields", "Raises", "Other Parameters", "Receives", "Warns"}
ENTRY = re.compile(r"^(?P<name>[\w*][\w, *]*?) : (?P<type>[^\n]+?) - (?P<description>.+)$")
PLAIN = re.compile(r"^(?P<name>[\w*][\w, *]*?) : (?P<rest>.+)$")
# the first words of a type; any other lowercase first word begins a description ("throw : raise ...")
TYPE_WORDS = {"ndarray", "array", "array_like", "float", "int", "str", "bool", "dict", "list", "tuple", "set",
              "callable", "sequence", "iterable", "optional", "none", "object", "path", "bytes", "type"}  # fmt: skip
API_PAGE = Path(__file__).parent / "reference" / "api.md"


def documented() -> set[str]:
    """The identifiers the API page renders (its ``::: name`` lines): the targets a role may link to."""
    return {line[4:].strip() for line in API_PAGE.read_text(encoding="utf-8").splitlines() if line.startswith("::: ")}


def rewrite(text: str, targets: set[str]) -> str:
    """``text`` (a cleaned docstring) with roles, literals and one-line entries rewritten."""

    def role(match: re.Match) -> str:
        target = match.group(1)
        return f"[`{target}`][{target}]" if target in targets else f"`{target}`"

    text = LITERAL.sub(lambda m: f"`{m.group(1)}`", ROLE.sub(role, text))
    lines, out, section = text.splitlines(), [], None
    for i, line in enumerate(lines):
        underline = i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}
        if underline:
            section = line.strip() if line.strip() in SECTIONS else None
        top = section and line and not line.startswith(" ")
        entry, plain = (ENTRY.match(line), PLAIN.match(line)) if top else (None, None)
        first = plain["rest"].split()[0].rstrip(",:;") if plain else ""
        if entry:
            out += [f"{entry['name']} : {entry['type']}", f"    {entry['description']}"]
        elif plain and first[:1].islower() and first.lower() not in TYPE_WORDS:  # "name : description"
            out += [plain["name"], f"    {plain['rest']}"]
        else:
            out.append(line)
    return "\n".join(out)


class HouseDocstrings(griffe.Extension):
    """Rewrite every docstring before mkdocstrings parses it (see the module docstring)."""

    def __init__(self) -> None:
        self.targets = documented()

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value, self.targets)
