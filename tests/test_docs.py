"""The docs gate (make docs: scripts/docs.sh) fails on any warning, and passes on the site as it is."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest
from conftest import ROOT, chromium, dump_dom


def site_copy(tmp_path):
    """The site's sources copied (to be broken) and the code they read linked, under ``tmp_path``."""
    for name in ("docs", "mkdocs.yml", "README.md", "CHANGELOG.md"):
        source = ROOT / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, tmp_path / name)
    for name in ("pyproject.toml", "scripts", "statetime", "reports", "reference", "scenarios", "tests"):
        (tmp_path / name).symlink_to(ROOT / name)  # the API pages, the layout and the snippets read these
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


def load_hooks():
    import importlib.util

    spec = importlib.util.spec_from_file_location("hooks", ROOT / "docs" / "hooks.py")
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    return hooks


def test_the_committed_generated_blocks_are_what_the_code_generates():
    hooks = load_hooks()
    for name, page in hooks.COMMITTED.items():
        text = (ROOT / "docs" / page).read_text()
        assert hooks.block(name) in text, f"docs/{page}: run scripts/generate_docs.py"
    keys = (ROOT / "docs" / "reference" / "scenario-keys.md").read_text()
    assert "| `initial.position` | array of 3 float | `[0.0, 0.0, 0.0]` |" in keys  # TOML, not a Python tuple
    assert "(0.0, 0.0, 0.0)" not in keys
    assert "[statetime]" in (ROOT / "docs" / "scenarios.md").read_text()  # the keys, not only a marker


def test_the_front_page_is_a_front_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150  # 502 lines before: the manual moved into docs/
    assert "## Installation" in readme and "make suite" in readme and "make test" in readme
    for page in re.findall(r"\]\((docs/[^)#]+)\)", readme):
        assert (ROOT / page).is_file(), page
    assert "REGISTRY" not in readme
    findings = (ROOT / "docs" / "findings.md").read_text()
    assert "commands above" not in findings and "](docs/" not in findings and "](formulation.md" in findings


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    """The site as it is, built by the docs gate into a copy (shared by the tests that only read it)."""
    root = site_copy(tmp_path_factory.mktemp("site"))
    assert gate(root).returncode == 0
    return root / "site"


@pytest.mark.browser
@pytest.mark.skipif(chromium() is None and not os.environ.get("CI"), reason="no browser installed")
def test_the_site_works_opened_from_the_file_system(built_site, tmp_path):
    browser = chromium()
    assert browser, "CI must run the browser test: scripts/setup.sh --browser installs Debian's chromium"
    site = built_site
    index = (site / "index.html").read_text()
    links = {h for h in re.findall(r'href="([^"#:?]+)"', index) if not h.startswith(("http", "/"))}
    pages = {h for h in links if h.endswith(".html")}
    assert {"getting-started.html", "reference/api.html", "reference/plugins.html"} <= pages
    for href in links:  # a link to a folder opened a directory listing from file:// (directory URLs)
        assert (site / href).is_file(), href
    api = dump_dom(browser, (site / "reference" / "api.html").as_uri(), tmp_path / "p")
    assert 'id="statetime.solve"' in api and "Python API" in api
    found = dump_dom(browser, (site / "index.html").as_uri() + "?q=trajectory", tmp_path / "p")
    count = re.search(r'md-search-result__meta">(\d+) matching document', found)
    assert count and int(count.group(1)) > 0, "search found nothing from the file system"
    assert "unpkg.com" not in index and "fonts.googleapis" not in index  # nothing from the network


def test_the_api_pages_render_the_house_docstrings(built_site):
    import importlib.util

    spec = importlib.util.spec_from_file_location("griffe_house", ROOT / "docs" / "griffe_house.py")
    house = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(house)
    text = (
        "Do it with :func:`statetime.solve` and ``t_eval``.\n\nParameters\n----------\n"
        "t : ndarray, shape (n,) - s; a pulse time twice.\nthrow : raise instead.\nx : float\n    m.\n"
    )
    assert house.rewrite(text, {"statetime.solve"}).splitlines() == [
        "Do it with [`statetime.solve`][statetime.solve] and `t_eval`.", "", "Parameters", "----------",
        "t : ndarray, shape (n,)", "    s; a pulse time twice.", "throw", "    raise instead.", "x : float", "    m.",
    ]  # fmt: skip
    api = (built_site / "reference" / "api.html").read_text()
    assert ":func:" not in api and ":class:" not in api and "``" not in api  # printed literally before
    assert 'id="statetime.reports.compare.metrics.error_statistics"' in api  # the getting-started page's names
    assert 'id="statetime.solvers.States"' in (built_site / "reference" / "plugins.html").read_text()
    for member in ("ok", "nfev", "njev", "nlu", "body_rate"):  # ok was empty, the counts missing
        anchor = f'id="statetime.results.trajectory.Trajectory.{member}"'
        assert anchor in api, member
        after = api.split(anchor, 1)[1][:3000]
        assert "<p>" in after.split('class="doc doc-object doc-attribute"')[0], member  # with its docstring


# Measures the key table where the reader sees it: injected into a copy of the built page, it writes
# what it found into the body's attributes, which --dump-dom prints.
MEASURE = """<script>addEventListener("load", () => {
  const table = document.querySelector(".md-typeset table");
  const box = table.closest(".md-typeset__scrollwrap") || table.parentElement;
  const keys = [...table.querySelectorAll("tbody td:first-child code")];
  const broken = keys.filter((code) => code.getClientRects().length > 1).map((code) => code.textContent);
  document.body.dataset.tableWidth = table.scrollWidth;
  document.body.dataset.boxWidth = box.clientWidth;
  document.body.dataset.brokenKeys = broken.join(" ") || "none";
});</script>"""
IMAGE_WIDTHS = """<script>addEventListener("load", () => {
  const images = [...document.querySelectorAll(".md-content img")];
  const scales = images.map((img) => img.getBoundingClientRect().width / img.naturalWidth);
  document.body.dataset.images = images.length;
  document.body.dataset.smallest = Math.min(...scales);
});</script>"""


def measured(browser, page, script: str, profile) -> dict:
    """What ``script`` found on a copy of the built ``page`` at 1280 x 900: its body's data attributes."""
    probe = page.with_name(page.stem + "-measured.html")
    probe.write_text(page.read_text().replace("</body>", script + "</body>"))
    body = re.search(r"<body[^>]*>", dump_dom(browser, probe.as_uri(), profile, window="1280,900")).group(0)
    return dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body))


@pytest.mark.browser
@pytest.mark.skipif(chromium() is None and not os.environ.get("CI"), reason="no browser installed")
def test_the_key_table_reads_whole_at_1280_px(built_site, tmp_path):
    browser = chromium()
    assert browser, "CI must run the browser test: scripts/setup.sh --browser installs Debian's chromium"
    found = measured(browser, built_site / "reference" / "scenario-keys.html", MEASURE, tmp_path / "p")
    assert found.get("broken-keys") == "none", found  # a key broken mid-word
    assert int(found["table-width"]) <= int(found["box-width"]), found  # the meaning column cut off
    found = measured(browser, built_site / "findings.html", IMAGE_WIDTHS, tmp_path / "p")
    # drawn at most 1.4x smaller than their pixels (110 dpi, 8-9 pt labels): readable; two-panel work-precision
    # figures 1540 px wide in a 700 px column were drawn at 0.45
    assert int(found["images"]) >= 5 and float(found["smallest"]) >= 0.7, found


def test_the_docs_figures_redraw_from_their_measured_tables(tmp_path):
    """scripts/docs_figures.py draws each figure of docs/figures from its CSV in docs/bench with the bench's
    own figure functions: every table is there, every function reads its columns (the gyrostat's panels
    its fields'), and every figure the script names is in docs/figures."""
    import sys

    import pandas as pd

    sys.path.insert(0, str(ROOT / "scripts"))
    import docs_figures

    for figure, (table, draw) in docs_figures.FIGURES.items():
        assert (ROOT / "docs" / "figures" / figure).exists(), figure
        draw(pd.read_csv(ROOT / "docs" / "bench" / table), tmp_path / figure)
        assert (tmp_path / figure).stat().st_size > 10_000, figure
    assert "gyrostat-600s-work-precision.png" in docs_figures.FIGURES
