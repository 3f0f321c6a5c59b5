"""MkDocs hooks: the reference pages are generated from the code at build time, so that they
cannot drift from it, and the findings and the changelog come from README.md and CHANGELOG.md.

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


def scenario_keys() -> str:
    from statetime.scenario.schema import key_reference

    rows = ["| key | type | default | unit | rules | meaning |", "|---|---|---|---|---|---|"]
    for row in key_reference():
        default = row["default"]
        shown = "required" if default == "required" else ("-" if default is None else f"`{default!r}`")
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


def site_links(markdown: str) -> str:
    """README-relative links rewritten for the site: ``docs/X`` is the site's own ``X``; a link to
    another file of the repository has no page on the site, and is left for the strict build to
    refuse (a warning fails ``make docs``)."""
    return re.sub(r"\]\(docs/", "](", markdown)


def findings() -> str:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Findings so far", 1)[1].split("\n## ", 1)[0]
    return site_links(section).strip()


def changelog() -> str:
    return (ROOT / "CHANGELOG.md").read_text().split("\n", 1)[1].strip()


GENERATORS = {
    "scenario-keys": scenario_keys, "scenario-toml": scenario_toml, "command-line": command_line,
    "solver-options": solver_options, "findings": findings, "changelog": changelog,
}  # fmt: skip


def on_page_markdown(markdown, page, config, files):
    return re.sub(r"<!-- generated: ([a-z-]+) -->", lambda m: GENERATORS[m.group(1)](), markdown)
