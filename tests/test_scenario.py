"""Scenario model: every validation case of contract.md, defaults, pulse forms, hash."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from conftest import MINIMAL, SCENARIOS

from statetime import ScenarioError, load_scenario, scenario_from_dict


def replace_line(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


def test_bundled_scenarios_load():
    names = {load_scenario(p).name for p in SCENARIOS.glob("*.toml")}
    assert {"type200-3s", "type200-reduced-spin", "ballistic-pulses", "torque-free-top", "tumbling-brick"} <= names


def test_defaults_and_regular_train(write_toml):
    sc = load_scenario(write_toml(MINIMAL))
    assert sc.environment.gravity == 9.80665
    assert sc.aero.model == "none" and sc.aero.linearization == "exact"
    assert sc.statetime.order == 2 and sc.statetime.continuation == (0.0, 0.5, 1.0)
    assert sc.reference.scipy_method == "DOP853"
    assert sc.output.sample == "nodes"
    assert sc.pulses.times == pytest.approx((0.1, 0.2, 0.3, 0.4))  # every pulse before duration
    assert np.allclose(sc.initial.dcm[0][0], math.cos(math.radians(1.0)))
    assert sc.gates.items() == []


def test_content_hash_tracks_content(write_toml):
    a = load_scenario(write_toml(MINIMAL, "a.toml"))
    b = load_scenario(write_toml(MINIMAL, "b.toml"))
    c = load_scenario(write_toml(replace_line(MINIMAL, "mass = 0.05", "mass = 0.06"), "c.toml"))
    assert a.content_hash == b.content_hash  # the path is not content
    assert a.content_hash != c.content_hash
    assert a.with_statetime(order=3).content_hash != a.content_hash


def test_explicit_pulse_list_and_table(write_toml, tmp_path):
    text = MINIMAL.split("[pulses]")[0] + (
        "[pulses]\ntimes = [0.1, 0.25]\nlinear_impulse = [[0.01, 0, 0], [0.02, 0, 0]]\nangular_impulse = [0, 0, 1e-5]\n"
    )
    sc = load_scenario(write_toml(text))
    t, g, h = sc.pulses.arrays()
    assert t.tolist() == [0.1, 0.25] and g[:, 0].tolist() == [0.01, 0.02] and h[:, 2].tolist() == [1e-5, 1e-5]
    (tmp_path / "p.csv").write_text("t,G1,G2,G3,H1,H2,H3\n0.1,0.01,0,0,0,0,0\n0.3,0.02,0.001,0,0,0,2e-5\n")
    sc = load_scenario(write_toml(MINIMAL.split("[pulses]")[0] + '[pulses]\ntable = "p.csv"\n'))
    t, g, h = sc.pulses.arrays()
    assert t.tolist() == [0.1, 0.3] and g[1].tolist() == [0.02, 0.001, 0.0] and h[1, 2] == 2e-5


BAD_CASES = [
    # (old text, new text, key path named in the message, words in the message)
    ("duration = 0.5", "duration = 0.5\ncolour = 1", "colour", "unknown key"),
    ("spin_rate = 100.0", "spin_rate = 100.0\nspin = 1", "craft.spin", "unknown key"),
    ("mass = 0.05", 'mass = "heavy"', "craft.mass", "must be a number"),
    ("mass = 0.05", "mass = nan", "craft.mass", "finite"),
    ("mass = 0.05", "mass = inf", "craft.mass", "finite"),
    ("mass = 0.05", "mass = 0.0", "craft.mass", "> 0"),
    ("mass = 0.05", "mass = -1.0", "craft.mass", "> 0"),
    ("inertia = [1.3e-4, 8.5e-5, 8.5e-5]", "inertia = [1.3e-4, -8.5e-5, 8.5e-5]", "craft.inertia[1]", "> 0"),
    ("inertia = [1.3e-4, 8.5e-5, 8.5e-5]", "inertia = [5e-4, 1e-4, 1e-4]", "craft.inertia[0]", "triangle"),
    ("inertia = [1.3e-4, 8.5e-5, 8.5e-5]", "inertia = [1.3e-4, 8.5e-5, 9.5e-5]", "craft.inertia[2]", "axisymmetric"),
    ("inertia = [1.3e-4, 8.5e-5, 8.5e-5]", "inertia = [1.3e-4, 8.5e-5]", "craft.inertia", "3 entries"),
    ("start = 0.1", "start = 0.6", "pulses.start", "duration"),
    ("start = 0.1\nrate = 10.0", "times = [0.2, 0.1]", "pulses.times[1]", "increasing"),
    ("start = 0.1\nrate = 10.0", "times = [0.2, 0.5]", "pulses.times[1]", "inside"),
    ("start = 0.1\nrate = 10.0", "times = [0.0, 0.2]", "pulses.times[0]", "inside"),
    ("start = 0.1\nrate = 10.0", "start = 0.1\nrate = 10.0\ncount = 9", "pulses.count", "do not fit"),
    ("tilt_deg = 1.0", "dcm = [[1,0,0],[0,1,0],[0,0.1,1]]", "initial.dcm", "orthonormal"),
    ("tilt_deg = 1.0", "dcm = [[1,0,0],[0,1,0],[0,0,-1]]", "initial.dcm", "a reflection, not a rotation (det = -1"),
    ("tilt_deg = 1.0", "tilt_deg = 1.0\ndcm = [[1,0,0],[0,1,0],[0,0,1]]", "initial.dcm", "not both"),
    ("[initial]", '[aero]\nmodel = "magic"\n[initial]', "aero.model", "must be one of"),
    ("[initial]", '[aero]\nlinearization = "cubic"\n[initial]', "aero.linearization", "must be one of"),
    ("[initial]", "[statetime]\norder = 5\n[initial]", "statetime.order", "1, 2, 3 or 4"),
    ("[initial]", "[statetime]\norder = 0\n[initial]", "statetime.order", "'dg' takes 0-4"),
    ("[initial]", '[statetime]\nformulation = "dg"\norder = 5\n[initial]', "statetime.order", "0, 1, 2, 3 or 4"),
    ("[initial]", '[statetime]\nformulation = "hp"\n[initial]', "statetime.formulation", "must be one of"),
    (
        "[initial]",
        '[statetime]\nformulation = "dg"\nlinear_solver = "direct"\n[initial]',
        "statetime.linear_solver",
        "is solved only by 'block'",
    ),
    ("[initial]", "[statetime]\ncontinuation = [0.5, 1.0]\n[initial]", "statetime.continuation", "start at 0.0"),
    ("[initial]", "[statetime]\nmesh_sequence = [4, 2]\n[initial]", "statetime.mesh_sequence", "increasing"),
    ("[initial]", "[statetime]\nmesh_sequence = [2.5]\n[initial]", "statetime.mesh_sequence", "whole numbers"),
    (
        "[initial]",
        "[statetime]\nelements_per_interval = 8\nmesh_sequence = [8]\n[initial]",
        "statetime.mesh_sequence",
        "coarser than elements_per_interval = 8",
    ),
    (
        "[initial]",
        '[statetime]\nmesh_sequence = [2]\nstrategy = "sweep"\n[initial]',
        "statetime.mesh_sequence",
        "strategy = 'newton'",
    ),
    ("[initial]", '[output]\nsample = "often"\n[initial]', "output.sample", "spacing"),
    ("[initial]", "[gates]\nheight = -1.0\n[initial]", "gates.height", "> 0"),
    ("[initial]", '[reference]\nexudyn_integrator = "Leapfrog"\n[initial]', "reference.exudyn_integrator", "one of"),
]


@pytest.mark.parametrize(("old", "new", "key", "words"), BAD_CASES)
def test_bad_input_names_file_and_key(write_toml, old, new, key, words):
    path = write_toml(replace_line(MINIMAL, old, new))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message
    assert f": {key}:" in message
    assert words in message


def test_missing_required_and_unreadable(write_toml, tmp_path):
    with pytest.raises(ScenarioError, match="craft: is required"):
        scenario_from_dict({k: v for k, v in tomllib.loads(MINIMAL).items() if k != "craft"}, source="case.toml")
    with pytest.raises(ScenarioError, match=r"vehicle: unknown section \[vehicle\]; the sections: craft"):
        load_scenario(write_toml(MINIMAL.replace("[craft]", "[vehicle]")))
    with pytest.raises(ScenarioError, match=r"crafts: unknown section \[crafts\] \(did you mean 'craft'\?\)"):
        load_scenario(write_toml(MINIMAL.replace("[craft]", "[crafts]")))
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.toml")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write_toml("name = \n"))


def test_the_round_off_mode_moves_the_flights_numbers_a_few_ulp_and_nothing_else(monkeypatch, tmp_path):
    """STATETIME_PERTURB_ULP=n (make roundoff): every float of the flight 1..n ulp towards zero, the
    same wherever the file lies; zeros, settings and gates as written."""
    plain = load_scenario("type200-3s")
    monkeypatch.setenv("STATETIME_PERTURB_ULP", "4")
    moved = load_scenario("type200-3s")
    copy = tmp_path / "elsewhere" / "type200-3s.toml"
    copy.parent.mkdir()
    copy.write_text((SCENARIOS / "type200-3s.toml").read_text())
    assert load_scenario(copy).to_document() == moved.to_document()  # keyed by the file's name, not its folder
    pairs = [(plain.duration, moved.duration), (plain.craft.mass, moved.craft.mass),
             *zip(plain.craft.inertia, moved.craft.inertia, strict=True),
             *zip(plain.aero.drag, moved.aero.drag, strict=True),
             *zip(plain.pulses.linear_impulse[0], moved.pulses.linear_impulse[0], strict=True)]  # fmt: skip
    ulps = [round(abs(a - b) / math.ulp(a)) if a else None for a, b in pairs]
    assert all(u is None or 1 <= u <= 4 for u in ulps) and sum(u or 0 for u in ulps) > len(ulps)
    assert all(abs(b) <= abs(a) for a, b in pairs)  # towards zero: a bound (C11 = 1) stays inside
    assert [b for a, b in pairs if a == 0.0] == [0.0] * sum(a == 0.0 for a, _ in pairs)
    assert moved.statetime == plain.statetime and moved.gates == plain.gates and moved.reference == plain.reference


def test_inertias_equal_within_round_off_are_equal():
    """A spinning body with I3 a few ulp off I2 is axisymmetric (within 1e-12 relative), and is stored so:
    the closed-form predictor once took the triaxial path for it and sent the flight to NaN."""
    from statetime import scenario_from_dict, solve

    doc = load_scenario("type200-reduced-spin").to_document()
    i2 = doc["craft"]["inertia"][1]
    doc["craft"]["inertia"][2] = i2 * (1 + 4e-16)
    near = scenario_from_dict(doc)
    assert near.craft.inertia[2] == near.craft.inertia[1] == i2
    assert solve(near).ok
    doc["craft"]["inertia"][2] = i2 * (1 + 1e-9)
    with pytest.raises(ScenarioError, match=r"craft\.inertia\[2\]: a spinning body"):
        scenario_from_dict(doc)
