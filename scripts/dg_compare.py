"""cG against dG in time on the same flights: long-time drift of the invariants, and what a
coarse mesh makes of the precession (the numbers of the dG issue's closing note).

    .venv/bin/python scripts/dg_compare.py drift [--times 50]
    .venv/bin/python scripts/dg_compare.py coarse
    .venv/bin/python scripts/dg_compare.py offset

``drift``: the torque-free top and the NESC brick flown ``--times`` times their duration on their
own element length, marched (the same discrete solution as the whole flight), with cG(2) and
dG(1..3): the largest relative drift of the rotational energy and of |h| (both invariants of the
torque-free motion), the largest orthogonality defect |C^T C - I|, and the rate error against SciPy
at rtol 1e-12. ``coarse``: type200-3s on coarse meshes with cG(2) and dG(1, 2): what the checks say
(status), and what the unchecked solution would have said (height and rate errors against SciPy,
and the transverse rate's amplitude at 3 s against SciPy's: dG damps, cG keeps the amplitude).
``offset``: what a pulse inside an element costs against a pulse on a boundary (``pulse_offset``):
the observed nodal orders of the study problem (dG(1..3)) and type200-3s's errors (dG(3), 96).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from statetime.errors import StatetimeError
from statetime.fem.solver import sample, solve_nodal
from statetime.models.frames import orthogonality_defect
from statetime.sampling import sample_grid
from statetime.scenario.load import load_scenario, scenario_path
from statetime.solvers import get_solver


def rotational_invariants(scenario, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotational energy (J) and |h| (kg m^2/s) per row from the despun rates omega (n, 3): the body
    turns at omega + spin_rate d1, h = I omega + I1 spin_rate d1."""
    inertia = np.asarray(scenario.craft.inertia, dtype=float)
    body = omega.copy()
    body[:, 0] += scenario.craft.spin_rate
    return 0.5 * np.sum(inertia * body**2, axis=1), np.linalg.norm(inertia * body, axis=1)


def solved_states(scenario):
    """The state-time solution sampled on the scenario's grid, unchecked, and the solve's wall time."""
    started = time.perf_counter()
    info: dict = {}
    solution = solve_nodal(scenario, info=info)
    wall = time.perf_counter() - started
    t, side = sample_grid(scenario)
    return sample(solution, t, side), wall, info


def drift(times: float) -> None:
    print(f"{'flight':28s} {'method':10s} {'unknowns':>9s} {'wall s':>7s} {'energy drift':>12s} "
          f"{'|h| drift':>10s} {'orth defect':>11s} {'rate err':>9s}")  # fmt: skip
    for name in ("torque-free-top", "tumbling-brick"):
        base = load_scenario(scenario_path(name))
        epi = int(round(base.statetime.elements_per_interval * times))
        long = dataclasses.replace(base, duration=base.duration * times)
        long = dataclasses.replace(long, output=dataclasses.replace(long.output, sample="nodes"))
        ref = get_solver("scipy").solve(long.with_statetime(elements_per_interval=epi), rtol=1e-12, throw=True)
        for formulation, order in (("cg", 2), ("dg", 1), ("dg", 2), ("dg", 3)):
            sc = long.with_statetime(formulation=formulation, order=order, elements_per_interval=epi,
                                     strategy="sweep")  # fmt: skip
            try:
                states, wall, _ = solved_states(sc)
            except StatetimeError as error:  # a failed solve is reported as failed
                print(f"{name + f' x{times:g}':28s} {formulation}({order})     failed: {error}", flush=True)
                continue
            energy, momentum = rotational_invariants(sc, states.omega)
            e_drift = float(np.max(np.abs(energy / energy[0] - 1)))
            h_drift = float(np.max(np.abs(momentum / momentum[0] - 1)))
            defect = float(np.max(orthogonality_defect(states.dcm)))
            rate = float(np.max(np.linalg.norm(states.omega - ref.omega, axis=1)))
            unknowns = (18 * (order + 1) if formulation == "dg" else 15 * order) * epi
            print(f"{name + f' x{times:g} ({long.duration:g} s)':28s} {formulation}({order})     {unknowns:9d} "
                  f"{wall:7.2f} {e_drift:12.2e} {h_drift:10.2e} {defect:11.2e} {rate:9.2e}", flush=True)  # fmt: skip


def coarse() -> None:
    base = load_scenario(scenario_path("type200-3s"))
    print(f"{'method':8s} {'per int.':>8s} {'status':>11s} {'height err':>10s} {'rate err':>9s} "
          f"{'transverse at 3 s / SciPy':>26s}  message")  # fmt: skip
    for formulation, order, levels in (("cg", 2, (24, 48, 96, 192)), ("dg", 1, (96, 192, 384, 768)),
                                       ("dg", 2, (24, 48, 96, 192))):  # fmt: skip
        for epi in levels:
            sc = base.with_statetime(formulation=formulation, order=order, elements_per_interval=epi)
            ref = get_solver("scipy").solve(sc, rtol=1e-12, throw=True)
            checked = get_solver("statetime").solve(sc.with_statetime(strategy="sweep"))
            states, _, _ = solved_states(sc.with_statetime(strategy="sweep"))
            height = float(np.max(np.abs(states.x[:, 0] - ref.x[:, 0])))
            rate = float(np.max(np.linalg.norm(states.omega - ref.omega, axis=1)))
            amplitude = float(np.linalg.norm(states.omega[-1, 1:]) / np.linalg.norm(ref.omega[-1, 1:]))
            print(f"{formulation}({order})   {epi:8d} {checked.status:>11s} {height:10.2e} {rate:9.2e} "
                  f"{amplitude:26.4f}  {checked.message[:90]}", flush=True)  # fmt: skip


def offset() -> None:
    from statetime.fem.formulation import formulation
    from statetime.reports.runner.verify import refinement_sweep

    DG_LEVELS = formulation("dg").verify_levels
    from statetime.scenario.studies import order_study

    for order in (1, 2, 3):
        for theta in (0.0, 0.25, 0.5):
            study = order_study("exact", "galerkin", order, 4, "dg").with_statetime(pulse_offset=theta)
            sweep = refinement_sweep(order, DG_LEVELS[order], scenario=study)
            fit = ", ".join(f"{q} {v:.2f}" for q, v in sweep.observed_orders().items())
            finest = ", ".join(f"{q} {v[-1]:.2e}" for q, v in sweep.errors.items())
            print(f"study dg({order}) pulse_offset {theta:4.2f}: orders {fit}; finest {finest}", flush=True)
    base = load_scenario(scenario_path("type200-3s"))
    for theta in (0.0, 0.25, 0.5, 0.75):
        sc = base.with_statetime(formulation="dg", order=3, elements_per_interval=96, pulse_offset=theta,
                                 strategy="sweep")  # fmt: skip
        ref = get_solver("scipy").solve(sc, rtol=1e-12, throw=True)
        st = get_solver("statetime").solve(sc)
        states, wall, _ = solved_states(sc)
        height = float(np.max(np.abs(states.x[:, 0] - ref.x[:, 0])))
        rate = float(np.max(np.linalg.norm(states.omega - ref.omega, axis=1)))
        speed = float(np.max(np.linalg.norm(states.v - ref.v, axis=1)))
        print(f"type200-3s dg(3) 96 pulse_offset {theta:4.2f}: {st.status}, height {height:.2e} m, velocity "
              f"{speed:.2e} m/s, rate {rate:.2e} rad/s, {wall:.2f} s", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("study", choices=("drift", "coarse", "offset"))
    parser.add_argument("--times", type=float, default=50.0, help="drift: flights this many times as long")
    args = parser.parse_args()
    {"drift": lambda: drift(args.times), "coarse": coarse, "offset": offset}[args.study]()


if __name__ == "__main__":
    main()
