"""The shape of the house: import layering (docs/architecture.md), the solver registry and
its contract, and resolved settings that reach every consumer."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, scenario

from statetime import ScenarioError
from statetime.sampling import element_boundaries
from statetime.solvers import REGISTRY, comparison_pairs, gate_pair, get_solver, solver_class, solver_names

PACKAGES = ("statetime", "reference", "reports")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_imports() -> dict[str, set[str]]:
    """Every project module -> the project modules it imports (module level or lazily)."""
    graph = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            name = module_name(path)
            is_package = path.name == "__init__.py"
            targets = set()
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    targets |= {alias.name for alias in node.names}
                elif isinstance(node, ast.ImportFrom):
                    if node.level:  # relative import
                        base = name.split(".")[: len(name.split(".")) - node.level + (1 if is_package else 0)]
                        stem = ".".join(base + ([node.module] if node.module else []))
                    else:
                        stem = node.module
                    targets.add(stem)
                    targets |= {f"{stem}.{alias.name}" for alias in node.names}
            graph[name] = {t for t in targets if t.split(".")[0] in PACKAGES}
    modules = set(graph)
    return {name: {t for t in targets if t in modules} for name, targets in graph.items()}


GRAPH = project_imports()
SHARED = {m for m in GRAPH if m.startswith("statetime") and not m.startswith("statetime.fem")}


def importers_of(prefix: str, among) -> list[tuple[str, str]]:
    return sorted((m, t) for m in among for t in GRAPH[m] if t == prefix or t.startswith(prefix + "."))


def test_the_graph_sees_the_project():
    assert {"statetime.aero", "statetime.fem.element", "reference.exudyn_ref", "reports.cli"} <= set(GRAPH)
    assert "statetime.aero" in GRAPH["statetime.fem.element"]


def test_shared_physics_does_not_import_the_discretisation():
    assert importers_of("statetime.fem", SHARED) == []


def test_library_does_not_import_reports_or_references():
    library = {m for m in GRAPH if m.startswith("statetime")}
    assert importers_of("reports", library) == []
    assert importers_of("reference", library) == []  # the registry names them, lazily, by string


def test_references_do_not_import_the_state_time_solver():
    assert importers_of("statetime.fem", {m for m in GRAPH if m.startswith("reference")}) == []


def test_comparing_does_not_import_running():
    compare = {m for m in GRAPH if m.startswith("reports.compare")}
    assert importers_of("reports.runner", compare) == []
    assert importers_of("reports.cli", compare) == []


def test_no_import_cycle():
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(module, path):
        state[module] = 1
        for target in sorted(GRAPH[module]):
            if state.get(target) == 1:
                raise AssertionError(" -> ".join([*path, module, target]))
            if target not in state:
                visit(target, [*path, module])
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [])


def test_registry_contract():
    assert solver_names() == tuple(REGISTRY)
    for name in solver_names():
        cls = solver_class(name)
        assert cls.name == name and cls.label and isinstance(cls.style, dict)
        assert cls.role in ("state-time", "reference")
        for option, target in cls.options.items():
            assert target is None or target.count(".") == 1, (name, option)
    assert gate_pair() == ("statetime", "scipy")
    # the pairs that the reports compare, derived from the classes' roles
    assert comparison_pairs() == (("statetime", "scipy"), ("statetime", "exudyn"), ("statetime", "parareal"),
                                  ("exudyn", "scipy"), ("parareal", "scipy"))  # fmt: skip
    with pytest.raises(KeyError, match="no solver named"):
        solver_class("autolev")


def test_an_override_reaches_mesh_sampling_and_run_record():
    sc = scenario("type200-reduced-spin")
    traj = get_solver("statetime").solve(sc, elements_per_interval=20, order=1, throw=True)
    resolved = sc.with_statetime(elements_per_interval=20, order=1)
    boundaries = element_boundaries(resolved)
    assert traj.info["elements"] == len(boundaries) - 1 == 20 * (sc.pulses.count + 1)
    assert traj.info["unknowns"] == 15 * 1 * traj.info["elements"]
    assert np.array_equal(np.unique(traj.t), boundaries)  # sampled on the overridden mesh, nowhere else
    assert traj.info["settings"]["elements_per_interval"] == 20 and traj.info["settings"]["order"] == 1
    assert traj.info["quadrature_points"] == 3  # the automatic rule of the overridden order
    ref = get_solver("scipy").solve(resolved, rtol=1e-9, throw=True)
    assert np.array_equal(ref.t, traj.t) and ref.info["settings"]["rtol"] == 1e-9


def test_bad_override_is_a_scenario_error_naming_the_key():
    sc = scenario("type200-reduced-spin")
    with pytest.raises(ScenarioError, match=r"statetime\.elements_per_interval: must be >= 1"):
        get_solver("statetime").solve(sc, elements_per_interval=0)
    with pytest.raises(TypeError, match="takes no option"):
        get_solver("scipy").solve(sc, elements_per_interval=4)


def test_every_aero_model_name_has_a_model():
    from statetime.aero import MODELS
    from statetime.scenario_model import AERO_MODELS

    assert set(MODELS) == set(AERO_MODELS)


def test_formulations_are_one_registry():
    from statetime.fem.formulation import FORMULATIONS
    from statetime.scenario_model import FORMULATIONS as NAMES

    assert set(FORMULATIONS) == set(NAMES) and all(cls.name == name for name, cls in FORMULATIONS.items())
    hooks = [{k for k in vars(cls) if not k.startswith("_")} for cls in FORMULATIONS.values()]
    assert all(h == hooks[0] for h in hooks)  # each formulation states every hook itself (none inherited)


def test_linear_backends_are_one_registry_with_their_capabilities():
    from statetime.fem.linear import BACKENDS, LinearBackend
    from statetime.scenario_model import LINEAR_SOLVERS

    assert set(BACKENDS) == set(LINEAR_SOLVERS)
    for name, cls in BACKENDS.items():
        assert issubclass(cls, LinearBackend) and cls.name == name
        assert isinstance(cls.keeps_factorization, bool) and isinstance(cls.ranges, bool) and cls.bytes_per_unknown > 0
    # a capability the scenario cannot have is refused before any work, naming the key
    sc = scenario("type200-reduced-spin")
    with pytest.raises(ScenarioError, match=r"statetime\.newton: 'modified' reuses a factorisation"):
        get_solver("statetime").solve(sc, newton="modified", linear_solver="block")


def test_no_module_outside_fem_knows_a_backends_internals():
    internals = ("statetime.fem.linear", "statetime.fem.blocks", "statetime.fem.band")
    outside = {m for m in GRAPH if not m.startswith("statetime.fem")}
    assert [(m, t) for prefix in internals for m, t in importers_of(prefix, outside)] == []


def test_no_private_name_is_imported_across_modules():
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PACKAGES:
                    found += [
                        (module_name(path), node.module, a.name)
                        for a in node.names
                        if a.name.startswith("_") and not a.name.endswith("__")
                    ]  # dunders are public
    assert found == []


def test_nothing_in_the_repository_names_a_path_outside_it():
    """A clone must carry everything: code, tests, scripts and docs name no path outside the repository."""
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    shared = "shared" + "/"  # joined here, so that this file does not name them either
    patterns = (".." + "/" + shared, shared + "design", shared + "validation", "/" + "work" + "/")
    hits = []
    for name in files:
        path = ROOT / name
        if path.suffix in (".png", ".csv", ".json") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        hits += [(name, p) for p in patterns if p in text]
    assert hits == []
