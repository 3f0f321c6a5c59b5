"""Named exceptions of the project (one small module, as in pySDC ``core/errors.py``), and the
hint that their messages share."""

import difflib


class StatetimeError(Exception):
    """Base class of every error raised on purpose by this project."""


class ScenarioError(StatetimeError, ValueError):
    """A scenario file is unreadable or a key is missing, mistyped or impossible.

    The message always names the file and the key path, e.g. ``craft.inertia[1]``.
    """

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.detail = message
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.source, self.key, self.detail))


class ConvergenceError(StatetimeError, RuntimeError):
    """A nonlinear solve did not converge; the partial result is not a trajectory."""


class SolverError(StatetimeError, RuntimeError):
    """A solver failed for a reason other than Newton convergence (integrator, linear algebra)."""


class RunDataError(StatetimeError, ValueError):
    """Saved run files (trajectory.csv, run.json) are missing or malformed."""


class ResultError(SolverError):
    """A solve finished, but its result failed an a-posteriori check (``statetime.results.checks``):
    ``status`` is "unresolved", "out_of_model" or "failed"."""

    def __init__(self, status: str, message: str) -> None:
        self.status = status
        super().__init__(message)


class BudgetError(SolverError):
    """A solver spent its step or wall-time budget (``[limits]``) before the final time."""


class UsageError(StatetimeError):
    """Bad command-line arguments, environment variables or output folders (exit code 2)."""


class CallerError(UsageError, TypeError):
    """A caller's mistake in a call of the Python API (an option the solver does not take, an
    argument of the wrong type, an event function that raises or returns no number): raised to
    the caller, never recorded as a solver's failure. A TypeError, as Python's own are."""


class UnknownSolverError(UsageError, KeyError):
    """No solver is registered under the name asked for. A KeyError, as a lookup's is, but its message
    reads as the sentence it is (a KeyError's prints its key quoted) and names the known solvers."""

    __str__ = Exception.__str__


def did_you_mean(name: str, known) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known``, or ""."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
