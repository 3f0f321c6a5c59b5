"""The verification report: observed-order table and log-log error figure."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from statetime.reports.compare.figures import save_figure  # noqa: E402
from statetime.reports.compare.page import Figure, Heading, Page, Paragraph, Table  # noqa: E402
from statetime.reports.compare.render import write_page  # noqa: E402
from statetime.running.outputs import write_csv_atomic  # noqa: E402
from statetime.scenario.model import formulation as model_formulation  # noqa: E402


def formulation(sweep):
    """The discretisation a sweep solved: its formulation as its model has it (the generic ones for a
    model of one's own)."""
    return model_formulation(sweep.formulation, sweep.model)


def expected_order(sweep, quantity: str) -> float | None:
    """The order the theory predicts for a quantity (None: no convergence expected): cG(k) 2k at
    the nodes; dG(k) 2k + 1 at the nodes (the element ends) and k + 1 between them."""
    if sweep.linearization != sweep.reference:
        return None  # converges to the linearisation error, not to zero
    return formulation(sweep).expected_order(sweep, quantity)


def order_table(sweeps) -> pd.DataFrame:
    rows = []
    for s in sweeps:
        fit, last = s.observed_orders(), s.last_orders()
        for q in s.quantities:
            rows.append({"formulation": s.formulation, "where": s.where, "kinematics": s.kinematics,
                         "aero": s.linearization, "reference": s.reference, "order_k": s.order, "quantity": q,
                         "elements_per_interval": s.elements,
                         "errors": [float(e) for e in s.errors[q]], "observed_fit": round(fit[q], 2),
                         "observed_finest": round(last[q], 2), "expected": expected_order(s, q)})  # fmt: skip
    return pd.DataFrame(rows)


def write_verification_report(sweeps, out) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = order_table(sweeps)
    write_csv_atomic(out / "orders.csv", table)
    quantities = list(dict.fromkeys(q for s in sweeps for q in s.quantities))
    rows = (len(quantities) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(10, 4 * rows), squeeze=False)
    for ax in axes.ravel()[len(quantities) :]:
        ax.set_visible(False)
    for ax, q in zip(axes.ravel(), quantities, strict=False):
        for s in (s for s in sweeps if q in s.errors):
            form = formulation(s)
            style = form.style.get(s.kinematics) or form.style[s.where]
            label = form.verify_label(s) + ("" if s.linearization == "exact" else f" {s.linearization}")
            if s.reference != s.linearization:
                label += f" vs {s.reference}"
            ax.loglog(s.h, s.errors[q], style, ms=3, label=label)
        ax.set(title=f"{q} error", xlabel="element length h [s]", ylabel="max error")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7)
    figure = save_figure(fig, out / "orders.png")
    pivot = table.pivot_table(index=["formulation", "where", "kinematics", "aero", "reference", "order_k"],
                              columns="quantity",
                              values="observed_fit", aggfunc="first").reset_index()  # fmt: skip
    own = {s.model for s in sweeps} != {"rigid_body"}
    problem = ("the scenario given" if own else "the study problem (a reduced-spin lightcraft with aerodynamics, "
               "three pulses, coning; 0.2 s)")  # fmt: skip
    blocks = (
        Paragraph.of(f"Refinement sweeps on {problem}. Errors are nodal (element boundaries) against SciPy DOP853 "
                     "at rtol 1e-13; cG velocities and rates are the flux-recovered values, dG's its own unknowns. dG "
                     "sweeps are measured at the nodes and at the element midpoints ('interior'). Orders are "
                     "least-squares slopes."),
        Heading(2, "Observed orders"),
        Table.of(tuple(pivot.columns), pivot.values.tolist()),
        Heading(2, "All levels"),
        Table.of(("formulation", "where", "kinematics", "aero", "reference", "k", "quantity",
                  "elements per interval", "errors", "fit", "finest", "expected"), table.values.tolist()),
        Figure(figure, "Nodal errors against element length (log-log)"),
    )  # fmt: skip
    write_page(out, "verification", Page("statetime verification: observed orders of convergence", blocks))
    print(pivot.to_string(index=False))
    print(f"wrote {out / 'verification.html'}")
    return out
