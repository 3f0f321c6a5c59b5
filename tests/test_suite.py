"""Suite runner, metrics, gates, report pages, report rebuild, and the page in a browser."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import SCENARIOS, chromium, dump_dom

from statetime.reports.compare.metrics import pair_metrics
from statetime.reports.runner.suite import rebuild_reports, run_suite

FAST = [SCENARIOS / "ballistic-pulses.toml", SCENARIOS / "torque-free-top.toml"]
JUNIT_SCHEMA = Path(__file__).parent / "data" / "junit-10.xsd"  # Jenkins' JUnit schema, as pytest's tests use


def junit_cases(path: Path) -> dict[str, str]:
    """The JUnit file, validated against the schema CI systems read: {testcase name: its outcome}."""
    import xml.etree.ElementTree as ET

    import xmlschema

    xmlschema.XMLSchema(JUNIT_SCHEMA).validate(path)
    outcomes = {}
    for case in ET.parse(path).getroot().iter("testcase"):
        kinds = [child.tag for child in case if child.tag in ("failure", "error", "skipped")]
        outcomes[f"{case.get('classname')}: {case.get('name')}"] = kinds[0] if kinds else "passed"
    return outcomes


@pytest.fixture(scope="module")
def suite_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite")
    code = run_suite(FAST, out=out, jobs=1)
    assert code == 0
    return out


def test_suite_writes_reports(suite_dir):
    for name in ("ballistic-pulses", "torque-free-top"):
        d = suite_dir / name
        for f in ("report.html", "report.md", "metrics.csv", "gates.csv", "scenario.json", "figures/height.png",
                  "figures/velocity_drag.png", "figures/rates.png", "figures/errors.png"):  # fmt: skip
            assert (d / f).exists(), f
        for solver in ("statetime", "scipy", "exudyn", "parareal"):
            assert (d / solver / "trajectory.csv").exists()
        metrics = pd.read_csv(d / "metrics.csv")
        assert set(metrics["pair"]) == {"statetime-scipy", "statetime-exudyn", "exudyn-scipy", "statetime-parareal",
                                        "parareal-scipy", "statetime-dop853", "dop853-scipy", "statetime-dopri5",
                                        "dopri5-scipy"}  # fmt: skip
        assert {"height", "vertical_velocity", "velocity", "drag", "angular_rate", "transverse_rate", "attitude",
                "orth_defect"} <= set(metrics["quantity"])  # fmt: skip
        assert {"max_abs", "rms", "final", "relative", "t_worst"} <= set(metrics.columns)
        gates = pd.read_csv(d / "gates.csv")
        assert len(gates) and gates["passed"].all()
    index = (suite_dir / "index.html").read_text()
    assert "ballistic-pulses/report.html" in index and "PASS" in index
    assert (suite_dir / "index.md").read_text().count("![") == 2
    assert "data:image/png;base64," in (suite_dir / "torque-free-top" / "report.html").read_text()


def test_metrics_measure_known_offsets():
    from dataclasses import replace

    from conftest import solved

    ref = solved("torque-free-top", "scipy")
    y = ref.y.copy()
    y[:, ref.layout["x"].start] += 1e-3  # the height
    shifted = replace(ref, y=y, solver="statetime")
    m = pair_metrics(shifted, ref).set_index("quantity")
    assert np.isclose(m.loc["height", "max_abs"], 1e-3) and np.isclose(m.loc["height", "rms"], 1e-3)
    assert m.loc["velocity", "max_abs"] == 0.0 and m.loc["attitude", "max_abs"] == 0.0


def test_impossible_gate_fails_and_is_marked(tmp_path):
    text = (SCENARIOS / "ballistic-pulses.toml").read_text()
    text = re.sub(r"\[gates\][^\[]*", "[gates]\nheight = 1.0e-30\nvelocity = 1.0e-10\n", text)
    path = tmp_path / "impossible.toml"
    path.write_text(text.replace('name = "ballistic-pulses"', 'name = "impossible-gate"'))
    out = tmp_path / "out"
    assert run_suite([path], out=out, solvers=["statetime", "scipy"], junit=tmp_path / "a.xml") == 1
    assert junit_cases(tmp_path / "a.xml") == {
        "impossible-gate: run statetime": "passed", "impossible-gate: run scipy": "passed",
        "impossible-gate: gate height": "failure", "impossible-gate: gate velocity": "passed",
    }  # fmt: skip
    verdicts = json.loads((out / "verdicts.json").read_text())
    assert verdicts["verdict"] == "FAIL" and verdicts["exit_code"] == 1
    (scenario,) = verdicts["scenarios"]
    assert scenario["verdict"] == "FAIL" and scenario["gates"][0]["status"] == "fail"
    gates = pd.read_csv(out / "impossible-gate" / "gates.csv").set_index("gate")
    assert not gates.loc["height", "passed"] and gates.loc["velocity", "passed"]
    page = (out / "impossible-gate" / "report.html").read_text()
    assert re.search(r"<tr class='fail'><td>height</td>.*?<td>FAIL</td>", page)
    # references only: the gates cannot be evaluated: INCOMPLETE, which is not a pass (unless allowed)
    out2 = tmp_path / "refs"
    assert run_suite([path], out=out2, solvers=["scipy", "exudyn"]) == 1
    gates = pd.read_csv(out2 / "impossible-gate" / "gates.csv")
    assert set(gates["status"]) == {"not run"} and "not selected" in gates["note"][0]
    assert "verdict-incomplete'>INCOMPLETE" in (out2 / "impossible-gate" / "report.html").read_text()
    assert "INCOMPLETE" in (out2 / "index.html").read_text()
    assert run_suite([path], out=out2, solvers=["scipy", "exudyn"], allow_incomplete=True) == 0
    assert rebuild_reports(out2) == 1 and rebuild_reports(out2, allow_incomplete=True, junit=tmp_path / "b.xml") == 0
    assert set(junit_cases(tmp_path / "b.xml").values()) == {"passed", "skipped"}  # the runs, the gates not run
    assert json.loads((out2 / "verdicts.json").read_text())["verdict"] == "INCOMPLETE"


def test_a_scenario_without_gates_says_no_gates(tmp_path, capsys):
    text = re.sub(r"\[gates\][^\[]*", "", (SCENARIOS / "ballistic-pulses.toml").read_text())
    path = tmp_path / "ungated.toml"
    path.write_text(text.replace('name = "ballistic-pulses"', 'name = "ungated"'))
    out = tmp_path / "out"
    assert run_suite([path], out=out, solvers=["statetime", "scipy"]) == 0
    assert "no gates" in capsys.readouterr().out
    page = (out / "ungated" / "report.html").read_text()
    assert "verdict-no-gates'>NO GATES" in page and "'verdict-pass'" not in page
    assert "verdict-fail" in (out / "index.html").read_text()


def test_failed_solve_is_recorded_and_suite_goes_on(tmp_path):
    text = (
        (SCENARIOS / "torque-free-top.toml")
        .read_text()
        .replace("[statetime]", "[statetime]\nmax_newton = 1\nnewton_tol = 1e-30")
    )
    path = tmp_path / "no-convergence.toml"
    path.write_text(text.replace('name = "torque-free-top"', 'name = "no-convergence"'))
    out = tmp_path / "out"
    assert run_suite([path, FAST[0]], out=out, junit=tmp_path / "c.xml") == 1
    cases = junit_cases(tmp_path / "c.xml")
    assert cases["no-convergence: run statetime"] == "error" and cases["no-convergence: gate height"] == "error"
    assert cases["ballistic-pulses: gate height"] == "passed"
    page = (out / "no-convergence" / "report.html").read_text()
    assert "failed" in page and "did not converge" in page
    assert not (out / "no-convergence" / "statetime" / "trajectory.csv").exists()
    assert (out / "no-convergence" / "exudyn" / "trajectory.csv").exists()  # the others still ran
    assert (out / "ballistic-pulses" / "report.html").exists()


def test_report_rebuilds_without_solving(suite_dir, tmp_path, monkeypatch):
    copy = tmp_path / "copy"
    shutil.copytree(suite_dir, copy)
    for page in copy.rglob("*.html"):
        page.unlink()

    def no_solving(*args, **kwargs):
        raise AssertionError("statetime report must not solve")

    monkeypatch.setattr("statetime.solvers.run_solver", no_solving)
    monkeypatch.setattr("statetime.reports.runner.suite.run_solver", no_solving)
    assert rebuild_reports(copy) == 0
    assert (copy / "index.html").exists() and (copy / "torque-free-top" / "report.html").exists()
    a = pd.read_csv(suite_dir / "torque-free-top" / "metrics.csv")
    b = pd.read_csv(copy / "torque-free-top" / "metrics.csv")
    pd.testing.assert_frame_equal(a, b)


def test_cli_suite_parallel_tag_and_bad_input(tmp_path):
    out = tmp_path / "par"
    cmd = [sys.executable, "-m", "statetime.reports.cli", "suite", *map(str, FAST), "--tag", "verification",
           "--jobs", "2", "--solvers", "statetime", "scipy", "--out", str(out)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "0 failed gates" in proc.stdout and not (out / "torque-free-top" / "exudyn").exists()
    proc = subprocess.run([sys.executable, "-m", "statetime.reports.cli", "suite", str(tmp_path / "nowhere")],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "nowhere" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "statetime.reports.cli", "report", str(tmp_path / "empty")],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


@pytest.mark.browser
@pytest.mark.skipif(chromium() is None and not os.environ.get("CI"), reason="no browser installed")
def test_report_figures_load_in_headless_chromium(suite_dir, tmp_path):
    browser = chromium()
    assert browser, "CI must run the browser test: scripts/setup.sh --browser installs Debian's chromium"
    for page in (suite_dir / "index.html", suite_dir / "torque-free-top" / "report.html"):
        body = re.search(r"<body[^>]*>", dump_dom(browser, page.as_uri(), tmp_path / "p", budget_ms=10000))
        assert body
        total = re.search(r'data-images-total="(\d+)"', body.group(0))
        loaded = re.search(r'data-images-loaded="(\d+)"', body.group(0))
        assert total and loaded, body.group(0)
        assert int(total.group(1)) >= 2 and loaded.group(1) == total.group(1)


def test_verify_writes_order_table(tmp_path, monkeypatch):
    import statetime.reports.runner.verify as verify
    from statetime.fem.formulation import formulation

    monkeypatch.setattr(type(formulation("cg")), "verify_quick_levels", {1: [8, 16], 2: [2, 4], 3: [1, 2], 4: [1, 2]})
    monkeypatch.setattr(
        type(formulation("dg")), "verify_quick_levels", {0: [64, 128], 1: [4, 8], 2: [2, 4], 3: [1, 2], 4: [1, 2]}
    )
    assert verify.run_verification(tmp_path, quick=True) == 0
    table = pd.read_csv(tmp_path / "orders.csv")
    cg, dg = table[table["formulation"] == "cg"], table[table["formulation"] == "dg"]
    assert set(cg["kinematics"]) == {"galerkin", "paper"} and set(cg["order_k"]) == {1, 2, 3, 4}
    assert set(table["aero"]) == {"exact", "sliding"}
    galerkin = cg[(cg["kinematics"] == "galerkin") & (cg["aero"] == "exact")]
    assert np.allclose(galerkin["observed_fit"], 2 * galerkin["order_k"], atol=0.35)
    at_nodes = dg[dg["where"] == "nodes"]
    assert set(at_nodes["order_k"]) == {0, 1, 2, 3, 4} and set(dg["where"]) == {"nodes", "interior"}
    assert np.allclose(at_nodes["observed_fit"], at_nodes["expected"], atol=0.35)  # 2k + 1
    assert (tmp_path / "verification.html").exists() and (tmp_path / "orders.png").exists()
