"""The report does not certify damaged data: a cut, missing or foreign run file fails the report, naming
the file; a running suite's folder is refused."""

from __future__ import annotations

import json

import pytest
from conftest import SCENARIOS, one_line_exit_2

from statetime.reports.cli import main
from statetime.reports.runner.suite import rebuild_reports
from statetime.running.outputs import claim


def test_report_on_intact_runs_passes(small_suite):
    assert rebuild_reports(small_suite) == 0


@pytest.mark.parametrize("damage", ["cut both CSVs", "delete scipy run.json", "run.json without status",
                                    "run.json is []", "run.json not UTF-8", "run of another scenario"])  # fmt: skip
def test_report_fails_a_damaged_or_missing_run(small_suite, damage, capsys):
    folder = small_suite / "ballistic-pulses"
    if damage == "cut both CSVs":
        for solver in ("statetime", "scipy"):
            csv = folder / solver / "trajectory.csv"
            csv.write_text("".join(csv.read_text().splitlines(keepends=True)[:20]))
    elif damage == "delete scipy run.json":
        (folder / "scipy" / "run.json").unlink()
    elif damage == "run.json without status":
        record = json.loads((folder / "scipy" / "run.json").read_text())
        del record["status"]
        (folder / "scipy" / "run.json").write_text(json.dumps(record))
    elif damage == "run.json is []":
        (folder / "scipy" / "run.json").write_text("[]")
    elif damage == "run.json not UTF-8":
        (folder / "scipy" / "run.json").write_bytes(b"\xff\xfe")
    else:
        record = json.loads((folder / "scipy" / "run.json").read_text())
        record["scenario"]["content_hash"] = "0" * 16
        (folder / "scipy" / "run.json").write_text(json.dumps(record))
    assert rebuild_reports(small_suite) == 1
    out = capsys.readouterr().out
    assert "FAILED RUN" in out and ("damaged" in out or "missing" in out) and "FAILED GATE" not in out
    page = (folder / "report.md").read_text()
    assert "FAIL" in page and "scipy" in page


@pytest.mark.parametrize("damage", ["delete scenario.json", "scenario.json is [1,2]", "delete suite.json"])
def test_report_names_a_damaged_scenario_or_manifest(small_suite, damage, capsys):
    folder = small_suite / "ballistic-pulses"
    if damage == "delete scenario.json":
        (folder / "scenario.json").unlink()
        words = "ballistic-pulses/scenario.json: missing"
    elif damage == "scenario.json is [1,2]":
        (folder / "scenario.json").write_text("[1,2]")
        words = "scenario.json: must hold a JSON object"
    else:
        (small_suite / "suite.json").unlink()
        words = "suite.json: missing"
    assert (small_suite / "index.html").exists() and (folder / "report.html").exists()
    err = one_line_exit_2(capsys, ["report", str(small_suite)])
    assert words in err
    # a page that can no longer be rebuilt no longer says PASS
    assert not (small_suite / "index.html").exists() and not (folder / "report.html").exists()


def test_a_saved_scenario_error_names_the_saved_file(small_suite, capsys):
    path = small_suite / "ballistic-pulses" / "scenario.json"
    content = json.loads(path.read_text())
    content["craft"]["mass"] = -1
    path.write_text(json.dumps(content))
    err = one_line_exit_2(capsys, ["report", str(small_suite)])
    assert f"{path}: craft.mass: must be > 0" in err and "(damaged: saved from " in err


# -- round two: locks, signals, workers, bounded input, one line ------------------------------------
def test_report_and_runs_into_a_running_suites_folder_are_refused(small_suite, capsys):
    with claim(small_suite):  # what a running suite holds
        err = one_line_exit_2(capsys, ["report", str(small_suite)])
        assert "another statetime process" in err
        err = one_line_exit_2(capsys, ["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy",
                                       "--out", str(small_suite / "ballistic-pulses" / "scipy")])  # fmt: skip
        assert "which statetime pid" in err and "is writing" in err
    assert main(["report", str(small_suite)]) == 0  # once it is done
