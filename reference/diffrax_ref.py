"""A peer from the ecosystem: diffrax (JAX) on the despun equations, interval by interval.

diffrax's ``Dopri8`` (or ``Tsit5``) with its PID step-size controller at the scenario's tolerance
(``[reference] scipy_rtol``, atol = rtol x 1e-3 as the other marchers), jitted, float64, over the JAX
statement of the law (:mod:`statetime.reference.jax_law`), in the marching references' one loop
(:mod:`statetime.reference.marching`): each inter-pulse segment is one jitted ``diffeqsolve`` from the
state after the pulse to the next pulse, saving the segment's sample rows (padded to a fixed count, so
that one compilation serves every segment). A solve spends its budget by segments (diffrax's loop runs
inside XLA), and the model's range is checked on every saved state: a flight that leaves it between
two saved states is caught at the next one, not at the step.

:func:`batched_final_states` flies many flights of one pulse train at once (``jax.vmap`` over their
initial states), for sweeps and the robustness study's baseline.
"""

from __future__ import annotations

import functools

import numpy as np

from statetime.errors import SolverError
from statetime.models.rigid_body.state import Y_SIZE
from statetime.reference.jax_law import derivative, jax_modules, law_parameters
from statetime.reference.marching import ATOL_PER_RTOL, MarchingSolver, check_range
from statetime.running.budget import compiling
from statetime.solvers import Run

SAMPLES_PER_CALL = 64  # rows a segment call saves (a segment with more is split into several calls)
MAX_STEPS = 100_000  # diffrax steps of one segment call


@functools.cache
def segment_function(method: str, sliding: bool):
    """The jitted ``(y0, t0, t1, ts (SAMPLES_PER_CALL,), params, rtol, atol) -> (ys at ts, y(t1), steps,
    result code)`` of ``method`` ("Dopri8" or "Tsit5"); ``ts`` inside [t0, t1] (padded with t1)."""
    jax, jnp = jax_modules()
    import diffrax

    solver = {"Dopri8": diffrax.Dopri8, "Tsit5": diffrax.Tsit5}[method]()

    def field(t, y, params):
        return derivative(y, {**params, "sliding": sliding})

    term = diffrax.ODETerm(field)

    @jax.jit
    def segment(y0, t0, t1, ts, params, rtol, atol):
        solution = diffrax.diffeqsolve(
            term, solver, t0, t1, None, y0, args=params,
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            saveat=diffrax.SaveAt(ts=ts, t1=True), max_steps=MAX_STEPS, throw=False,
        )  # fmt: skip
        return solution.ys, solution.stats["num_steps"], solution.stats["num_accepted_steps"], solution.result._value

    return segment


_WARM: set = set()


def compiled_segment(method: str, sliding: bool, params: dict, rtol: float, atol: float):
    """:func:`segment_function`, its compilation for these parameters' shapes done first (once per
    process and shape, by a call on a short flight) and counted as compile time, not the run's
    (statetime.running.budget: a run's ``compile_s``)."""
    _, jnp = jax_modules()
    run = segment_function(method, sliding)
    key = (method, sliding, tuple((k, np.shape(v)) for k, v in sorted(params.items())))
    if key not in _WARM:
        start = np.zeros(Y_SIZE)
        start[6], start[10], start[14] = 1.0, 1.0, 1.0  # C = identity, at rest
        with compiling():
            run(jnp.asarray(start), 0.0, 1e-3, jnp.full(SAMPLES_PER_CALL, 1e-3), params, rtol, atol)[
                0
            ].block_until_ready()
        _WARM.add(key)
    return run


class DiffraxStepper:
    """One segment by a jitted diffrax solve (the marching base's stepper)."""

    def __init__(self, method: str) -> None:
        self.method = method

    def segment(self, rhs, t0: float, t1: float, y0: np.ndarray, t_eval: np.ndarray, rtol: float, atol: float,
                budget, body, dense: bool):  # fmt: skip
        _, jnp = jax_modules()
        params = law_parameters(rhs)
        sliding = params.pop("sliding")
        run = compiled_segment(self.method, sliding, params, rtol, atol)
        watched = body.aero.enabled
        if watched:
            check_range(body, t0, y0)
        rows = np.empty((len(t_eval), Y_SIZE))
        y, start, steps = np.asarray(y0, dtype=float), t0, 0
        chunks = [t_eval[i : i + SAMPLES_PER_CALL] for i in range(0, len(t_eval), SAMPLES_PER_CALL)] or [t_eval]
        done = 0
        for index, chunk in enumerate(chunks):
            last = index == len(chunks) - 1
            stop = t1 if last else float(chunk[-1])
            ts = np.full(SAMPLES_PER_CALL, stop)
            ts[: len(chunk)] = chunk
            # Python floats throughout: a NumPy scalar is another type to jit, and another compilation
            ys, taken, _, code = run(jnp.asarray(y), float(start), float(stop), jnp.asarray(ts), params,
                                            float(rtol), float(atol))  # fmt: skip
            ys = np.asarray(ys)
            if int(code) != 0:
                raise SolverError(f"diffrax {self.method} failed on [{start:.9g}, {stop:.9g}] s (result code "
                                  f"{int(code)}: more than {MAX_STEPS} steps, or a non-finite state)")  # fmt: skip
            rows[done : done + len(chunk)] = ys[: len(chunk)]
            done += len(chunk)
            y, start, steps = ys[-1], stop, steps + int(taken)
            budget.spend(steps=int(taken), t=stop)
            if watched:
                for t, state in zip(chunk, ys[: len(chunk)], strict=True):
                    check_range(body, float(t), state)
                check_range(body, stop, y)
        if not np.all(np.isfinite(y)):  # a failed integration, not a flight outside the model
            raise SolverError(f"diffrax {self.method}: a non-finite state at t = {t1:.9g} s")
        # diffrax's counts: its steps (each of Dopri8's is 12 evaluations with the FSAL stage, Tsit5's 6)
        per_step = 12 if self.method == "Dopri8" else 6
        return rows, y, (steps * per_step, 0, 0), None


class DiffraxSolver(MarchingSolver):
    """diffrax Dopri8 (JAX, jitted, float64) of the despun equations, interval by interval."""

    name = "diffrax"
    label = "diffrax Dopri8 (JAX)"
    style = {"color": "C6", "lw": 1.0, "ls": (0, (1, 1))}
    options = {"rtol": "reference.scipy_rtol", "method": None}
    run_options = {"method": ("str", "Dopri8", "-", "diffrax's solver: Dopri8 or Tsit5")}
    in_suite = False  # an optional extra (JAX) with its own compilation: run when asked for
    method = "Dopri8"

    def stepper(self, run: Run) -> DiffraxStepper:
        return DiffraxStepper(run.options.get("method", self.method))

    def settings(self, run: Run) -> dict:
        rtol = run.scenario.reference.scipy_rtol
        return {"method": f"diffrax {run.options.get('method', self.method)}", "rtol": rtol,
                "atol": rtol * ATOL_PER_RTOL}  # fmt: skip


def batched_final_states(scenario, initial_states: np.ndarray, rtol: float, method: str = "Dopri8") -> np.ndarray:
    """The states at the final time of flights of ``scenario``'s pulse train from each of
    ``initial_states`` (B, 18), flown at once (``jax.vmap`` of the segment solve over the batch, the
    pulses applied between segments; no sampling, no range check): (B, 18)."""
    jax, jnp = jax_modules()
    from statetime.models import model_of
    from statetime.sampling import breakpoints

    body = model_of(scenario)
    rhs = body.rhs()
    params = law_parameters(rhs)
    sliding = params.pop("sliding")
    if sliding:
        raise SolverError("batched flights: the sliding model's expansion point differs per flight; not batched")
    run = jax.vmap(segment_function(method, False), in_axes=(0, None, None, None, None, None, None))
    bounds = breakpoints(scenario)
    y = jnp.asarray(initial_states, dtype=float)
    atol = rtol * ATOL_PER_RTOL
    for s in range(len(bounds) - 1):
        if s > 0:  # the pulse's map, each flight from its own state
            y = jnp.asarray(body.jump(np.asarray(y), np.full(len(y), s - 1)))
        ts = jnp.full(SAMPLES_PER_CALL, bounds[s + 1])
        ys, _, _, _ = run(y, bounds[s], bounds[s + 1], ts, params, rtol, atol)
        y = ys[:, -1]
    return np.asarray(y)
