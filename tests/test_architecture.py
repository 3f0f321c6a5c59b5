"""The shape of the house: import layering (docs/architecture.md), the solver registry and
its contract, and resolved settings that reach every consumer."""

from __future__ import annotations

import ast
import shutil
import sys
import tomllib

import numpy as np
import pytest
from conftest import ROOT, scenario

from statetime import ScenarioError
from statetime.sampling import element_boundaries
from statetime.solvers import BUILTIN, comparison_pairs, gate_pair, get_solver, solver_class, solver_names

sys.path.insert(0, str(ROOT / "scripts"))
from lint_imports import lint, source_folders  # noqa: E402  (the layering gate of make test)

# every module of the source tree, named as installed (pyproject.toml's package-dir mapping:
# reports/compare/metrics.py is statetime.reports.compare.metrics), since that is how the code imports it
FOLDERS = source_folders(ROOT)
MODULES = {
    f"{package}.{path.stem}" if path.stem != "__init__" else package: path
    for package, folder in FOLDERS.items()
    for path in sorted(folder.glob("*.py"))
}


def project_imports() -> dict[str, set[str]]:
    """Every project module -> the project modules it imports (module level or lazily)."""
    graph = {}
    for name, path in MODULES.items():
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
        graph[name] = targets
    return {name: {t for t in targets if t in MODULES and t != name} for name, targets in graph.items()}


GRAPH = project_imports()


def test_the_graph_sees_the_project_by_its_installed_names():
    assert {"statetime.models.rigid_body.aero", "statetime.fem.rigid_body.element", "statetime.reference.exudyn_ref",
            "statetime.reports.cli", "statetime.reports.compare.metrics"} <= set(GRAPH)  # fmt: skip
    assert "statetime.models.rigid_body.aero" in GRAPH["statetime.fem.rigid_body.element"]
    into = {p: sum(t.startswith(p + ".") for targets in GRAPH.values() for t in targets)
            for p in ("statetime.reports", "statetime.reference")}  # fmt: skip
    assert into["statetime.reports"] > 20 and into["statetime.reference"] > 0, into  # 32 and 3 today


def test_the_layering_contracts_hold():
    result = lint()
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def test_the_core_contract_names_every_module_at_the_root():
    """The core's contract lists its modules and sub-packages (import-linter cannot say 'statetime
    but not fem'); a module or package added at the root must join it, and the root stays small."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    core = next(c for c in contracts if c["name"].startswith("the core"))
    root = ROOT / "statetime"
    modules = {f"statetime.{p.stem}" for p in root.glob("*.py") if p.stem != "__init__"}
    packages = {f"statetime.{p.parent.name}" for p in root.glob("*/__init__.py") if p.parent.name != "fem"}
    assert set(core["source_modules"]) == modules | packages
    assert len(modules) <= 12, sorted(modules)  # the rooms are the sub-packages


def test_the_generic_discretisation_contract_names_every_module_of_statetime_fem():
    """Every module of statetime.fem but the rigid body's own discretisation (statetime.fem.rigid_body) is in
    the contract (so it cannot lag behind the code), which follows indirect imports too; every model's
    package and the rigid body's discretisation are forbidden to it (issue: a model is a unit)."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    generic = next(c for c in contracts if c["name"].startswith("the generic discretisation"))
    packages = {m for m in MODULES if m.startswith("statetime.models.") and MODULES[m].name == "__init__.py"}
    assert packages == {"statetime.models.rigid_body", "statetime.models.gyrostat"}
    assert set(generic["forbidden_modules"]) == packages | {"statetime.fem.rigid_body"}
    assert not generic.get("allow_indirect_imports", False)
    fem = {m for m in MODULES if m.startswith("statetime.fem.") and not m.startswith("statetime.fem.rigid_body")}
    assert set(generic["source_modules"]) == fem
    assert {"statetime.fem.solver", "statetime.fem.march", "statetime.fem.formulation"} <= fem
    # the rigid body's discretisation is the model's: it reads the rigid body (the contract has something to forbid)
    assert "statetime.models.rigid_body.state" in GRAPH["statetime.fem.rigid_body.cg"]


@pytest.mark.parametrize(
    ("module", "breach", "contract"),
    [
        ("reports/compare/metrics.py", "import statetime.reports.runner.suite", "layers"),  # comparing runs
        ("reference/scipy_ref.py", "from statetime.fem import solver", "layers"),  # a reference sees the FEM
        ("statetime/fem/mesh.py", "import statetime.reference.scipy_ref", "layers"),  # and the other way
        (
            "statetime/models/rigid_body/aero.py",
            "from statetime.reports.compare import metrics",
            "the core",
        ),  # physics reports
        ("statetime/scenario/load.py", "import statetime.fem.mesh", "the core"),  # the model knows the discretisation
        ("reports/compare/figures.py", "from statetime.fem.blocks import BlockSweep", "no module outside"),
        ("statetime/fem/newton.py", "from statetime.models.rigid_body import state", "the generic"),
        ("statetime/fem/basis.py", "import statetime.models.gyrostat.model", "the generic"),
        ("statetime/fem/march.py", "from statetime.fem.rigid_body import cg", "the generic"),  # the rigid kernels
        # a module of the core that the solver reads: the rigid body through it is an import all the same
        ("statetime/results/trajectory.py", "import statetime.models.rigid_body.state", "the generic"),
    ],
)
def test_an_injected_forbidden_import_breaks_its_contract(tmp_path, module, breach, contract):
    for folder in {path.relative_to(ROOT).parts[0] for path in FOLDERS.values()}:
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    with open(tmp_path / module, "a") as f:
        f.write(f"\n{breach}  # noqa: E402\n")
    result = lint(tmp_path)
    assert result.returncode == 1, result.stdout
    broken = result.stdout.split("Broken contracts", 1)[1]
    assert any(line.startswith(contract) for line in broken.splitlines()), broken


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
    assert solver_names()[: len(BUILTIN)] == tuple(BUILTIN)  # the built-ins first, then any plugin
    for name in solver_names():
        cls = solver_class(name)
        assert cls.name == name and cls.label and isinstance(cls.style, dict)
        assert cls.role in ("state-time", "reference")
        for option, target in cls.options.items():
            assert target is None or target.count(".") == 1, (name, option)
    assert gate_pair() == ("statetime", "scipy")
    # the pairs that the reports compare, derived from the classes' roles
    built_in = (("statetime", "scipy"), ("statetime", "exudyn"), ("statetime", "parareal"), ("exudyn", "scipy"),
                ("parareal", "scipy"))  # fmt: skip
    assert set(built_in) <= set(comparison_pairs())  # and a plugin's pairs beside them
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


def test_the_aero_sections_laws_are_the_rigid_bodys():
    """[aero] model's choices are the rigid body's laws (its section): the built-ins first, then plugins'."""
    from statetime.models.rigid_body.aero import MODELS, models
    from statetime.scenario.model import aero_models

    assert aero_models() == tuple(models()) and aero_models()[: len(MODELS)] == tuple(MODELS)


def test_formulations_are_one_registry():
    """Each registered formulation is a Formulation whose name is its key, with every hook its own
    (none left abstract: it could not be made) and every capability stated."""
    from statetime.fem.formulation import Formulation, formulation, registered
    from statetime.fem.linear import BACKENDS

    assert {"cg", "dg"} <= set(registered())  # the built-ins are registered (a third may join them)
    capabilities = [name for name, value in vars(Formulation)["__annotations__"].items() if "ClassVar" in str(value)]
    for name in registered():
        form = formulation(name)
        assert isinstance(form, Formulation) and form.name == name
        assert all(hasattr(form, c) for c in capabilities), name
        assert set(form.backends) <= set(BACKENDS) and set(form.error_constants) == set(form.orders)
        assert all(set(levels) == set(form.orders) for levels in (form.verify_levels, form.verify_quick_levels))


def test_a_third_formulation_is_one_module_and_one_registry_line(monkeypatch):
    """tests/third_formulation.py registered by one line of FORMULATIONS: the scenario takes it and
    checks its orders, the mesh, the solver, the checks and the run record read it (it is dG renamed,
    so its flight is dG's)."""
    import numpy as np

    from statetime.scenario import model

    monkeypatch.setitem(model.FORMULATIONS, "upwind", "third_formulation:Upwind")
    model.formulation.cache_clear()
    try:
        sc = scenario("torque-free-top").with_statetime(elements_per_interval=40, order=2)
        third = get_solver("statetime").solve(sc.with_statetime(formulation="upwind"), throw=True)
        dg = get_solver("statetime").solve(sc.with_statetime(formulation="dg"), throw=True)
        assert third.info["mesh"]["formulation"] == "upwind" and np.array_equal(third.omega, dg.omega)
        with pytest.raises(
            ScenarioError, match=r"statetime\.order: must be 0, 1, 2, 3 or 4, got 5 \(formulation 'upwind'"
        ):
            sc.with_statetime(formulation="upwind", order=5)
    finally:
        model.formulation.cache_clear()  # the entry goes with the monkeypatch; no instance of it stays


def test_no_module_asks_a_formulation_its_name():
    """Outside the registry (the formulations' own modules and the registry's declaration) no code
    compares a formulation's name: what differs is the formulation's attribute or method."""
    import re

    pattern = re.compile(r"""formulation\s*[!=]=\s*["']|["'](cg|dg)["']\s*[!=]=|\.formulation\s+in\s""")
    own = {"statetime.fem.cg", "statetime.fem.dg", "statetime.fem.formulation", "statetime.scenario.model"}
    hits = [(name, n) for name, path in MODULES.items() if name not in own
            for n, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]  # fmt: skip
    assert hits == []


def test_the_scipy_methods_are_the_references():
    from statetime.reference.scipy_ref import METHODS
    from statetime.scenario.model import SCIPY_METHODS

    assert set(METHODS) == set(SCIPY_METHODS)  # the scenario's choices are the integrators the reference runs


def test_linear_backends_are_one_registry_with_their_capabilities():
    from statetime.fem.linear import BACKENDS, LinearBackend
    from statetime.scenario.model import LINEAR_SOLVERS

    assert set(BACKENDS) == set(LINEAR_SOLVERS)
    for name, cls in BACKENDS.items():
        assert issubclass(cls, LinearBackend) and cls.name == name
        assert isinstance(cls.keeps_factorization, bool) and isinstance(cls.ranges, bool) and cls.bytes_per_unknown > 0
    # a capability the scenario cannot have is refused before any work, naming the key
    sc = scenario("type200-reduced-spin")
    with pytest.raises(ScenarioError, match=r"statetime\.newton: 'modified' reuses a factorisation"):
        get_solver("statetime").solve(sc, newton="modified", linear_solver="block")


def test_no_private_name_is_imported_across_modules():
    found = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "statetime":
                found += [
                    (name, node.module, a.name)
                    for a in node.names
                    if a.name.startswith("_") and not a.name.endswith("__")
                ]  # fmt: skip  (dunders are public)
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


def test_the_code_hash_covers_every_package():
    """--resume keys on the hash of the installed code: every package that holds code is in it (the
    data-only bundled scenarios aside), found on disk, not listed by hand."""
    from statetime.running.runinfo import code_packages

    packages = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert {p for p in packages if not p.startswith("statetime.scenarios")} <= set(code_packages())


def layout_constants(modules: dict[str, object]) -> list[str]:
    """Module-level constants outside ``statetime.models`` that lay out a state by hand: a slice of
    literal bounds (``X = slice(0, 3)``), a literal size (``NODE_SIZE = 15``) or a literal offset named
    after a model's field or component (``C11 = 6``). A layout is declared once, as a model's fields
    (statetime.models.base.StateLayout), and everything else derives its slots from it."""
    from statetime.models import MODELS, model_class

    names = {n.upper() for m in MODELS for f in model_class(m).state.fields for n in (f.name, *f.components)}
    found = []
    for name, path in modules.items():
        if name.startswith("statetime.models"):
            continue
        for node in ast.parse(path.read_text()).body:
            if not isinstance(node, ast.Assign | ast.AnnAssign) or node.value is None:
                continue
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            bound = [t.id for target in targets for t in ast.walk(target) if isinstance(t, ast.Name)]
            values = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
            literal = [isinstance(v, ast.Constant) and type(v.value) is int for v in values]
            calls = [n for n in ast.walk(node.value) if isinstance(n, ast.Call)]
            slices = any(getattr(n.func, "id", None) == "slice" and all(isinstance(a, ast.Constant) for a in n.args)
                         for n in calls)  # fmt: skip
            sizes = any(b.endswith("_SIZE") for b in bound) and any(literal)
            offsets = any(b.upper().rstrip("0") in names and lit for b, lit in zip(bound, literal, strict=False))
            if slices or sizes or offsets:
                found.append(f"{name}:{node.lineno}: {ast.unparse(node)[:80]}")
    return found


def test_no_state_layout_is_written_outside_the_models():
    assert layout_constants(MODULES) == []


@pytest.mark.parametrize(
    "line",
    ["Y_W = slice(15, 18)", "NODE_SIZE = 15", "C11 = 6", "X0, V0 = 0, 3", "SLOTS = {'w': slice(15, 18)}"],
)
def test_an_injected_layout_constant_is_found(tmp_path, line):
    path = tmp_path / "gauss.py"
    path.write_text((ROOT / "statetime/fem/rigid_body/gauss.py").read_text() + f"\n{line}\n")
    assert len(layout_constants({"statetime.fem.rigid_body.gauss": path})) == 1
