"""Solver and law plugins that break their contracts, one way each (tests/test_plugin_faults.py):
each must be skipped with one warning, or fail its own run with one line, and leave every other
command working."""

from __future__ import annotations

import dataclasses

import numpy as np

from statetime.reference.scipy_ref import ScipySolver
from statetime.solvers import Solver, States


def a_function():
    return None


class Misnamed(ScipySolver):
    name = "not-misnamed"
    label = "misnamed"


class Gated(ScipySolver):
    name = "gated"
    label = "gated"
    gated = True


class BadOption(ScipySolver):
    name = "bad_option"
    label = "bad option"
    gate_reference = False
    options = {"rtol": "reference.no_such_key"}


class Raises(Solver):
    name = "raises"
    label = "raises"
    style = {}

    def _solve(self, run, info):
        raise ZeroDivisionError("a plugin bug")


class RaisesTypeError(Raises):
    name = "raises_type_error"

    def _solve(self, run, info):
        raise TypeError("a plugin bug of the type kind")


class ReturnsNone(Raises):
    name = "returns_none"

    def _solve(self, run, info):
        return None


class ShortRows(Raises):
    """States one row short of the run's sample rows."""

    name = "short_rows"

    def _solve(self, run, info):
        n = len(run.t) - 1
        return States(x=np.zeros((n, 3)), v=np.zeros((n, 3)), omega=np.zeros((n, 3)), dcm=np.tile(np.eye(3), (n, 1, 1)))


class NanSolve(ScipySolver):
    """Its own solve (not the template's) returning NaN states."""

    name = "nan_solve"
    label = "NaN"
    gate_reference = False

    def solve(self, scenario, **options):
        good = super().solve(scenario, **options)
        return dataclasses.replace(good, y=np.full_like(good.y, np.nan))


class NarrowTable(ScipySolver):
    """A trajectory whose aerodynamic columns are one short: 24 fields under 25 column names."""

    name = "narrow_table"
    label = "narrow"
    gate_reference = False

    def solve(self, scenario, **options):
        good = super().solve(scenario, **options)
        return dataclasses.replace(good, derived=good.derived[:, :2])


def failing_law(aero):
    raise KeyError("coefficients")
