"""Linear solvers for the Newton steps J du = -R.

Every backend meets one contract: ``step(system, u, rhs)`` returns x with J(u) x = rhs for
a :class:`statetime.fem.system.DiscreteSystem`, obtaining J(u) from the system its own way,
so that Newton never sees how (or whether) the Jacobian is stored. ``step(...,
refactor=False)`` reuses the last factorisation where the backend keeps one (modified
Newton). A backend is one class here and one line in :data:`BACKENDS`; its capabilities are
class attributes (``keeps_factorization``, ``bytes_per_unknown``, ``ranges``), read by the
scenario checks, the resource estimate and the drivers.

- ``block`` (default): block forward substitution over the element-block lower-triangular
  form (:mod:`statetime.fem.blocks`), assembly streamed chunk by chunk into the sweep: the
  whole Jacobian is never stored. It keeps no factorisation between steps.
- ``direct``: LAPACK banded LU (dgbtrf/dgbtrs) of the banded part B. With the
  sliding model J = B + E S; the small exact correction is then solved by GMRES
  preconditioned with the banded LU, which converges in a few iterations because E S is
  a weak coupling.
- ``gmres``: the paper's choice, GMRES on J with an incomplete-LU preconditioner of B.
- ``splu``: SciPy's sparse direct LU of J, a cross-check (SuperLU overflows its 32-bit
  indices above a few million unknowns).

Each solver is set up once per Jacobian (``factor``) and counts its work, so the cost of
a solve is visible in run.json.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from statetime.errors import SolverError
from statetime.fem.blocks import BlockSweep
from statetime.fem.chord import pack_kept

ILU_DROP_TOL = 1e-6  # incomplete-LU drop tolerance for the gmres option
ILU_FILL_FACTOR = 20  # incomplete-LU fill bound for the gmres option
GMRES_RESTART = 200  # Krylov vectors kept between restarts
GMRES_MAXITER = 5  # restart cycles: up to 1,000 iterations, against the paper's "a few hundred iterates"
GMRES_ACCEPT = 10.0  # a true relative residual within this factor of rtol is accepted at the floor
CORRECTION_RTOL = 1e-13  # relative size of the last refinement correction (far below newton_tol)
CORRECTION_MAXITER = 30  # refinement sweeps for the sliding coupling


class LinearBackend:
    """Work counters, the capabilities every backend declares, and the ``step`` of the
    backends that factor an assembled Jacobian of the whole flight."""

    name: ClassVar[str]
    # modified Newton over the whole flight can reuse its factorisation (the block sweep streams
    # its blocks instead of keeping them: keeping them would cost 2.4 GB at the paper's size)
    keeps_factorization: ClassVar[bool] = True
    # peak bytes per unknown of one whole-flight solve (measured, rounded up): the resource estimate
    bytes_per_unknown: ClassVar[int]
    # solves the equations of any element range (a march window, an MPI slab), not only the whole flight
    ranges: ClassVar[bool] = False

    def __init__(self) -> None:
        self.factorizations = 0
        self.solves = 0
        self.krylov_iterations = 0
        self.seconds = {"assembly": 0.0, "factorization": 0.0, "solve": 0.0}
        self.workspace: dict = {}  # one band buffer for every Jacobian of a solve
        self.factored = False

    @classmethod
    def from_settings(cls, settings) -> LinearBackend:
        """The backend for ``[statetime]`` settings (its own options, if any)."""
        return cls()

    def step(self, system, u, rhs, *, refactor: bool = True):
        """x with J(u) x = rhs; with ``refactor=False`` the last factorisation is reused."""
        if refactor or not self.factored:
            with self._clock("assembly"):
                system.set(u)
                jac = system.assembled_jacobian(self.workspace)
            with self._clock("factorization"):
                self.factor(jac)
                self.factored = True
        with self._clock("solve"):
            return self.solve(rhs)

    @contextmanager
    def _clock(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def release(self) -> None:
        """Drop the factorisation and the Jacobian it was made from."""
        self.factored = False
        for name in ("lu", "piv", "ilu", "jac", "row_scale", "apply", "op"):
            self.__dict__.pop(name, None)

    def stats(self) -> dict:
        return {"factorizations": self.factorizations, "solves": self.solves,
                "krylov_iterations": self.krylov_iterations,
                "seconds": {k: round(v, 4) for k, v in self.seconds.items()}}  # fmt: skip

    def _krylov(self, op, rhs, precond, rtol, maxiter):
        count = [0]

        def callback(_):
            count[0] += 1

        x, info = spla.gmres(op, rhs, M=precond, rtol=rtol, atol=0.0, restart=GMRES_RESTART, maxiter=maxiter,
                             callback=callback, callback_type="pr_norm")  # fmt: skip
        self.krylov_iterations += count[0]
        if info != 0:  # judge by the true residual: double precision floors near cond(J) * eps
            true = float(np.linalg.norm(rhs - op.matvec(x)) / max(np.linalg.norm(rhs), np.finfo(float).tiny))
            if not true <= GMRES_ACCEPT * rtol:
                raise SolverError(f"GMRES did not reach rtol {rtol:g} in {count[0]} iterations (residual {true:.2g})")
        return x


class BandedLU(LinearBackend):
    """LAPACK banded LU of B, reusable for many right-hand sides."""

    name = "direct"
    bytes_per_unknown = 1600  # 1,400 measured at 4.4e5 unknowns (the band: (2 kl + ku + 1) doubles per unknown)

    def factor(self, jac) -> None:
        self.jac = jac
        # the sliding coupling's refinement needs J x: take B's product before the band is overwritten
        self.apply = jac.operator() if jac.low_rank is not None else None
        lu, piv, info = lapack.dgbtrf(jac.band, jac.kl, jac.ku, overwrite_ab=True)
        if info != 0:
            raise SolverError(f"banded LU: the Jacobian is singular (dgbtrf info = {info})")
        self.lu, self.piv = lu, piv
        self.factorizations += 1

    def _banded_solve(self, rhs):
        x, info = lapack.dgbtrs(self.lu, self.jac.kl, self.jac.ku, rhs, self.piv)
        if info != 0:
            raise SolverError(f"banded LU solve failed (dgbtrs info = {info})")
        return x

    def solve(self, rhs):
        self.solves += 1
        x = self._banded_solve(rhs)
        if self.jac.low_rank is None:
            return x
        # J = B + E S with a weak coupling E S: iterative refinement with B's factors,
        # x <- x + B^-1 (rhs - J x), contracts by the spectral radius of B^-1 E S (1e-4 .. 1e-2).
        previous = np.inf
        for _ in range(CORRECTION_MAXITER):
            dx = self._banded_solve(rhs - self.apply(x))
            x = x + dx
            self.krylov_iterations += 1
            size = float(np.max(np.abs(dx)))
            if size <= CORRECTION_RTOL * float(np.max(np.abs(x))) or size >= previous:
                return x  # converged, or stagnating at round-off
            previous = size
        raise SolverError("the sliding-coupling correction did not converge; try linear_solver = 'splu'")


class SparseLU(LinearBackend):
    """SciPy SuperLU of the whole J (cross-check)."""

    name = "splu"
    bytes_per_unknown = 3000  # fill-in of the LU factors

    def factor(self, jac) -> None:
        try:
            self.lu = spla.splu(jac.csr().tocsc())
        except (MemoryError, RuntimeError) as exc:
            raise SolverError(f"sparse LU failed ({exc!r}); use linear_solver = 'direct'") from None
        self.factorizations += 1

    def solve(self, rhs):
        self.solves += 1
        return self.lu.solve(rhs)


class GmresILU(LinearBackend):
    """GMRES on J with an ILU preconditioner of B (the seed paper's choice)."""

    name = "gmres"
    bytes_per_unknown = 2000  # the ILU factors and 200 Krylov vectors

    def __init__(self, rtol: float = 1e-8, maxiter: int = GMRES_MAXITER) -> None:
        super().__init__()
        self.rtol = rtol
        self.maxiter = maxiter

    @classmethod
    def from_settings(cls, settings) -> GmresILU:
        return cls(rtol=settings.gmres_tol)

    def factor(self, jac) -> None:
        self.jac = jac
        self.op = jac.operator()
        banded = jac.banded_csr()
        # equilibrate rows (Newton, Euler and Poisson rows differ by orders of magnitude)
        self.row_scale = 1.0 / np.maximum(abs(banded).max(axis=1).toarray().ravel(), np.finfo(float).tiny)
        scaled = sp.diags(self.row_scale) @ banded
        try:
            self.ilu = spla.spilu(scaled.tocsc(), drop_tol=ILU_DROP_TOL, fill_factor=ILU_FILL_FACTOR)
        except RuntimeError as exc:
            raise SolverError(f"incomplete LU failed ({exc})") from None
        self.factorizations += 1

    def solve(self, rhs):
        self.solves += 1
        n = self.jac.n
        rhs = self.row_scale * rhs
        op = spla.LinearOperator((n, n), matvec=lambda x: self.row_scale * self.op(x))
        precond = spla.LinearOperator((n, n), matvec=self.ilu.solve)
        return self._krylov(op, rhs, precond, self.rtol, self.maxiter)


class BlockSweepSolver(LinearBackend):
    """Block forward substitution with assembly streamed into the sweep (the default).

    ``keep``: keep the prepared (factored) chunks of the last Jacobian, so that a step with
    ``refactor=False`` only sweeps again (a march window's modified Newton: a window's blocks
    are a few MB, and a sweep costs a fifth of building them); else they are streamed."""

    name = "block"
    keeps_factorization = False
    bytes_per_unknown = 400  # 146 traced / 245 resident measured at 4.06e6 unknowns, 323 traced at 4.4e5
    ranges = True

    def __init__(self, *, keep: bool = False) -> None:
        super().__init__()
        # assembly and factorisation run together in the kernel threads; "assembly" here is the
        # time the sweep waited for prepared chunks, "solve" the sequential recurrence
        self.seconds = {"assembly": 0.0, "solve": 0.0}
        self.keep = keep
        self.kept = None
        self.packed = None  # the kept Jacobian as the compiled chord steps take it (kept_sweep)

    def step(self, system, u, rhs, *, refactor: bool = True):
        if not refactor and self.kept is not None:
            return self.resweep(rhs)
        system.set(u)
        return self.sweep(system, rhs)

    def sweep(self, system, rhs):
        """x with J x = rhs over the groups of ``system``'s elements, the unknowns of earlier
        groups held fixed."""
        problem, mesh, elements = system.problem, system.problem.mesh, system.elements
        sweep = BlockSweep.for_mesh(mesh, s_rows=system.sliding_rows())
        problem.formulation.impulse_jacobian(problem, sweep, elements)
        chunks = system.jacobian_chunks(then=sweep.prepare)
        kept = [] if self.keep else None
        out = self._sweep_chunks(sweep, chunks, rhs, elements, kept)
        self.factorizations += 1
        if self.keep:  # swept again: over the columns where the blocks can be non-zero
            self.kept = (sweep, [sweep.sparsify(chunk) for chunk in kept], elements)
            self.packed = None
        return out

    def kept_sweep(self):
        """The kept Jacobian packed for the compiled chord steps (:func:`statetime.fem.chord.pack_kept`),
        once per Jacobian."""
        if self.kept is None:
            raise ValueError("no Jacobian is kept: sweep with keep first")
        if self.packed is None:
            self.packed = pack_kept(*self.kept)
        return self.packed

    def resweep(self, rhs):
        """x with the kept Jacobian (:meth:`sweep_range` with ``keep``) for another ``rhs``."""
        sweep, chunks, elements = self.kept
        sweep.restart()
        return self._sweep_chunks(sweep, iter(chunks), rhs, elements, None)

    def release(self) -> None:
        self.kept = self.packed = None

    def _sweep_chunks(self, sweep, chunks, rhs, elements: slice, kept: list | None):
        m = sweep.m
        groups = np.asarray(rhs, dtype=float).reshape(elements.stop - elements.start, m)
        out = np.empty_like(groups)
        try:
            while True:
                with self._clock("assembly"):
                    chunk = next(chunks, None)
                if chunk is None:
                    break
                if kept is not None:
                    kept.append(chunk)
                lo, n = chunk.lo - elements.start, chunk.n
                with self._clock("solve"):
                    out[lo : lo + n] = sweep.sweep(chunk, groups[lo : lo + n])
        except ZeroDivisionError:
            raise SolverError("block sweep: a diagonal block of the Jacobian is singular; try linear_solver = "
                              "'direct'") from None  # fmt: skip
        self.solves += 1
        return out.ravel()


class ElementScanSolver(BlockSweepSolver):
    """The element recurrence by an associative scan (:mod:`statetime.fem.scan`): every element's
    diagonal block factored and its step's map built at once, then composed in depth log2 N. A
    step whose compositions would amplify rounding beyond ``scan.MAX_AMPLIFICATION`` is the block
    sweep's instead (counted in ``swept_steps``, said in run.json's warnings)."""

    name = "scan"
    # the maps and their prefixes: about 4 x n_z^2 doubles per element (n_z = 47 for cG(2), 15 k = 30 unknowns)
    bytes_per_unknown = 4000
    ranges = False

    def __init__(self, engine: str = "numpy") -> None:
        super().__init__(keep=False)
        self.engine = engine
        self.seconds = {"assembly": 0.0, "maps": 0.0, "scan": 0.0, "solve": 0.0}
        self.levels, self.amplification, self.swept_steps = 0, 0.0, 0

    @classmethod
    def from_settings(cls, settings) -> ElementScanSolver:
        return cls(engine=settings.scan_engine)

    def step(self, system, u, rhs, *, refactor: bool = True):
        from statetime.fem.scan import MAX_AMPLIFICATION, interface_scales, scan_solution

        system.set(u)
        problem, mesh, elements = system.problem, system.problem.mesh, system.elements
        sweep = BlockSweep.for_mesh(mesh, s_rows=system.sliding_rows())
        problem.formulation.impulse_jacobian(problem, sweep, elements)
        m, n = sweep.m, elements.stop - elements.start
        groups = np.asarray(rhs, dtype=float).reshape(n, m)
        try:
            with self._clock("assembly"):
                chunks = list(system.jacobian_chunks(then=sweep.prepare))
            with self._clock("maps"):
                start = elements.start
                parts = [sweep.element_maps(chunk, groups[chunk.lo - start : chunk.lo - start + chunk.n])
                         for chunk in chunks]  # fmt: skip
        except ZeroDivisionError:
            raise SolverError("element scan: a diagonal block of the Jacobian is singular") from None
        self.factorizations += 1
        maps, offsets = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        with self._clock("scan"):
            scales = interface_scales(system.col_scale, n, m, mesh.node_size)
            solution, facts = scan_solution(maps, offsets, scales, m, engine=self.engine)
        self.levels = max(self.levels, facts["levels"])
        self.amplification = max(self.amplification, facts["amplification"])
        if facts["amplification"] > MAX_AMPLIFICATION:  # the scan's answer would have lost the step
            self.swept_steps += 1
            sweep.restart()
            return self._sweep_chunks(sweep, iter(chunks), rhs, elements, None)
        self.solves += 1
        return solution.ravel()

    def stats(self) -> dict:
        return {**super().stats(), "scan_engine": self.engine, "scan_levels": self.levels,
                "scan_amplification": self.amplification, "swept_steps": self.swept_steps}  # fmt: skip


# [statetime] linear_solver -> backend. A new backend: one class above and one line here.
BACKENDS: dict[str, type[LinearBackend]] = {"block": BlockSweepSolver, "direct": BandedLU, "splu": SparseLU,
                                           "gmres": GmresILU, "scan": ElementScanSolver}  # fmt: skip


def make_linear_solver(settings) -> LinearBackend:
    """The backend that ``[statetime]`` ``settings`` name."""
    return BACKENDS[settings.linear_solver].from_settings(settings)
