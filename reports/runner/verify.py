"""Verification: refinement sweeps and observed orders of convergence.

Errors are measured at element boundaries (nodal order) against a tight SciPy solution of
the same model, on :func:`statetime.scenario.studies.order_study`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from statetime.fem.formulation import formulation, registered
from statetime.models import DEFAULT, model_class
from statetime.reports.compare.metrics import error_series, error_statistics, measures
from statetime.sampling import element_boundaries
from statetime.scenario.load import with_settings
from statetime.scenario.studies import STUDY_NEWTON_TOL, STUDY_RTOL, order_study
from statetime.solvers import get_solver

PAPER = "cg"  # the seed paper's formulation, whose sliding linearisation the study measures too


def nodal_errors(trajectory, reference) -> dict[str, float]:
    """Max errors over the sampled rows (the element boundaries) of the model's nodal quantities: the
    rigid body's position (m), velocity (m/s; cG: recovered), rotation (rad) and angular rate (rad/s;
    cG: recovered); another model's fields."""
    quantities = measures(trajectory.model).nodal
    return {name: stats["max_abs"] for name, stats in error_statistics(trajectory, reference, quantities).items()}


def interior_errors(trajectory, reference, boundaries) -> dict[str, float]:
    """Max errors over the sampled rows that are not element boundaries (the element midpoints of
    a grid of spacing h / 2): the element polynomials themselves, between the nodes."""
    inside = np.min(np.abs(trajectory.t[:, None] - boundaries[None, :]), axis=1) > 1e-9 * boundaries[-1]
    quantities = measures(trajectory.model).nodal
    return {name: float(np.max(np.abs(err[inside])))
            for name, (err, _) in error_series(trajectory, reference, quantities).items()}  # fmt: skip


@dataclass(frozen=True)
class Sweep:
    order: int
    kinematics: str
    linearization: str
    reference: str  # the reference's aerodynamic linearisation
    elements: list[int]
    h: list[float]
    errors: dict[str, list[float]]
    formulation: str = "cg"
    where: str = "nodes"  # "nodes": element boundaries; "interior": element midpoints
    model: str = DEFAULT  # the model solved (its quantities are the keys of errors)

    @property
    def quantities(self) -> tuple[str, ...]:
        return tuple(self.errors)

    def observed_orders(self) -> dict[str, float]:
        """Least-squares slope of log error against log h over the sweep (NaN for a quantity with a zero
        error on a level: a field both solutions carry exactly has no order to observe)."""
        logh = np.log(self.h)
        return {q: float(np.polyfit(logh, np.log(e), 1)[0]) if min(e) > 0 else float("nan")
                for q, e in self.errors.items()}  # fmt: skip

    def last_orders(self) -> dict[str, float]:
        """Order from the two finest levels (NaN where either error is zero)."""
        r = self.h[-2] / self.h[-1]
        return {q: float(np.log(e[-2] / e[-1]) / np.log(r)) if min(e[-2:]) > 0 else float("nan")
                for q, e in self.errors.items()}  # fmt: skip


def refinement_sweep(order: int, elements: list[int], *, kinematics: str = "galerkin", linearization: str = "exact",
                     reference: str | None = None, scenario=None, formulation: str = "cg",
                     where: str = "nodes") -> Sweep:  # fmt: skip
    """Solve the study problem (or ``scenario``, a user's own, with its own formulation, kinematics
    and aerodynamics) on ``elements`` (per interval) and measure errors against SciPy solving it
    with aerodynamics ``reference`` (default: the same linearisation as the state-time solve) at
    the study's tight tolerances: at the element boundaries (``where = "nodes"``) or at the element
    midpoints (``"interior"``)."""
    model = scenario.model if scenario is not None else DEFAULT
    errors = {q: [] for q in measures(model).nodal}
    h = []
    if scenario is not None:
        kinematics, linearization = scenario.statetime.kinematics, scenario.aero.linearization
        formulation = scenario.statetime.formulation

    def problem(lin: str, epi: int):
        if scenario is None:
            sc = order_study(lin, kinematics, order, epi, formulation)
        else:
            tight = {"reference.scipy_rtol": STUDY_RTOL, "statetime.newton_tol": STUDY_NEWTON_TOL}
            if "aero" in model_class(scenario.model).sections:  # a rigid body's aerodynamic linearisation
                tight["aero.linearization"] = lin
            tight = with_settings(scenario, tight, origin="verify")
            sc = tight.with_statetime(order=order, elements_per_interval=epi)
        if where == "interior":
            half = float(np.min(np.diff(element_boundaries(sc)))) / 2
            sc = with_settings(sc, {"output.sample": half}, origin="verify")
        return sc

    for epi in elements:
        sc = problem(linearization, epi)
        st = get_solver("statetime").solve(sc, throw=True)
        ref = get_solver("scipy").solve(problem(reference or linearization, epi), throw=True)
        bounds = element_boundaries(sc)
        found = nodal_errors(st, ref) if where == "nodes" else interior_errors(st, ref, bounds)
        for q, value in found.items():
            errors[q].append(value)
        h.append(float(np.max(np.diff(bounds))))
    return Sweep(order, kinematics, linearization, reference or linearization, list(elements), h, errors,
                 formulation, where, model)  # fmt: skip


QUICK_LEVELS, LEVELS = 3, 4  # refinement levels of a user's scenario (--quick, or not), as the study's
LEVEL_DOUBLINGS = 24  # the most doublings of the elements per interval sought for a resolved coarsest level


def own_levels(scenario, order: int, levels: list[int] | None, count: int) -> list[int]:
    """The refinement levels (elements per interval) of a user's ``scenario`` at ``order``: those of
    ``levels`` that a state-time run would call resolved (the rest dropped, said), or, without
    ``levels``, ``count`` doublings from the coarsest resolved one (the study's levels are the study
    problem's: a flight of one's own may need many more elements before its rotation is carried).
    Raises UsageError when fewer than two levels remain."""
    from statetime.errors import UsageError
    from statetime.results.checks import predicted_unresolved

    def resolved(epi: int) -> bool:
        return predicted_unresolved(scenario.with_statetime(order=order, elements_per_interval=epi)) is None

    if levels:
        kept = [epi for epi in levels if resolved(epi)]
        if len(kept) < len(levels):
            print(f"k = {order}: levels {sorted(set(levels) - set(kept))} do not resolve the rotation: left out")
    else:
        epi = 1
        while not resolved(epi) and epi < 2**LEVEL_DOUBLINGS:
            epi *= 2
        kept = [epi * 2**i for i in range(count)]
    if len(kept) < 2:
        raise UsageError(f"verify: k = {order} needs two levels that resolve the rotation, got {kept}: give finer "
                         "--elements")  # fmt: skip
    return kept


def run_verification(out, *, quick: bool = False, scenario=None, orders=(1, 2, 3), levels=None) -> int:
    """The observed orders of the study problem (cG: every order, both kinematics, both linearisations;
    dG: k = 0-3 at the nodes and at the element midpoints), or of ``scenario`` (a user's own) at
    ``orders`` on ``levels`` (elements per interval; default the study's levels per order); writes
    orders.csv, the figure and the page into ``out``."""
    from statetime.reports.compare.verify_report import write_verification_report
    from statetime.running.outputs import prepare_folder

    out = prepare_folder(out)  # a bad --out is bad input before any solving
    if scenario is not None:
        count = len(formulation(scenario.statetime.formulation).verify_quick_levels[2 if quick else 1]) + (
            0 if quick else 1
        )
        sweeps = [refinement_sweep(k, own_levels(scenario, k, levels, count), scenario=scenario) for k in orders]
        write_verification_report(sweeps, out)
        for s in sweeps:
            print(
                f"k = {s.order}: observed orders " + ", ".join(f"{q} {v:.2f}" for q, v in s.observed_orders().items())
            )
        return 0
    sweeps = []
    for name in registered():  # every formulation, every order: at the nodes (and between them, where
        form = formulation(name)  # its interpolant has an order of its own), in each of its kinematics
        levels = form.verify_quick_levels if quick else form.verify_levels
        for kinematics in form.kinematics or ("galerkin",):
            for order in form.orders:
                for where in form.verify_where:
                    sweeps.append(refinement_sweep(order, levels[order], kinematics=kinematics, formulation=name,
                                                   where=where))  # fmt: skip
        if name == PAPER:  # the paper's sliding linearisation: against its own limit and the exact law
            sweeps.append(refinement_sweep(2, levels[2], linearization="sliding"))
            sweeps.append(refinement_sweep(2, levels[2], linearization="sliding", reference="exact"))
    write_verification_report(sweeps, out)
    return 0
