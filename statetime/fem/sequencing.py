"""Mesh sequencing: the whole flight solved on coarser meshes first, each solution the next
mesh's initial guess (``[statetime] mesh_sequence``).

The continuation over the aerodynamic scale runs on the coarsest mesh only, where a Newton
iteration costs a fraction of the fine one's; every finer mesh starts from the coarser
solution's interpolant and needs one Newton stage at full aerodynamics. The interpolant of a
degree-k solution on elements of length H is within O(H^(k+1)) of the fine solution, well
inside Newton's quadratic basin, so that stage takes two or three iterations where the
closed-form guess takes three stages of 2-6 iterations.

A coarser mesh's solution is only the next mesh's guess, so it is solved to
:data:`SEQUENCE_TOL`, not to newton_tol, and its last stage is not polished: the next mesh
starts 1e-4 .. 1e-3 (scaled residual) away from its own solution for the meshes' difference
alone, and a coarser solution closer than that buys it nothing.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from numpy.typing import NDArray

from statetime.errors import ConvergenceError
from statetime.fem.basis import lagrange
from statetime.fem.continuation import continuation
from statetime.fem.mesh import TemporalMesh

# A coarser mesh's Newton tolerance (scaled residual; newton_tol where that is looser). The 15 s
# flight (cG(3) 90, mesh_sequence [6, 18]) starts its fine mesh at 4.1e-4 whatever the coarser
# meshes' tolerance; at 1e-6 (and no polish) they take 7 and 1 iterations where they took 13 and 3,
# the fine stage the same 3, and the solution moves by 4e-12 m.
SEQUENCE_TOL = 1e-6


def prolong(coarse: TemporalMesh, nodal: NDArray, fine: TemporalMesh) -> NDArray:
    """The coarse cG solution's interpolant at the fine mesh's nodes (dG:
    :func:`statetime.fem.dg.prolong`).

    Parameters
    ----------
    coarse : TemporalMesh - the mesh of ``nodal``.
    nodal : ndarray, shape (N_coarse + 1, 15) - nodal values (x, q, C) on ``coarse``.
    fine : TemporalMesh - a mesh of the same flight (same pulses; any order and element count).

    Returns
    -------
    ndarray, shape (N_fine + 1, 15) - the interpolant's values at the fine node times. x, q and
    C are continuous in time (the pulses jump their derivatives only), so the nodes on pulse
    boundaries take either neighbouring element's value alike.
    """
    t = fine.node_times
    element = np.clip(np.searchsorted(coarse.boundaries, t, side="right") - 1, 0, coarse.n_elements - 1)
    xi = np.clip((t - coarse.boundaries[element]) / coarse.lengths[element], 0.0, 1.0)
    psi, _ = lagrange(coarse.order, xi)  # (N_fine + 1, k + 1)
    return np.einsum("nb,nbi->ni", psi, nodal[coarse.element_nodes[element]])


def coarser(scenario):
    """The scenario of the next coarser mesh of ``scenario``'s ``mesh_sequence`` (its last
    entry), carrying the rest of the sequence, at Newton tolerance :data:`SEQUENCE_TOL`."""
    st = scenario.statetime
    return scenario.with_statetime(elements_per_interval=st.mesh_sequence[-1], mesh_sequence=st.mesh_sequence[:-1],
                                   newton_tol=max(st.newton_tol, SEQUENCE_TOL))  # fmt: skip


def stages(settings, u: NDArray, run_stage, info: dict, restart, *, prolonged: bool, polish: bool = True,
           aerodynamic: bool = True) -> tuple[NDArray, list]:  # fmt: skip
    """The Newton stages from ``u``: from a prolonged guess (``prolonged``: a mesh sequence's, see
    :func:`first_guess`, or an adapted mesh's previous solution), one stage at full
    aerodynamics; if that does not converge (outside the basin after all), the full
    continuation from ``restart()`` (the closed-form guess) and a warning; otherwise the
    continuation (:func:`statetime.fem.continuation.continuation`, same arguments; ``polish``
    False: a coarser mesh's solve, whose last stage is not polished). The serial
    and the distributed solve both call this: under MPI every rank decides alike (Newton's norms
    are global)."""
    if not prolonged:
        return continuation(settings, u, run_stage, info, polish=polish, aerodynamic=aerodynamic)
    try:
        return continuation(
            dataclasses.replace(settings, continuation=(1.0,)),
            u,
            run_stage,
            info,
            polish=polish,
            aerodynamic=aerodynamic,
        )
    except ConvergenceError as error:
        info.setdefault("warnings", []).append(
            f"{'mesh sequencing' if settings.mesh_sequence else 'mesh adaptation'}: the fine mesh did not converge "
            f"from the coarser solution ({error}); solved "
            "again from the closed form with the continuation"
        )
        return continuation(settings, restart(), run_stage, info, polish=polish, aerodynamic=aerodynamic)


def prolonged_guess(solve, scenario, mesh: TemporalMesh, info: dict) -> NDArray:
    """Nodal values (N + 1, n_s) on ``mesh`` from ``solve(coarser scenario, info) -> solution`` (the
    serial or the distributed solver, which runs the rest of the sequence itself, unpolished). Each coarser
    mesh's stages, iterations and own wall time go into ``info["mesh_sequence"]``, coarsest first."""
    started, coarse_info = time.perf_counter(), {}
    try:
        solved = solve(coarser(scenario), coarse_info)
    finally:  # a coarser mesh's own warnings (its fallback among them) are the run's
        if coarse_info.get("warnings"):
            info.setdefault("warnings", []).extend(coarse_info["warnings"])
    levels = coarse_info.get("mesh_sequence", [])
    own_s = time.perf_counter() - started - sum(level["wall_s"] for level in levels)
    info["mesh_sequence"] = [*levels, {"elements_per_interval": scenario.statetime.mesh_sequence[-1],
                                       "unknowns": solved.problem.mesh.n_unknowns,
                                       "newton_iterations": [stage["iterations"] for stage in coarse_info["stages"]],
                                       "stages": coarse_info["stages"], "wall_s": own_s}]  # fmt: skip
    return solved.problem.formulation.prolong(solved.problem.mesh, solved.nodal, mesh)


def first_guess(scenario, mesh: TemporalMesh, info: dict, coarse_solve, closed_form) -> tuple[NDArray, bool]:
    """The first guess of a whole-flight solve on ``mesh``, the one start of the serial and the
    distributed drivers: (nodal (N + 1, n_s), prolonged). The coarser meshes' prolonged solution
    (prolonged True) when ``[statetime] mesh_sequence`` lists any (each solved by
    ``coarse_solve(coarse, coarse_info)``, :func:`prolonged_guess`), else ``closed_form()``. A
    coarser mesh that does not converge is not a failed run (it can be too coarse for the
    continuation where the fine mesh is not): the closed form then, with a warning, and the fine
    mesh takes the whole continuation (:func:`stages` with ``prolonged`` False), as without a
    sequence. Its seconds in info["breakdown"]."""
    started = time.perf_counter()
    prolonged = bool(scenario.statetime.mesh_sequence)
    if prolonged:
        try:
            nodal = prolonged_guess(coarse_solve, scenario, mesh, info)
        except ConvergenceError as error:
            coarse = scenario.statetime.mesh_sequence[-1]
            info.setdefault("warnings", []).append(
                f"mesh sequencing: the coarser mesh of {coarse} elements per interval did not converge ({error}); "
                "the fine mesh was solved from the closed form with the continuation"
            )
            nodal, prolonged = closed_form(), False
    else:
        nodal = closed_form()
    info.setdefault("breakdown", {})["initial_guess_s"] = time.perf_counter() - started
    return nodal, prolonged
