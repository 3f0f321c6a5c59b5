"""Verification: refinement sweeps and observed orders of convergence.

Errors are measured at element boundaries (nodal order) against a tight SciPy solution of
the same model. The study problem is small and fully coupled: a reduced-spin lightcraft
with aerodynamics, three pulses, initial coning and forward speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from statetime.scenario import scenario_from_dict

STUDY_RTOL = 1e-13  # SciPy tolerance of the study's reference (the error floor)
STUDY_NEWTON_TOL = 1e-13  # tighter than the default so that Newton is not the error floor
QUANTITIES = ("position", "velocity", "attitude", "angular_rate")


def study_scenario(linearization: str = "exact", kinematics: str = "galerkin", order: int = 2, epi: int = 4):
    """The refinement-study problem (0.2 s, pulses at 0.05, 0.10, 0.15 s)."""
    return scenario_from_dict(
        {
            "name": "order-study",
            "duration": 0.2,
            "craft": {"mass": 0.051, "inertia": [1.3e-4, 8.5e-5, 8.5e-5], "spin_rate": 20.0},
            "aero": {
                "model": "paper",
                "linearization": linearization,
                "lift": [0.6, -0.6, 0.0],
                "drag": [0.35, 0.1, 0.15],
                "moment": [0.05, -0.05, 0.0],
            },  # fmt: skip
            "initial": {"velocity": [6.0, 0.5, 0.0], "tilt_deg": 8.0, "angular_velocity": [0.5, 3.0, -2.0]},
            "pulses": {
                "times": [0.05, 0.1, 0.15],
                "linear_impulse": [0.03, 0.0015, 0.0],
                "angular_impulse": [0.0, 0.0, 3.0e-5],
            },  # fmt: skip
            "statetime": {
                "order": order,
                "elements_per_interval": epi,
                "kinematics": kinematics,
                "newton_tol": STUDY_NEWTON_TOL,
            },
            "reference": {"scipy_rtol": STUDY_RTOL},
        },
        source="<order-study>",
    )


def nodal_errors(trajectory, reference) -> dict[str, float]:
    """Max errors over the sampled rows: position (m), recovered velocity (m/s),
    attitude (max |C - C_ref|) and recovered angular rate (rad/s)."""
    return {
        "position": float(np.max(np.abs(trajectory.x - reference.x))),
        "velocity": float(np.max(np.abs(trajectory.v - reference.v))),
        "attitude": float(np.max(np.abs(trajectory.dcm - reference.dcm))),
        "angular_rate": float(np.max(np.abs(trajectory.omega - reference.omega))),
    }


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
                     reference: str | None = None) -> Sweep:  # fmt: skip
    """Solve the study problem on ``elements`` (per interval) and measure nodal errors
    against SciPy solving the study problem with aerodynamics ``reference`` (default: the
    same linearisation as the state-time solve)."""
    from reference.scipy_ref import solve as solve_scipy
    from statetime.fem.solver import solve

    errors = {q: [] for q in QUANTITIES}
    h = []
    for epi in elements:
        sc = study_scenario(linearization, kinematics, order, epi)
        st = solve(sc, throw=True)
        ref = solve_scipy(study_scenario(reference or linearization, kinematics, order, epi), throw=True)
        for q, value in nodal_errors(st, ref).items():
            errors[q].append(value)
        h.append(0.05 / epi)
    return Sweep(order, kinematics, linearization, reference or linearization, list(elements), h, errors)


# Levels chosen so that the finest errors stay well above the reference's error floor.
DEFAULT_LEVELS = {1: [8, 16, 32, 64], 2: [2, 4, 8, 16], 3: [1, 2, 4, 8]}
QUICK_LEVELS = {1: [16, 32, 64], 2: [4, 8, 16], 3: [2, 4, 8]}


def run_verification(out, *, quick: bool = False) -> int:
    from reports.verify_report import write_verification_report

    levels = QUICK_LEVELS if quick else DEFAULT_LEVELS
    sweeps = []
    for kinematics in ("galerkin", "paper"):
        for order in (1, 2, 3):
            sweeps.append(refinement_sweep(order, levels[order], kinematics=kinematics))
    sweeps.append(refinement_sweep(2, levels[2], linearization="sliding"))
    sweeps.append(refinement_sweep(2, levels[2], linearization="sliding", reference="exact"))
    write_verification_report(sweeps, out)
    return 0
