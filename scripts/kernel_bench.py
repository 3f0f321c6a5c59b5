"""Per-element cost of the compiled element kernels: residual and residual + Jacobian, microseconds
per element, the fastest of 30 calls on a batch of 1024 elements of type200-3s (cG(2), cG(3), dG(2),
and cG(2) with the sliding linearisation), from the closed-form guess. Prints one JSON line.

    .venv/bin/python scripts/kernel_bench.py

Run it interleaved with another checkout's copy (PYTHONPATH=OTHER/ .venv/bin/python ...) to compare
two versions of the kernels on one machine.
"""

from __future__ import annotations

import json
import time

import statetime
from statetime.fem import assembly
from statetime.fem.rigid_body.problem import Problem
from statetime.fem.solver import initial_guess

CASES = {
    "cg2": ("type200-3s", {}),
    "cg3": ("type200-3s", {"order": 3}),
    "dg2": ("type200-3s", {"formulation": "dg", "order": 2}),
    "cg2-sliding": ("type200-3s-sliding", {}),
}
BATCH, REPEATS = 1024, 30


def main() -> None:
    out = {}
    for tag, (name, settings) in CASES.items():
        sc = statetime.load_scenario(name).with_statetime(**settings)
        problem = Problem.from_scenario(sc)
        nodal = assembly.nodal_values(problem, initial_guess(sc, problem))
        model = problem.aero(1.0)
        points = assembly.interval_expansions(problem, model, nodal)
        form, elements = problem.formulation, slice(0, BATCH)
        for jacobian in (True, False):
            form.element_terms(problem, model, nodal, points, elements, jacobian=jacobian)  # compiled or loaded
            best = float("inf")
            for _ in range(REPEATS):
                started = time.perf_counter()
                form.element_terms(problem, model, nodal, points, elements, jacobian=jacobian)
                best = min(best, time.perf_counter() - started)
            out[f"{tag}:{'jacobian' if jacobian else 'residual'}_us"] = round(best * 1e6 / BATCH, 3)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
