"""The package as a user installs it: a wheel built from the checkout, installed into a fresh
virtual environment outside it, imports only the ``statetime`` namespace and runs a bundled
scenario by name."""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

from conftest import ROOT


def run(*args, cwd, **kwargs):
    proc = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, **kwargs)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_a_wheel_installed_outside_the_checkout_runs_a_bundled_scenario(tmp_path):
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp_path / "dist", ROOT, cwd=tmp_path)
    (wheel,) = (tmp_path / "dist").glob("statetime-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
    assert {name.split("/")[0] for name in names} == {"statetime", wheel.name.split("-")[0] + "-" +
                                                      wheel.name.split("-")[1] + ".dist-info"}  # fmt: skip
    assert (
        "statetime/scenarios/type200-3s.toml" in names and "statetime/scenarios/scale/type200-15s-pulses.csv" in names
    )
    assert "statetime/reference/exudyn_ref.py" in names and "statetime/reports/cli.py" in names
    assert "statetime/py.typed" in names

    env_dir = tmp_path / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", env_dir, cwd=tmp_path)
    python = env_dir / "bin" / "python"
    site = run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp_path).strip()
    # the numerical dependencies come from this environment (no network install in a test);
    # statetime itself only from the wheel
    (Path(site) / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel, cwd=tmp_path)

    work = tmp_path / "elsewhere"
    work.mkdir()
    probe = ("import json, sys, statetime, statetime.fem.solver, statetime.reference.exudyn_ref, "
             "statetime.reports.cli; from statetime.scenario.load import bundled_scenarios; "
             "print(json.dumps({'file': statetime.__file__, 'scenarios': str(bundled_scenarios()), "
             "'top': sorted(m for m in sys.modules if m in ('reference', 'reports', 'scenarios'))}))")  # fmt: skip
    facts = json.loads(run(python, "-c", probe, cwd=work))
    assert facts["file"].startswith(site) and facts["scenarios"].startswith(site) and facts["top"] == []
    out = run(env_dir / "bin" / "statetime", "run", "type200-reduced-spin", "--solver", "scipy", "--out", "run",
              cwd=work)  # fmt: skip
    assert "converged" in out and (work / "run" / "trajectory.csv").is_file()
    assert json.loads((work / "run" / "run.json").read_text())["status"] == "converged"
