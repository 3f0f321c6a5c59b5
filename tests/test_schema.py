"""One schema for the scenario keys: each key declared once, and the parser, the JSON Schema and the
docs' key reference derived from the declaration, so that none can drift from another."""

from __future__ import annotations

import json
import subprocess
import tomllib

import jsonschema
import pytest
from conftest import ROOT

from statetime import ScenarioError, scenario_from_dict
from statetime.scenario.model import Scenario
from statetime.scenario.schema import OPEN, declared, json_schema, key_reference, toml_reference

BUNDLED = sorted((ROOT / "scenarios").rglob("*.toml"))
BASE = tomllib.loads((ROOT / "scenarios" / "type200-3s.toml").read_text())


def sections():
    """(path, section class) of every table of the model, the top level first."""
    out = [("", Scenario)]
    for key in declared(Scenario):
        if key.kind == "table":
            out.append((key.name, key.section))
    return out


def test_the_schema_is_a_valid_draft_2020_12_schema_and_accepts_every_bundled_scenario():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in BUNDLED:
        errors = [e.message for e in validator.iter_errors(tomllib.loads(path.read_text()))]
        assert errors == [], (path.name, errors)


@pytest.mark.parametrize(("section", "key", "value"), [
    ("statetime", "ordr", 2),  # a typo
    ("statetime", "strategy", "march"),  # not a choice
    ("statetime", "elements_per_interval", 0),  # below its minimum
    ("craft", "mass", -1.0),  # not above 0
    ("reference", "scipy_rtol", 1e-20),  # below 100 ulp
    ("initial", "velocity", [0.0, 1.0]),  # a vector of 3
])  # fmt: skip
def test_the_schema_and_the_parser_refuse_the_same_key(section, key, value):
    document = json.loads(json.dumps(BASE))
    document.setdefault(section, {})[key] = value
    assert list(jsonschema.Draft202012Validator(json_schema()).iter_errors(document))
    with pytest.raises(ScenarioError, match=rf"{section}\.{key}"):
        scenario_from_dict(document, source="x.toml")


def test_every_declared_rule_is_enforced_by_the_parser():
    """For every key with a declared bound or choice, a value that breaks it is refused naming the
    key (the parser reads the declaration: no rule is re-typed by hand that could be forgotten)."""
    checked = 0
    for path, section in sections():
        for key in declared(section):
            meta, breaking = key.meta, []
            if "minimum" in meta:
                breaking.append(meta["minimum"] - (1 if key.kind == "integer" else abs(meta["minimum"]) * 0.5 + 1e-300))
            if "above" in meta:
                breaking.append(meta["above"])
            if "maximum" in meta:
                breaking.append(meta["maximum"] + 1)
            if "below" in meta:
                breaking.append(meta["below"])
            if key.choices():
                breaking.append("no-such-choice")
            for value in breaking:
                document = json.loads(json.dumps(BASE))
                table = document.setdefault(path, {}) if path else document
                table[key.name] = value
                dotted = f"{path}.{key.name}" if path else key.name
                with pytest.raises(ScenarioError) as info:
                    scenario_from_dict(document, source="x.toml")
                assert info.value.key == dotted, (dotted, value, str(info.value))
                checked += 1
    assert checked >= 30  # 36 today


def test_the_key_reference_and_the_example_file_are_the_declarations():
    rows = {row["key"]: row for row in key_reference()}
    declared_keys = {(f"{p}." if p else "") + (OPEN if k.meta.get("open") else k.name) for p, s in sections()
                     for k in declared(s) if k.kind != "table"}  # fmt: skip
    assert declared_keys <= set(rows)
    assert rows["statetime.elements_per_interval"]["rules"] == ">= 1; <= 10000000"
    assert "one of 'newton', 'sweep'" in rows["statetime.strategy"]["rules"]
    # the generated example, with its required keys given, is a scenario with every default
    example = toml_reference().replace("name = ...", 'name = "example"').replace("duration = ...", "duration = 1.0")
    example = example.replace("mass = ...", "mass = 0.05").replace("inertia = ...", "inertia = [2e-5, 1.5e-5, 1.5e-5]")
    scenario = scenario_from_dict(tomllib.loads(example), source="example.toml")
    assert scenario.statetime == Scenario.__dataclass_fields__["statetime"].default_factory()


def test_statetime_schema_prints_the_schema(tmp_path):
    exe = ROOT / ".venv" / "bin" / "statetime"
    printed = subprocess.run([str(exe), "schema"], capture_output=True, text=True, check=True).stdout
    assert json.loads(printed) == json_schema()
    out = tmp_path / "scenario.schema.json"
    assert subprocess.run([str(exe), "schema", "--out", str(out)], capture_output=True).returncode == 0
    assert json.loads(out.read_text())["$schema"] == "https://json-schema.org/draft/2020-12/schema"
