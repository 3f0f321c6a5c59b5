"""A suite's verdicts for machines: ``verdicts.json`` (every scenario's verdict, runs and gates) and
JUnit XML (``suite --junit FILE``), the format CI systems display (GitLab, Jenkins, GitHub
Actions' test reporters), valid against the Jenkins/Surefire JUnit schema (``junit-10.xsd``).

In the XML each scenario is a ``testsuite`` and each gate and each run a ``testcase``
(classname the scenario, name ``gate height`` / ``run scipy``): a failed gate is a ``failure``
(its value over its limit), a gate without a result and a failed run are an ``error`` (the run's
message), a gate whose solver was not run is ``skipped``. The verdicts are the pages' own
(:func:`statetime.reports.compare.metrics.verdict`): the file and the pages cannot disagree.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

from statetime.reports.compare.metrics import suite_verdict, verdict

VERDICTS_FILE = "verdicts.json"


def _number(value):
    value = float(value)
    return value if math.isfinite(value) else None


def suite_record(summaries, exit_code: int, wall: float | None = None) -> dict:
    """The verdicts of ``summaries`` (statetime.reports.compare.records.ScenarioSummary) as one
    JSON-ready record: the suite's verdict and exit code, then per scenario its verdict, runs
    (status, message, wall time s) and gates (value, limit, status, note)."""
    scenarios = []
    for s in summaries:
        runs = {name: {"status": run.status, "message": run.message, "wall_time_s": run.info.get("wall_time_s")}
                for name, run in s.runs.items()}  # fmt: skip
        gates = [{"gate": g.gate, "quantity": g.quantity, "statistic": g.statistic, "value": _number(g.value),
                  "limit": _number(g.limit), "status": g.status, "note": g.note}
                 for g in s.gates.itertuples()]  # fmt: skip
        scenarios.append({"name": s.scenario.name, "verdict": verdict(bool(s.failed_runs), s.gates), "runs": runs,
                          "gates": gates})  # fmt: skip
    return {
        "verdict": suite_verdict(s["verdict"] for s in scenarios),
        "exit_code": exit_code,
        "wall_s": wall,
        "scenarios": scenarios,
    }


def junit_xml(record: dict) -> str:
    """:func:`suite_record` as JUnit XML text (``testsuites`` > ``testsuite`` per scenario)."""
    root = ET.Element("testsuites", name="statetime suite")
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for scenario in record["scenarios"]:
        suite = ET.SubElement(root, "testsuite", name=scenario["name"])
        counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
        seconds = 0.0
        for solver, run in scenario["runs"].items():
            wall = run["wall_time_s"] or 0.0
            seconds += wall
            case = ET.SubElement(suite, "testcase", classname=scenario["name"], name=f"run {solver}",
                                 time=f"{wall:.3f}")  # fmt: skip
            counts["tests"] += 1
            if run["status"] != "converged":
                ET.SubElement(case, "error", type=run["status"], message=_one_line(run["message"])).text = run[
                    "message"
                ]
                counts["errors"] += 1
        for gate in scenario["gates"]:
            case = ET.SubElement(suite, "testcase", classname=scenario["name"], name=f"gate {gate['gate']}")
            counts["tests"] += 1
            text = f"{gate['quantity']} {gate['statistic']} = {_fmt(gate['value'])}, limit {_fmt(gate['limit'])}"
            if gate["status"] == "fail":
                ET.SubElement(case, "failure", type="gate", message=f"{text}: over the limit").text = text
                counts["failures"] += 1
            elif gate["status"] == "no result":
                ET.SubElement(case, "error", type="no result", message=gate["note"]).text = gate["note"]
                counts["errors"] += 1
            elif gate["status"] == "not run":
                ET.SubElement(case, "skipped", message=gate["note"])
                counts["skipped"] += 1
            else:
                ET.SubElement(case, "system-out").text = text
        suite.set("time", f"{seconds:.3f}")
        for key, value in counts.items():
            suite.set(key, str(value))
        for key in totals:
            totals[key] += counts[key]
    for key, value in totals.items():
        root.set(key, str(value))
    if record.get("wall_s") is not None:
        root.set("time", f"{record['wall_s']:.3f}")
    for element in root.iter():  # a run's message may hold characters that XML 1.0 cannot carry
        element.text, element.tail = _xml_text(element.text), _xml_text(element.tail)
        for key, value in element.attrib.items():
            element.set(key, _xml_text(value))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# the characters XML 1.0 cannot carry at all (control characters but tab, newline and carriage
# return; lone surrogates; U+FFFE, U+FFFF): written as \xNN / \uNNNN instead
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def _xml_text(text: str | None) -> str | None:
    if text is None:
        return None
    return _NOT_XML.sub(lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 256 else f"\\u{ord(m[0]):04x}", text)


def _one_line(text: str) -> str:
    return (text.splitlines() or [""])[0]


def _fmt(value) -> str:
    return "none" if value is None else f"{value:.4g}"
