"""Compiled embedded Runge-Kutta steppers: SciPy's DOP853 and RK45 (Dormand-Prince 5(4)) in numba.

The same algorithms as ``scipy.integrate.DOP853`` and ``RK45``, step for step: their tableaux are
read from SciPy's classes (one definition), and their error norms, step-size control (SAFETY 0.9,
factors 0.2 .. 10, no growth after a rejection), first-step selection and dense output are those
of ``scipy/integrate/_ivp``. What differs is where the loop runs: SciPy takes each step in Python
around 12 compiled right-hand-side calls; here the whole loop over steps is compiled over the
right-hand side (the rigid body's :func:`statetime.models.rigid_body.dynamics.despun_derivative`,
compiled once and cached; or a model's compiled point law: :func:`law_advance`) and returns to Python every
:data:`CHUNK_STEPS` accepted steps (the budget, the wall time) or when a segment ends. The only
differences to SciPy's numbers are the order of summation in the stage sums (SciPy's ``np.dot``
calls BLAS): round-off, which the tests bound.
"""

from __future__ import annotations

import functools
import types

import numba
import numpy as np
from scipy.integrate import DOP853 as SCIPY_DOP853
from scipy.integrate import RK45 as SCIPY_RK45

from statetime.errors import ResultError, SolverError
from statetime.models.rigid_body.aero import MAX_SPEED
from statetime.models.rigid_body.dynamics import DespunRHS, despun_derivative
from statetime.models.rigid_body.model import out_of_model_message
from statetime.models.rigid_body.state import Y_C, Y_V
from statetime.results.checks import OUT_OF_MODEL

CHUNK_STEPS = 2000  # accepted steps between returns to Python (about 10 ms of DOP853 on the lightcraft)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0  # scipy.integrate._ivp.rk's
RUNNING, FINISHED, TOO_SMALL, OUT_OF_RANGE, NOT_FINITE, NOT_FINITE_START = 0, 1, 2, 3, 4, 5
DOP853_KIND, RK45_KIND = 0, 1


class Tableau:
    """An embedded pair as the compiled loop reads it: ``kind`` (DOP853_KIND or RK45_KIND), the stage
    count, A (s, s), B (s), C (s), the error rows (E (s + 1) for RK45; E3, E5 for DOP853), the dense
    output's coefficients (RK45: P (s + 1, 4); DOP853: the extra stages' A, C and D (4, 16)) and the
    error estimator's order."""

    def __init__(self, method) -> None:
        s = method.n_stages
        self.name = method.__name__
        self.kind = DOP853_KIND if method is SCIPY_DOP853 else RK45_KIND
        self.stages = s
        self.error_order = method.error_estimator_order
        self.A = np.ascontiguousarray(method.A[:s, :s], dtype=float)
        self.B = np.ascontiguousarray(method.B, dtype=float)
        self.C = np.ascontiguousarray(method.C[:s], dtype=float)
        if self.kind == DOP853_KIND:
            self.E = np.ascontiguousarray(method.E5, dtype=float)
            self.E3 = np.ascontiguousarray(method.E3, dtype=float)
            self.A_extra = np.ascontiguousarray(method.A_EXTRA, dtype=float)
            self.C_extra = np.ascontiguousarray(method.C_EXTRA, dtype=float)
            self.D = np.ascontiguousarray(method.D, dtype=float)
            self.n_coefficients = 3 + self.D.shape[0]  # F (7, n)
            self.total_stages = s + 1 + len(self.C_extra)
        else:
            self.E = np.ascontiguousarray(method.E, dtype=float)
            self.E3 = np.zeros(1)
            self.A_extra, self.C_extra = np.zeros((1, 1)), np.zeros(1)
            self.D = np.ascontiguousarray(method.P, dtype=float)  # (s + 1, 4)
            self.n_coefficients = self.D.shape[1]  # Q^T (4, n)
            self.total_stages = s + 1

    def arrays(self) -> tuple:
        return (self.kind, self.stages, self.A, self.B, self.C, self.E, self.E3, self.A_extra, self.C_extra, self.D,
                float(self.error_order))  # fmt: skip


TABLEAUX = {"DOP853": Tableau(SCIPY_DOP853), "RK45": Tableau(SCIPY_RK45)}


@numba.njit(cache=True, inline="always")
def _rms_scaled(x, scale):  # pragma: no cover
    """SciPy's ``norm(x / scale)``: the RMS of x / scale."""
    acc = 0.0
    for i in range(x.shape[0]):
        q = x[i] / scale[i]
        acc += q * q
    return np.sqrt(acc / x.shape[0])


@numba.njit(cache=True, inline="always")
def _f(t, y, out, rhs):  # pragma: no cover
    craft, law, point, k, active, sliding, loads, work = rhs
    despun_derivative(y, craft, law, point, k, active, sliding, loads, work, out)


@functools.cache
def law_advance(f):
    """:func:`advance` over a model's compiled point law f(t, y, p) (:class:`statetime.models.PointLaw`;
    ``rhs`` its parameters p): the same loop, compiled again with the law in place of the rigid body's
    right-hand side (its functions rebuilt from their code with that one global replaced), one per law."""

    @numba.njit(inline="always")
    def call(t, y, out, p):  # pragma: no cover
        value = f(t, y, p)
        for i in range(out.shape[0]):
            out[i] = value[i]

    names = {"_f": call}
    for function in (first_step, _interpolant, advance):  # in the order they call each other
        py = function.py_func
        scope = {**py.__globals__, **names}
        names[py.__name__] = numba.njit(types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__))
    return names["advance"]


@numba.njit(cache=True)
def first_step(t0, y0, f0, t_bound, rtol, atol, order, rhs, scratch_y, scratch_f):  # pragma: no cover
    """SciPy's ``select_initial_step`` (Hairer, Norsett, Wanner II.4): one right-hand-side call."""
    n = y0.shape[0]
    length = abs(t_bound - t0)
    if length == 0.0:
        return 0.0
    scale = np.empty(n)
    for i in range(n):
        scale[i] = atol + abs(y0[i]) * rtol
    d0 = _rms_scaled(y0, scale)
    d1 = _rms_scaled(f0, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, length)
    for i in range(n):
        scratch_y[i] = y0[i] + h0 * f0[i]
    _f(t0 + h0, scratch_y, scratch_f, rhs)
    for i in range(n):
        scratch_y[i] = scratch_f[i] - f0[i]
    d2 = _rms_scaled(scratch_y, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1.0))
    return min(100.0 * h0, h1, length)


@numba.njit(cache=True, inline="always")
def _combine(K, c, s, out):  # pragma: no cover
    """sum_{j < s} c_j K_j into ``out``: rows of K in turn (contiguous), the tableaux' zeros skipped."""
    n = out.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(s):
        w = c[j]
        if w != 0.0:
            for i in range(n):
                out[i] += K[j, i] * w


@numba.njit(cache=True, inline="always")
def _stage_state(K, a, s, h, y, out):  # pragma: no cover
    """y + h sum_{j < s} a_j K_j into ``out``."""
    _combine(K, a, s, out)
    for i in range(y.shape[0]):
        out[i] = y[i] + out[i] * h


@numba.njit(cache=True)
def _interpolant(tab, K, t_old, h, y_old, y, f_new, rhs, coef, scratch):  # pragma: no cover
    """The step's dense output into ``coef`` (DOP853: F (7, n), after the 3 extra stages; RK45:
    Q^T (4, n)); returns the right-hand-side calls it made."""
    kind, s, A, B, C, E, E3, A_extra, C_extra, D, order = tab
    n = y.shape[0]
    if kind == RK45_KIND:
        for p in range(D.shape[1]):
            _combine(K, D[:, p], s + 1, coef[p])
        return 0
    for e in range(C_extra.shape[0]):
        stage = s + 1 + e
        _stage_state(K, A_extra[e], stage, h, y_old, scratch)
        _f(t_old + C_extra[e] * h, scratch, K[stage], rhs)
    for i in range(n):
        delta = y[i] - y_old[i]
        coef[0, i] = delta
        coef[1, i] = h * K[0, i] - delta
        coef[2, i] = 2.0 * delta - h * (f_new[i] + K[0, i])
    for r in range(D.shape[0]):
        _combine(K, D[r], D.shape[1], coef[3 + r])
        for i in range(n):
            coef[3 + r, i] *= h
    return C_extra.shape[0]


@numba.njit(cache=True)
def evaluate_interpolant(kind, coef, y_old, h, x, out):  # pragma: no cover
    """The dense output at x = (t - t_old) / h in [0, 1] into ``out`` (n), as SciPy's
    ``Dop853DenseOutput`` / ``RkDenseOutput`` evaluate it."""
    n = y_old.shape[0]
    if kind == RK45_KIND:
        for i in range(n):
            acc, power = 0.0, 1.0
            for p in range(coef.shape[0]):
                power *= x
                acc += coef[p, i] * power
            out[i] = y_old[i] + h * acc
        return
    for i in range(n):
        acc = 0.0
        m = coef.shape[0]
        for q in range(m):
            acc += coef[m - 1 - q, i]
            acc *= x if q % 2 == 0 else 1.0 - x
        out[i] = acc + y_old[i]


@numba.njit(cache=True)
def advance(tab, state, t_bound, rtol, atol, max_steps, t_eval, rows, model, rhs, K, keep, kept):  # pragma: no cover
    """Up to ``max_steps`` accepted steps of the pair ``tab`` towards ``t_bound``.

    ``state``: updated in place: ``state[0]`` the float array [t, h_abs, nfev, samples done, steps
    kept, steps taken], ``state[1]`` y (n), ``state[2]`` f (n). Sample rows
    ``t_eval`` inside the segment are written into ``rows`` (len(t_eval), n) from each step's dense
    output; ``model`` = (watched, c11 low, c11 high, max speed) is the aerodynamic range, checked
    after every step; with ``keep`` every step's (t_old, h, y_old, coefficients) go into ``kept``
    = (t_old (m,), h (m,), y_old (m, n), coef (m, k, n)). Returns a status: RUNNING (max_steps
    taken), FINISHED, TOO_SMALL, OUT_OF_RANGE or NOT_FINITE."""
    kind, s, A, B, C, E, E3, A_extra, C_extra, D, order = tab
    meta, y, f = state
    n = y.shape[0]
    if meta[1] < 0.0:  # a segment's start: its first derivative and SciPy's first step, here in one call
        _f(meta[0], y, f, rhs)
        for i in range(n):
            if not np.isfinite(f[i]):
                return NOT_FINITE_START
        meta[1] = first_step(meta[0], y, f, t_bound, rtol, atol, order, rhs, np.empty(n), np.empty(n))
    t, h_abs = meta[0], meta[1]
    y_new, f_new, scale, scratch, y_err3 = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    coef = np.empty((kept[3].shape[1], n))
    exponent = -1.0 / (order + 1.0)
    watched, c_lo, c_hi, v_max = model
    taken = 0
    status = RUNNING
    while taken < max_steps:
        if t >= t_bound:
            status = FINISHED
            break
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = min(max(h_abs, min_step), np.inf)
        accepted, rejected = False, False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                meta[0], meta[1] = t, h_abs
                return TOO_SMALL
            t_new = t + h_abs
            if t_new - t_bound > 0.0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            for i in range(n):
                K[0, i] = f[i]
            for st in range(1, s):
                _stage_state(K, A[st], st, h, y, scratch)
                _f(t + C[st] * h, scratch, K[st], rhs)
            _stage_state(K, B, s, h, y, y_new)
            _f(t + h, y_new, f_new, rhs)
            for i in range(n):
                K[s, i] = f_new[i]
            meta[2] += s
            for i in range(n):
                scale[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
            if kind == DOP853_KIND:
                e5, e3 = 0.0, 0.0
                _combine(K, E, s + 1, scratch)
                _combine(K, E3, s + 1, y_err3)
                for i in range(n):
                    a5, a3 = scratch[i] / scale[i], y_err3[i] / scale[i]
                    e5 += a5 * a5
                    e3 += a3 * a3
                if e5 == 0.0 and e3 == 0.0:
                    error = 0.0
                else:
                    error = h_abs * e5 / np.sqrt((e5 + 0.01 * e3) * n)
            else:
                _combine(K, E, s + 1, scratch)
                for i in range(n):
                    scratch[i] *= h
                error = _rms_scaled(scratch, scale)
            if not np.isfinite(error):
                meta[0], meta[1] = t, h_abs
                return NOT_FINITE
            if error < 1.0:
                factor = MAX_FACTOR if error == 0.0 else min(MAX_FACTOR, SAFETY * error**exponent)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(MIN_FACTOR, SAFETY * error**exponent)
                rejected = True
        t_old = t
        done = int(meta[3])
        wants = done < t_eval.shape[0] and t_eval[done] <= t_new
        if wants or keep:
            meta[2] += _interpolant(tab, K, t_old, h, y, y_new, f_new, rhs, coef, scratch)
            while done < t_eval.shape[0] and t_eval[done] <= t_new:
                evaluate_interpolant(kind, coef, y, h, (t_eval[done] - t_old) / h, rows[done])
                done += 1
            meta[3] = done
            if keep:
                m = int(meta[4])
                kept[0][m], kept[1][m] = t_old, h
                kept[2][m, :] = y
                kept[3][m, :, :] = coef
                meta[4] = m + 1
        for i in range(n):
            y[i] = y_new[i]
            f[i] = f_new[i]
        t = t_new
        taken += 1
        meta[5] += 1
        if watched:
            speed = np.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
            c11 = y[6]
            if not (c_lo <= c11 <= c_hi and speed <= v_max):
                meta[0], meta[1] = t, h_abs
                return OUT_OF_RANGE
    meta[0], meta[1] = t, h_abs
    if t >= t_bound:
        status = FINISHED
    return status


class CompiledPiece:
    """The dense output of one inter-pulse interval's steps (as SciPy's ``OdeSolution`` of its
    steps): ``piece(t)`` -> states (n, len(t)), t inside the interval."""

    def __init__(self, kind: int, t_old, h, y_old, coef) -> None:
        self.kind, self.t_old, self.h, self.y_old, self.coef = kind, t_old, h, y_old, coef
        self.ends = np.append(t_old, t_old[-1] + h[-1]) if len(t_old) else np.zeros(1)

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        step = np.clip(np.searchsorted(self.ends, t, side="left") - 1, 0, len(self.t_old) - 1)
        out = np.empty((len(t), self.y_old.shape[1]))
        _evaluate_many(self.kind, self.coef, self.y_old, self.t_old, self.h, step, t, out)
        return out.T


@numba.njit(cache=True)
def _evaluate_many(kind, coef, y_old, t_old, h, step, t, out):  # pragma: no cover
    for r in range(t.shape[0]):
        m = step[r]
        evaluate_interpolant(kind, coef[m], y_old[m], h[m], (t[r] - t_old[m]) / h[m], out[r])


class CompiledStepper:
    """One segment at a time, the compiled loop of :func:`advance` for one pair of :data:`TABLEAUX`:
    the marching base's stepper (:class:`statetime.reference.marching.IntervalIntegrator`)."""

    def __init__(self, method: str) -> None:
        self.tableau = TABLEAUX[method]
        self.method = method

    def segment(self, rhs, t0: float, t1: float, y0: np.ndarray, t_eval: np.ndarray, rtol: float, atol: float,
                budget, body, dense: bool):  # fmt: skip
        """(rows at ``t_eval`` (inside (t0, t1)), y(t1), (nfev, njev, nlu), the interval's CompiledPiece or None)."""
        tab = self.tableau.arrays()
        n = len(y0)
        y, f = np.array(y0, dtype=float), np.empty(n)
        meta = np.array([t0, -1.0, 2.0, 0.0, 0.0, 0.0])  # h_abs < 0: the first call starts the segment
        rows = np.empty((len(t_eval), n))
        if isinstance(rhs, DespunRHS):  # the rigid body's range, checked in the compiled loop
            model = body.aero
            window = (bool(model.enabled), *map(float, model.law.valid), float(MAX_SPEED)) if model.enabled else (
                False, 0.0, 0.0, 0.0)  # fmt: skip
            step, args = advance, rhs.kernel_args()
        else:  # a model's point law; its range of validity is judged on the sampled rows (statetime.results.checks)
            law = self._law(body)
            window, step, args = (False, 0.0, 0.0, 0.0), law_advance(law.f), law.at_scale(1.0)
        K = np.empty((self.tableau.total_stages, n))
        kept = self._kept(CHUNK_STEPS if dense else 0, n)
        pieces = []
        t_eval = np.asarray(t_eval, dtype=float)
        while True:
            taken = meta[5]
            status = step(tab, (meta, y, f), t1, rtol, atol, CHUNK_STEPS, t_eval, rows, window, args, K, dense,
                          kept)  # fmt: skip
            if dense:
                pieces.append(tuple(a[: int(meta[4])].copy() for a in kept))
                meta[4] = 0.0
            budget.spend(steps=int(meta[5] - taken), t=float(meta[0]))
            if status == FINISHED:
                break
            if status == OUT_OF_RANGE:
                speed, c11 = float(np.linalg.norm(y[Y_V])), float(y[Y_C.start])
                raise ResultError(OUT_OF_MODEL, out_of_model_message(float(meta[0]), c11, speed))
            if status == TOO_SMALL:
                raise SolverError(f"compiled {self.method} failed on [{t0}, {t1}] s at t = {meta[0]:.9g} s: "
                                  "the required step size is less than spacing between numbers")  # fmt: skip
            if status == NOT_FINITE_START:
                raise SolverError(f"the equations give non-finite derivatives at t = {t0:.9g} s (the aerodynamic "
                                  "law, or a plugin's, returns NaN or inf there)")  # fmt: skip
            if status == NOT_FINITE:
                raise SolverError(f"compiled {self.method}: the error estimate is not finite at t = {meta[0]:.9g} s")
        piece = None
        if dense:
            t_old, h, y_old, coef = (np.concatenate([p[i] for p in pieces]) for i in range(4))
            piece = CompiledPiece(self.tableau.kind, t_old, h, y_old, coef)
        return rows, y, (int(meta[2]), 0, 0), piece

    def _kept(self, m: int, n: int) -> tuple:
        k = self.tableau.n_coefficients
        return (np.empty(m), np.empty(m), np.empty((m, n)), np.empty((max(m, 1), k, n)))

    def _law(self, body):
        """The model's point law, built once per model object (a marcher's segments share it)."""
        if getattr(self, "_law_of", (None, None))[0] is not body:
            self._law_of = (body, body.point_law())
        return self._law_of[1]
