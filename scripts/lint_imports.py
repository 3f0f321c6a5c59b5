"""The layering gate (make test): import-linter's contracts (pyproject.toml, [tool.importlinter])
checked on the installed names.

The repository keeps the design's top-level folders (reference/, reports/, scenarios/ beside
statetime/), and the wheel maps them into one namespace ([tool.setuptools.package-dir]:
reports/ installs as statetime.reports). import-linter's graph (grimp) finds a package's modules
by walking its folder, so run on the source tree it sees statetime/ alone and none of the
imports into statetime.reports or statetime.reference. This script lays the modules out as
installed, from the mapping in pyproject.toml (the one statement of it), and runs lint-imports
on that layout.

    python scripts/lint_imports.py [--source ROOT] [--layout DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def source_folders(root: Path) -> dict[str, Path]:
    """Each installed package -> the source folder it is built from (pyproject.toml)."""
    setuptools = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = setuptools.get("package-dir", {})
    folders = {}
    for package in setuptools["packages"]:
        # a package's folder: its own mapping, else its nearest mapped parent's folder and the rest
        parts = package.split(".")
        for cut in range(len(parts), 0, -1):
            head = ".".join(parts[:cut])
            if head in mapping:
                folders[package] = root / mapping[head] / Path(*parts[cut:])
                break
        else:
            folders[package] = root / Path(*parts)
    return folders


def lay_out(root: Path, layout: Path) -> None:
    """Copy every package's modules of the source tree ``root`` to ``layout`` as installed."""
    shutil.rmtree(layout, ignore_errors=True)
    for package, folder in source_folders(root).items():
        target = layout / Path(*package.split("."))
        target.mkdir(parents=True, exist_ok=True)
        for module in folder.glob("*.py"):
            shutil.copy2(module, target / module.name)


def lint(root: Path = ROOT, layout: Path | None = None) -> subprocess.CompletedProcess:
    """Run lint-imports with the contracts of ``root``'s pyproject.toml on its installed layout."""
    with tempfile.TemporaryDirectory() as scratch:
        layout = layout or Path(scratch) / "layout"
        lay_out(root, layout)
        env = {**os.environ, "PYTHONPATH": str(layout)}  # found before the editable install's finder
        command = [str(Path(sys.executable).with_name("lint-imports")), str(root / "pyproject.toml"), "--no-cache",
                   "--no-logo"]  # fmt: skip
        return subprocess.run(command, cwd=layout, env=env, capture_output=True, text=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", type=Path, default=ROOT, help="the source tree (default: this checkout)")
    parser.add_argument("--layout", type=Path, help="where to lay the modules out (default: a temporary folder)")
    args = parser.parse_args(argv)
    result = lint(args.source.resolve(), args.layout)
    print(result.stdout, end="")
    print(result.stderr, end="", file=sys.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
