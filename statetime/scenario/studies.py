"""Study problems for verification: small, fully coupled scenarios that refinement sweeps
solve at many mesh sizes (``statetime verify`` and the order-of-convergence tests)."""

from __future__ import annotations

from statetime.scenario.load import Scenario, scenario_from_dict

STUDY_RTOL = 1e-13  # SciPy tolerance of the study's reference (the error floor of a sweep)
STUDY_NEWTON_TOL = 1e-13  # tighter than the default so that Newton is not the error floor


def order_study(linearization: str = "exact", kinematics: str = "galerkin", order: int = 2,
                elements_per_interval: int = 4, formulation: str = "cg") -> Scenario:  # fmt: skip
    """A reduced-spin lightcraft with aerodynamics, initial coning and forward speed over
    0.2 s, pulses at 0.05, 0.10 and 0.15 s (four equal intervals)."""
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
                "formulation": formulation,
                "order": order,
                "elements_per_interval": elements_per_interval,
                "kinematics": kinematics,
                "newton_tol": STUDY_NEWTON_TOL,
            },
            "reference": {"scipy_rtol": STUDY_RTOL},
        },
        source="<order-study>",
    )
