"""The docs gate (make docs: scripts/docs.sh) fails on any warning, and passes on the site as it is."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from conftest import ROOT


def site_copy(tmp_path):
    for name in ("docs", "mkdocs.yml", "README.md", "CHANGELOG.md"):
        source = ROOT / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, tmp_path / name)
    return tmp_path


def gate(root):
    return subprocess.run([str(ROOT / "scripts" / "docs.sh"), str(root / "mkdocs.yml"), str(root / "site")],
                          capture_output=True, text=True)  # fmt: skip


@pytest.mark.parametrize(
    ("page", "text", "said"),
    [
        ("index.md", "\n[a broken link](no-such-page.md)\n", "no-such-page.md"),
        ("architecture.md", "\n[a missing anchor](formulation.md#no-such-section)\n", "no-such-section"),
    ],
)
def test_a_warning_fails_the_docs_gate_and_the_site_as_it_is_passes(tmp_path, page, text, said):
    root = site_copy(tmp_path)
    clean = gate(root)
    assert clean.returncode == 0, clean.stderr
    with open(root / "docs" / page, "a") as f:
        f.write(text)
    broken = gate(root)
    assert broken.returncode == 1 and said in broken.stderr and "docs: the strict build" in broken.stderr


def test_the_findings_page_links_the_sites_own_pages():
    import importlib.util

    spec = importlib.util.spec_from_file_location("hooks", ROOT / "docs" / "hooks.py")
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    findings = hooks.findings()
    assert "](docs/" not in findings and "](formulation.md" in findings
