"""MkDocs hooks: the reference pages are generated from the code at build time, so that they
cannot drift from it, and the changelog comes from CHANGELOG.md.

A page marks where generated text goes with ``<!-- generated: NAME -->``.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The API pages read the modules as installed (reports/ as statetime.reports: pyproject.toml's
# package-dir), laid out by the same function as the layering gate's, when this file is loaded:
# before mkdocstrings collects anything (mkdocs.yml: paths: [out/api-layout]).
API_LAYOUT = ROOT / "out" / "api-layout"


def _lay_out_api() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("lint_imports", ROOT / "scripts" / "lint_imports.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.lay_out(ROOT, API_LAYOUT)


_lay_out_api()


def _cell(value) -> str:
    text = "" if value is None else str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def toml_value(value) -> str:
    """A default as a scenario file writes it (a TOML inline value: ``[0.0, 0.0]``, ``"cg"``, ``true``)."""
    import json

    return json.dumps(value)


def scenario_keys() -> str:
    from statetime.scenario.schema import key_reference

    rows = ["| key | type | default | unit | rules | meaning |", "|---|---|---|---|---|---|"]
    for row in key_reference():
        default = row["default"]
        shown = "required" if default == "required" else ("-" if default is None else f"`{toml_value(default)}`")
        rows.append(f"| `{row['key']}` | {_cell(row['type'])} | {shown} | {_cell(row['unit'])} | "
                    f"{_cell(row['rules'])} | {_cell(row['meaning'])} |")  # fmt: skip
    return "\n".join(rows)


def scenario_toml() -> str:
    from statetime.scenario.schema import toml_reference

    return f"```toml\n{toml_reference()}```"


def command_line() -> str:
    from statetime.reports.cli import build_parser

    parser = build_parser()
    out = ["```text", parser.format_help().rstrip(), "```"]
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, sub in subparsers.choices.items():
        out += ["", f"## statetime {name}", "", "```text", sub.format_help().rstrip(), "```"]
    return "\n".join(out)


def solver_options() -> str:
    from statetime.solvers import option_table, solver_class, solver_names

    out = []
    for name in solver_names():
        cls = solver_class(name)
        head = "| option | overrides | type | default | unit | meaning |"
        out += ["", f"### {name} ({cls.label}, {cls.role})", "", head, "|---|---|---|---|---|---|"]
        out += [f"| `{r['option']}` | `{r['key']}` | {_cell(r['type'])} | `{r['default']!r}` | {_cell(r['unit'])} | "
                f"{_cell(r['meaning'])} |" for r in option_table(cls)]  # fmt: skip
    return "\n".join(out)


def changelog() -> str:
    return (ROOT / "CHANGELOG.md").read_text().split("\n", 1)[1].strip()


GENERATORS = {
    "scenario-keys": scenario_keys, "scenario-toml": scenario_toml, "command-line": command_line,
    "solver-options": solver_options, "changelog": changelog,
}  # fmt: skip


# The generated blocks that are also committed, so that the page reads whole in the repository too
# (between its two markers; ``scripts/generate_docs.py`` rewrites them, tests/test_docs.py checks them):
# the ones that depend on the code alone, not on the terminal's width or the plugins installed.
COMMITTED = {"scenario-toml": "scenarios.md", "scenario-keys": "reference/scenario-keys.md"}
BLOCK = re.compile(r"<!-- generated: ([a-z-]+) -->(?:\n.*?\n<!-- end generated: \1 -->)?", re.S)


def block(name: str) -> str:
    """Generator ``name``'s text between its markers, as a page holds it."""
    return f"<!-- generated: {name} -->\n\n{GENERATORS[name]().strip()}\n\n<!-- end generated: {name} -->"


def refreshed(markdown: str) -> str:
    """``markdown`` with every generated block (a bare marker, or a marked block) generated anew."""
    return BLOCK.sub(lambda m: block(m.group(1)), markdown)


def on_page_markdown(markdown, page, config, files):
    return refreshed(markdown)
