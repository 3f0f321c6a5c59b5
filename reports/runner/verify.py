"""Verification: refinement sweeps and observed orders of convergence.

Errors are measured at element boundaries (nodal order) against a tight SciPy solution of
the same model, on :func:`statetime.studies.order_study`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from statetime.reports.compare.metrics import NODAL_QUANTITIES as QUANTITIES
from statetime.reports.compare.metrics import error_statistics

from statetime.sampling import element_boundaries
from statetime.scenario import with_settings
from statetime.solvers import get_solver
from statetime.studies import STUDY_NEWTON_TOL, STUDY_RTOL, order_study


def nodal_errors(trajectory, reference) -> dict[str, float]:
    """Max errors over the sampled rows (the element boundaries): position (m), recovered
    velocity (m/s), rotation (rad) and recovered angular rate (rad/s)."""
    return {name: stats["max_abs"] for name, stats in error_statistics(trajectory, reference, QUANTITIES).items()}


@dataclass(frozen=True)
class Sweep:
    order: int
    kinematics: str
    linearization: str
    reference: str  # the reference's aerodynamic linearisation
    elements: list[int]
    h: list[float]
    errors: dict[str, list[float]]

    def observed_orders(self) -> dict[str, float]:
        """Least-squares slope of log error against log h over the sweep."""
        logh = np.log(self.h)
        return {q: float(np.polyfit(logh, np.log(self.errors[q]), 1)[0]) for q in QUANTITIES}

    def last_orders(self) -> dict[str, float]:
        """Order from the two finest levels."""
        r = self.h[-2] / self.h[-1]
        return {q: float(np.log(self.errors[q][-2] / self.errors[q][-1]) / np.log(r)) for q in QUANTITIES}


def refinement_sweep(order: int, elements: list[int], *, kinematics: str = "galerkin", linearization: str = "exact",
                     reference: str | None = None, scenario=None) -> Sweep:  # fmt: skip
    """Solve the study problem (or ``scenario``, a user's own, with its own kinematics and
    aerodynamics) on ``elements`` (per interval) and measure nodal errors against SciPy solving
    it with aerodynamics ``reference`` (default: the same linearisation as the state-time solve)
    at the study's tight tolerances."""
    errors = {q: [] for q in QUANTITIES}
    h = []
    if scenario is not None:
        kinematics, linearization = scenario.statetime.kinematics, scenario.aero.linearization

    def problem(lin: str, epi: int):
        if scenario is None:
            return order_study(lin, kinematics, order, epi)
        tight = with_settings(scenario, {"aero.linearization": lin, "reference.scipy_rtol": STUDY_RTOL,
                                         "statetime.newton_tol": STUDY_NEWTON_TOL}, origin="verify")  # fmt: skip
        return tight.with_statetime(order=order, elements_per_interval=epi)

    for epi in elements:
        sc = problem(linearization, epi)
        st = get_solver("statetime").solve(sc, throw=True)
        ref = get_solver("scipy").solve(problem(reference or linearization, epi), throw=True)
        for q, value in nodal_errors(st, ref).items():
            errors[q].append(value)
        h.append(float(np.max(np.diff(element_boundaries(sc)))))
    return Sweep(order, kinematics, linearization, reference or linearization, list(elements), h, errors)


# Levels chosen so that the finest errors stay well above the reference's error floor.
DEFAULT_LEVELS = {1: [8, 16, 32, 64], 2: [2, 4, 8, 16], 3: [1, 2, 4, 8]}
QUICK_LEVELS = {1: [16, 32, 64], 2: [4, 8, 16], 3: [2, 4, 8]}


def run_verification(out, *, quick: bool = False, scenario=None, orders=(1, 2, 3), levels=None) -> int:
    """The observed orders of the study problem (every order, both kinematics, both linearisations),
    or of ``scenario`` (a user's own) at ``orders`` on ``levels`` (elements per interval; default
    the study's levels per order); writes orders.csv, the figure and the page into ``out``."""
    from statetime.reports.compare.verify_report import write_verification_report

    from statetime.outputs import prepare_folder

    out = prepare_folder(out)  # a bad --out is bad input before any solving
    if scenario is not None:
        sweeps = [refinement_sweep(k, levels or DEFAULT_LEVELS[k], scenario=scenario) for k in orders]
        write_verification_report(sweeps, out)
        for s in sweeps:
            print(
                f"k = {s.order}: observed orders " + ", ".join(f"{q} {v:.2f}" for q, v in s.observed_orders().items())
            )
        return 0
    levels = QUICK_LEVELS if quick else DEFAULT_LEVELS
    sweeps = []
    for kinematics in ("galerkin", "paper"):
        for order in (1, 2, 3):
            sweeps.append(refinement_sweep(order, levels[order], kinematics=kinematics))
    sweeps.append(refinement_sweep(2, levels[2], linearization="sliding"))
    sweeps.append(refinement_sweep(2, levels[2], linearization="sliding", reference="exact"))
    write_verification_report(sweeps, out)
    return 0
