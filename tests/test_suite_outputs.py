"""What a suite writes: every output through the one atomic writer, never over a file that is not a
regular one of its own, a JUnit file checked before any solving and always well-formed XML, pages
that keep a scenario's text inert in Markdown as in HTML, and a full disk named in one line."""

from __future__ import annotations

import os
import resource
import signal
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import MINIMAL, SCENARIOS

from statetime.reports.compare.verdicts import junit_xml
from statetime.reports.runner.suite import run_suite

CASE = SCENARIOS / "torque-free-top.toml"


def cli(*args, cwd=None, preexec_fn=None):
    return subprocess.run([sys.executable, "-m", "statetime.reports.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600, preexec_fn=preexec_fn)  # fmt: skip


def special_files(tmp_path: Path) -> list[Path]:
    fifo = tmp_path / "a-fifo"
    os.mkfifo(fifo)
    found = [fifo, tmp_path]
    if os.geteuid() == 0:  # a character device of our own, never the system's /dev/null
        node = tmp_path / "a-null-device"
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        found.append(node)
    link = tmp_path / "a-link"
    link.symlink_to(CASE)
    return [*found, link]


def test_a_junit_path_that_is_not_a_regular_file_is_refused_before_any_work(tmp_path):
    for target in special_files(tmp_path):
        before = os.lstat(target)
        proc = cli("suite", CASE, "--solvers", "scipy", "--out", tmp_path / "s", "--junit", target)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert "--junit" in proc.stderr and "never replaces it" in proc.stderr
        after = os.lstat(target)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
        assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("where", ["no/such/dir/j.xml", "."])
def test_a_junit_path_that_cannot_be_written_is_refused_before_any_work(tmp_path, where):
    proc = cli("suite", CASE, "--solvers", "scipy", "--out", "s", "--junit", where, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "--junit" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "s").exists()


def test_a_junit_path_among_the_suites_own_files_is_refused(tmp_path):
    out = tmp_path / "s"
    assert run_suite([CASE], out=out, solvers=["statetime", "scipy"]) == 0
    case = out / "torque-free-top"
    for own in (case / "scipy" / "trajectory.csv", out / "verdicts.json", case / "j.xml"):
        saved = own.read_bytes() if own.exists() else None
        proc = cli("suite", CASE, "--solvers", "statetime", "scipy", "--out", out, "--junit", own)
        assert proc.returncode == 2 and "is inside the output folder" in proc.stderr, proc.stderr
        assert (own.read_bytes() if own.exists() else None) == saved
        again = cli("report", out, "--junit", own)
        assert again.returncode == 2 and "is inside the output folder" in again.stderr, again.stderr
    assert cli("report", out, "--junit", out / "junit.xml").returncode == 0  # NAME.xml at its top is fine
    ET.parse(out / "junit.xml")
    assert cli("report", out).returncode == 0  # the run files are whole


def test_a_run_message_with_control_characters_is_well_formed_xml():
    said = "a plugin said \x01 and \x1b[31mred\x1b[0m \x00 \ufffe"
    record = {"wall_s": 1.0, "scenarios": [{"name": "case\x02", "gates": [], "runs": {
        "plug": {"wall_time_s": 0.5, "status": "failed", "message": said}}}]}  # fmt: skip
    root = ET.fromstring(junit_xml(record).encode())
    (error,) = root.iter("error")
    assert error.text == "a plugin said \\x01 and \\x1b[31mred\\x1b[0m \\x00 \\ufffe"
    assert error.get("message") == error.text and root.find("testsuite").get("name") == "case\\x02"


HOSTILE = "<script>alert(1)</script> <img src=x onerror=alert(2)> [x](javascript:alert(3)) `tick`"


def test_a_scenarios_text_is_inert_in_the_markdown_page_as_in_the_html_page(tmp_path):
    hostile = tmp_path / "hostile.toml"
    hostile.write_text(f'description = "{HOSTILE}"\n' + MINIMAL)
    out = tmp_path / "s"
    assert run_suite([hostile], out=out, solvers=["statetime", "scipy"]) == 0
    (page,) = out.glob("*/report.md")
    markdown = page.read_text()
    for raw in ("<script", "<img", "](javascript:"):
        assert raw not in markdown and raw not in (out / "index.md").read_text()
    assert "&lt;script&gt;" in markdown


def _small_files():
    resource.setrlimit(resource.RLIMIT_FSIZE, (16 * 1024, 16 * 1024))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, as on a full disk


def test_a_full_disk_names_the_file_and_leaves_every_output_whole(tmp_path):
    out = tmp_path / "s"
    assert run_suite([CASE], out=out, solvers=["statetime", "scipy"]) == 0
    outputs = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and not p.name.startswith(".")}
    proc = cli("report", out, preexec_fn=_small_files)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    named = Path(line.split("statetime: failed: ", 1)[1].split(": cannot write it", 1)[0])
    assert named in outputs and "File too large" in line, line
    assert not [p for p in out.rglob(".*") if p.name.endswith(".partial")]
    for path, content in outputs.items():  # each output is the old one or a whole new one
        now = path.read_bytes()
        if path.suffix == ".png":
            assert now.endswith(b"IEND\xaeB`\x82"), path
        elif path.suffix == ".html":
            assert now.rstrip().endswith(b"</html>"), path
        else:
            assert len(now) >= min(len(content), 16 * 1024) or now == content, path
