"""The examples run as a user runs them: the quick-start script, and the notebook top to bottom
in a real Jupyter kernel."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_the_quickstart_script_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path / "h.png")],
                          capture_output=True, text=True, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "height" in proc.stdout and (tmp_path / "h.png").stat().st_size > 1000


def test_the_notebook_runs_top_to_bottom(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    notebook = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    source = "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "code")
    assert all(use in source for use in (".at(", "events=", "statetime.sweep("))  # what a solve_ivp user looks for
    NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the plot was drawn inline


def test_the_scenario_reference_names_every_key_the_bundled_files_use():
    import tomllib

    from statetime.scenario.schema import key_reference

    documented = {row["key"] for row in key_reference()}
    used = set()
    for path in (ROOT / "scenarios").rglob("*.toml"):
        for name, value in tomllib.loads(path.read_text()).items():
            used |= {f"{name}.{k}" for k in value} if isinstance(value, dict) else {name}
    assert used <= documented, used - documented
    assert {"statetime.order", "aero.table", "pulses.start", "initial.tilt_deg", "limits.wall_time"} <= documented
