"""Rewrite the generated blocks that the documentation commits (docs/hooks.py: COMMITTED), so that
docs/scenarios.md and docs/reference/scenario-keys.md read whole in the repository as on the site.
tests/test_docs.py fails while a committed block differs from what the code generates.

    .venv/bin/python scripts/generate_docs.py
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def hooks():
    spec = importlib.util.spec_from_file_location("hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> int:
    module = hooks()
    for page in sorted(set(module.COMMITTED.values())):
        path = ROOT / "docs" / page
        text = path.read_text()
        fresh = module.refreshed(text)
        if fresh != text:
            path.write_text(fresh)
            print(f"rewrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
