"""The result type that every solver returns, and its files (docs/scenarios.md, "Output files").

Arrays are time-first. A run holds its model's state ``y[n, n_y]`` in the model's order
(:attr:`statetime.models.Model.state`) and what the model derives from it, ``derived[n, d]``
(:attr:`statetime.models.Model.derived_columns`); :meth:`Trajectory.field` reads one field. For the
rigid body (the fields x, v, C, w) the named views ``x[n, 3]``, ``v``, ``omega``, ``dcm[n, 3, 3]`` and
the aerodynamic columns read the same arrays. A failed solve is a Trajectory with
``status == "failed"`` and no samples; it is written as run.json only, never as a trajectory.csv.

Files are written atomically (:mod:`statetime.running.outputs`): trajectory.csv first, under a
temporary name, then run.json, which records the model, the CSV's row count, final time and SHA-256;
:meth:`Trajectory.read` verifies them, so a cut, changed or orphaned file is an error, never
a result.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from statetime.errors import RunDataError, UsageError
from statetime.models import DEFAULT, model_class
from statetime.models.frames import orthogonality_defect
from statetime.results.interpolate import evaluation_rows, sampled_table
from statetime.running.outputs import file_digest, prepare_folder, read_json_object, write_atomic, write_text_atomic

RIGID_FIELDS = ("x", "v", "C", "w")  # the fields of a rigid body's run: its named views read them
AERO_COLUMNS = ("lift", "drag", "moment")
CONVERGED, FAILED = "converged", "failed"  # other statuses: "unresolved", "out_of_model" (statetime.results.checks)


@functools.cache
def model_columns(model: str) -> tuple[tuple[str, ...], object, tuple[str, ...]]:
    """(trajectory.csv's columns, the state layout, the derived columns) of the model named ``model``:
    the rows' time and side, the model's state in its order, then what the model derives from it. One
    component order everywhere a run's states are laid out."""
    cls = model_class(model)
    return ("t", "side", *cls.state.columns, *cls.derived_columns), cls.state, tuple(cls.derived_columns)


COLUMNS = model_columns(DEFAULT)[0]  # the rigid body's (x, v, C, w, then speed, lift, drag, moment, orth_defect)


@dataclass(frozen=True)
class Trajectory:
    """Sampled solution of one scenario by one solver.

    Attributes
    ----------
    t : ndarray, shape (n,) - s; a pulse time appears twice (pre-, then post-pulse).
    side : ndarray of int, shape (n,) - -1, +1 at pulse limits, 0 otherwise.
    y : ndarray, shape (n, n_y) - the model's state, in its fields' order (:meth:`field`).
    derived : ndarray, shape (n, d) - the model's derived columns (the rigid body's speed, lift,
        drag, moment and orthogonality defect).
    solver : solver name; model : the model's registry name (:mod:`statetime.models`).
    status : "converged" or "failed"; message : what happened, for the user.
    info : run facts for run.json (settings, costs, iterations, events).
    sol : the run's continuous solution (:class:`statetime.results.continuous.ContinuousSolution`),
        or None (a run read from disk, a solver without one): :meth:`at` then interpolates the samples.
    spin_rate : float or None - a rigid body's spin about d1 relative to D (rad/s, ``craft.spin_rate``);
        None for a failed run or a model without one.

    The rigid body's views: x, v (n, 3) in N (m, m/s); omega (n, 3), the angular velocity of the despun
    frame D in N, D components, rad/s (w1 stays near 0 while the body spins about d1: the body's own
    rate is :attr:`body_rate`); dcm (n, 3, 3), C = ^N C^D; aero (n, 3): lift (N), drag (N), moment (N m).
    """

    t: NDArray
    side: NDArray
    y: NDArray
    derived: NDArray
    solver: str
    status: str = CONVERGED
    message: str = ""
    info: dict = field(default_factory=dict)
    sol: Any = field(default=None, repr=False, compare=False)
    spin_rate: float | None = None
    model: str = DEFAULT

    def __getstate__(self) -> dict:
        # the continuous solution holds the solver's live objects (compiled functions, closures):
        # a Trajectory sent to another process keeps its samples and :meth:`at` interpolates them
        return {**self.__dict__, "sol": None}

    @property
    def ok(self) -> bool:
        """Whether this is a result: the solve converged and passed its a-posteriori checks
        (``status == "converged"``); otherwise ``status`` and ``message`` say why, and there are no
        samples."""
        return self.status == CONVERGED

    @property
    def success(self) -> bool:
        """Whether the solve converged and passed its checks (SciPy's ``OdeResult.success``)."""
        return self.ok

    def __repr__(self) -> str:
        """One line, not the arrays: solver, status, rows, time span and the message's first line."""
        span = f", t = {self.t[0]:.6g} .. {self.t[-1]:.6g} s" if len(self.t) else ""
        message = self.message.splitlines()[0] if self.message else ""
        short = message if len(message) <= 80 else message[:77] + "..."
        return (f"Trajectory(solver={self.solver!r}, status={self.status!r}, rows={len(self.t)}{span}"
                + (f", message={short!r}" if short else "") + ")")  # fmt: skip

    def _repr_html_(self) -> str:
        """The notebook's view: the same facts as :meth:`__repr__` as a small table."""
        import html

        rows = [("solver", self.solver), ("status", self.status), ("rows", str(len(self.t)))]
        if len(self.t):
            rows.append(("t", f"{self.t[0]:.6g} .. {self.t[-1]:.6g} s"))
            rows.append(("final state", ", ".join(f"{c} = {v:.6g}" for c, v in zip(self.layout.columns, self.y[-1],
                                                                               strict=True))))  # fmt: skip
        if self.message:
            rows.append(("message", self.message))
        cells = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                        for k, v in rows)  # fmt: skip
        return f"<table><caption>Trajectory</caption>{cells}</table>"

    def at(self, t, side=1) -> Trajectory:
        """The states at ``t`` (s; a number or an array inside the flight) as a Trajectory of those
        rows, from the run's continuous solution (:attr:`sol_kind` says which, and
        :mod:`statetime.results.continuous` how accurate it is). At a pulse time ``side`` = -1 is the
        pre-pulse limit and +1 (the default) the post-pulse one."""
        if self.sol is not None:
            return self.sol(t, side)
        pulse_times = np.unique(self.t[self.side != 0])
        if not self.ok or len(self.t) < 2:
            raise UsageError(f"{self.solver}: a run without samples has no states to evaluate")
        t, side = evaluation_rows(t, side, pulse_times, float(self.t[-1]))
        table = sampled_table(self.t, self.side, self.table(), t, side, hermite_pairs(self.layout))
        return Trajectory.from_table(table, self.solver, spin_rate=self.spin_rate, model=self.model)

    @classmethod
    def from_table(cls, data: NDArray, solver: str, model: str = DEFAULT, **fields) -> Trajectory:
        """The Trajectory of rows of trajectory.csv's table (n, 2 + n_y + d), in the columns of
        :func:`model_columns` (:meth:`table`'s inverse)."""
        size = model_columns(model)[1].size
        return cls(t=data[:, 0], side=data[:, 1].astype(int), y=data[:, 2 : 2 + size], derived=data[:, 2 + size :],
                   solver=solver, model=model, **fields)  # fmt: skip

    def final_words(self) -> str:
        """The final state in words: a rigid body's height (``x1(T) = 1.234567 m``), another model's
        every column of its state (``theta(T) = 0.3 rad, omega(T) = -1.2 rad/s``)."""
        if self.rigid:
            return f"x1(T) = {self.x[-1, 0]:.6f} m"
        layout = self.layout
        return ", ".join(f"{c}(T) = {v:.9g} {u}" for c, v, u in zip(layout.columns, self.y[-1], layout.units,
                                                                      strict=True))  # fmt: skip

    @classmethod
    def of_rigid_body(cls, t, side, x, v, omega, dcm, aero, solver: str, **fields) -> Trajectory:
        """The Trajectory of a rigid body's arrays (the named views' shapes: x, v, omega (n, 3), dcm
        (n, 3, 3), aero (n, 3): lift, drag, moment), its speed and orthogonality defect derived."""
        _, layout, derived = model_columns(DEFAULT)
        n = len(t)
        y = np.empty((n, layout.size))
        for name, value in zip(RIGID_FIELDS, (x, v, dcm, omega), strict=True):
            y[:, layout[name]] = np.asarray(value, dtype=float).reshape(n, -1)
        dcm = np.asarray(dcm, dtype=float).reshape(n, 3, 3)
        values = {"speed": np.linalg.norm(np.asarray(v, dtype=float), axis=1), "orth_defect": orthogonality_defect(dcm),
                  **dict(zip(AERO_COLUMNS, np.asarray(aero, dtype=float).reshape(n, 3).T, strict=True))}  # fmt: skip
        return cls(t=np.asarray(t, dtype=float), side=np.asarray(side, dtype=int), y=y,
                   derived=np.column_stack([values[c] for c in derived]), solver=solver, **fields)  # fmt: skip

    @property
    def layout(self):
        """The model's state layout (:class:`statetime.models.StateLayout`): its fields and their slots in y."""
        return model_columns(self.model)[1]

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns of :meth:`table` (and trajectory.csv): t, side, the state's, the derived ones."""
        return model_columns(self.model)[0]

    @property
    def rigid(self) -> bool:
        """Whether the run's state has the rigid body's fields x, v, C, w (and with them its named views)."""
        names = {f.name for f in self.layout.fields}
        return all(name in names for name in RIGID_FIELDS)

    def field(self, name: str) -> NDArray:
        """The values of the state's field ``name`` (n, size): a view of :attr:`y`."""
        try:
            return self.y[:, self.layout[name]]
        except KeyError:
            fields = ", ".join(f.name for f in self.layout.fields)
            raise UsageError(f"model {self.model!r} has no field {name!r}; its fields: {fields}") from None

    def column(self, name: str) -> NDArray:
        """One column of :meth:`table` by its name (n,): a component of the state or a derived column."""
        if name not in self.columns:
            raise UsageError(f"model {self.model!r} has no column {name!r}; its columns: {', '.join(self.columns)}")
        # one column of t, side, y or derived: a view, not the whole table built for it
        at, size = self.columns.index(name), self.layout.size
        if at < 2:
            return self.t if at == 0 else self.side
        return self.y[:, at - 2] if at < 2 + size else self.derived[:, at - 2 - size]

    def _derived(self, name: str) -> NDArray:
        columns = model_columns(self.model)[2]
        if name not in columns:
            raise UsageError(f"model {self.model!r} derives no {name!r}; it derives: {', '.join(columns) or 'nothing'}")
        return self.derived[:, columns.index(name)]

    @property
    def x(self) -> NDArray:
        """A rigid body's position (n, 3), m, in N."""
        return self.field("x")

    @property
    def v(self) -> NDArray:
        """A rigid body's velocity (n, 3), m/s, in N."""
        return self.field("v")

    @property
    def omega(self) -> NDArray:
        """A rigid body's despun angular velocity (n, 3), rad/s, D components (its field w)."""
        return self.field("w")

    @property
    def dcm(self) -> NDArray:
        """A rigid body's attitude C = ^N C^D (n, 3, 3) (its field C, row-major)."""
        return self.field("C").reshape(-1, 3, 3)

    @property
    def aero(self) -> NDArray:
        """A rigid body's lift (N), drag (N) and moment (N m) (n, 3)."""
        return np.column_stack([self._derived(name) for name in AERO_COLUMNS]) if len(self.t) else np.zeros((0, 3))

    @property
    def counts(self) -> dict:
        """The solver's work, SciPy's names where they mean the same: ``nfev`` (right-hand side or
        residual evaluations), ``njev`` (Jacobian evaluations), ``nlu`` (LU factorisations),
        ``steps`` (the budget's units: steps, Newton iterations); a solver's own, such as
        ``newton_iterations``; None where the solver does not count it."""
        return dict(self.info.get("counts", {}))

    @property
    def nfev(self) -> int | None:
        """Right-hand side (a marcher) or residual (state-time) evaluations, as ``OdeResult.nfev``;
        None where the solver does not count them."""
        return self.counts.get("nfev")

    @property
    def njev(self) -> int | None:
        """Jacobian evaluations, as ``OdeResult.njev``; None where the solver does not count them."""
        return self.counts.get("njev")

    @property
    def nlu(self) -> int | None:
        """LU factorisations (a state-time solve's: one per Jacobian of the whole system it factors), as
        ``OdeResult.nlu``; None where the solver does not count them."""
        return self.counts.get("nlu")

    @property
    def sol_kind(self) -> str:
        """What :meth:`at` evaluates: "element polynomials", "dense output" or "interpolated samples"."""
        return self.sol.kind if self.sol is not None else "interpolated samples"

    @property
    def body_rate(self) -> NDArray:
        """The body's angular velocity in N, D components (n, 3), rad/s: Omega = omega + spin_rate d1
        (formulation.md, section 1), what a rate gyro on the body's axes would read after despinning."""
        if self.spin_rate is None:
            raise UsageError(f"{self.solver}: a run without samples (or read from a run.json that does not record "
                             "spin_rate) has no body rate")  # fmt: skip
        rate = np.array(self.omega, dtype=float, copy=True)
        rate[:, 0] += self.spin_rate
        return rate

    @property
    def t_events(self) -> list[NDArray]:
        """Per event function asked for (``events=``), the times it occurred at (s), as SciPy's."""
        return [np.asarray(e["t"], dtype=float) for e in self.info.get("events", [])]

    @property
    def y_events(self) -> list[NDArray]:
        """Per event function, the states (k, n_y) at its occurrences (:attr:`y`'s layout)."""
        size = self.layout.size
        return [np.asarray(e["y"], dtype=float).reshape(-1, size) for e in self.info.get("events", [])]

    @property
    def speed(self) -> NDArray:
        """The speed |v| (n,), m/s."""
        return np.linalg.norm(self.v, axis=-1)

    @property
    def orth_defect(self) -> NDArray:
        """How far C is from a rotation (n,): the Frobenius norm of C^T C - I."""
        return orthogonality_defect(self.dcm)

    @property
    def lift(self) -> NDArray:
        """Lift (n,), N."""
        return self._derived("lift")

    @property
    def drag(self) -> NDArray:
        """Drag (n,), N."""
        return self._derived("drag")

    @property
    def moment(self) -> NDArray:
        """Pitching moment (n,), N m."""
        return self._derived("moment")

    @classmethod
    def failed(cls, solver: str, message: str, info: dict | None = None, status: str = FAILED,
               model: str = DEFAULT) -> Trajectory:  # fmt: skip
        """A failed solve (or a result that failed its checks, with that ``status``): no
        samples, a message that says what to try."""
        _, layout, derived = model_columns(model)
        return cls(t=np.zeros(0), side=np.zeros(0, dtype=int), y=np.zeros((0, layout.size)),
                   derived=np.zeros((0, len(derived))), solver=solver, status=status, message=message,
                   info=dict(info or {}), model=model)  # fmt: skip

    def table(self) -> NDArray:
        """The rows of trajectory.csv, shape (n, 2 + n_y + d), in :attr:`columns` order."""
        return np.column_stack((self.t, self.side, self.y, self.derived))

    def to_dataframe(self):
        """The samples as a pandas DataFrame with the columns of trajectory.csv (float64, and
        ``side`` as int8: -1 the pre-pulse limit, +1 the post-pulse limit, 0 elsewhere).

        A pulse time appears in two rows (pre-pulse first), so ``t`` is not a unique index. One
        value per time: ``df[df.side >= 0]`` (post-pulse at pulses: the state that the next
        interval starts from) or ``df[df.side <= 0]`` (pre-pulse). A failed solve has no rows.
        """
        import pandas as pd

        columns = self.columns
        frame = pd.DataFrame(self.table() if len(self.t) else np.zeros((0, len(columns))), columns=list(columns))
        return frame.astype({"side": "int8"})

    def to_xarray(self):
        """The samples as an xarray Dataset (the optional extra ``statetime[xarray]``): dimensions
        ``t`` (s, each sample time once), ``side`` (-1 the pre-pulse limit, +1 the post-pulse one;
        away from pulses both hold the same state) and ``axis`` / ``row``, ``col`` (1-3); variables
        x, v (N), omega (D), dcm, lift, drag, moment, speed, each with its ``units``; the run's solver,
        status and message as attributes. ``ds.sel(side=1)`` is the flight as the next interval starts it."""
        import xarray as xr

        times, index = np.unique(self.t, return_inverse=True)
        sides = np.array([-1, 1])
        on = {(-1): [0], 0: [0, 1], 1: [1]}

        def gridded(values: NDArray) -> NDArray:
            out = np.full((len(times), 2, *values.shape[1:]), np.nan)
            for side, columns in on.items():  # three row kinds, not a loop over rows
                rows = self.side == side
                for column in columns:
                    out[index[rows], column] = values[rows]
            return out

        if not self.rigid:
            return self._fields_dataset(xr, gridded, times, sides)
        axis = ("t", "side", "axis")
        variables = {
            "x": (axis, gridded(self.x), {"units": "m", "long_name": "position in N"}),
            "v": (axis, gridded(self.v), {"units": "m/s", "long_name": "velocity in N"}),
            "omega": (axis, gridded(self.omega), {"units": "rad/s", "long_name": "angular velocity, D components"}),
            "dcm": (("t", "side", "row", "col"), gridded(self.dcm), {"units": "1", "long_name": "C = ^N C^D"}),
            **self._body_rate_variable(axis, gridded),
            "speed": (("t", "side"), gridded(self.speed), {"units": "m/s"}),
            "lift": (("t", "side"), gridded(self.lift), {"units": "N"}),
            "drag": (("t", "side"), gridded(self.drag), {"units": "N"}),
            "moment": (("t", "side"), gridded(self.moment), {"units": "N m"}),
        }
        coords = {"t": ("t", times, {"units": "s"}), "side": ("side", sides), "axis": [1, 2, 3], "row": [1, 2, 3],
                  "col": [1, 2, 3]}  # fmt: skip
        return xr.Dataset(variables, coords=coords,
                          attrs={"solver": self.solver, "status": self.status, "message": self.message})  # fmt: skip

    def _fields_dataset(self, xr, gridded, times, sides):
        """A model's fields as variables: a field of one value on (t, side), of several on
        (t, side, <name>_component); its derived columns on (t, side)."""
        variables, coords = {}, {"t": ("t", times, {"units": "s"}), "side": ("side", sides)}
        for f in self.layout.fields:
            values = self.field(f.name)
            meaning = {"units": f.unit, "long_name": f.meaning}
            if f.size == 1:
                variables[f.name] = (("t", "side"), gridded(values[:, 0]), meaning)
            else:
                dim = f"{f.name}_component"
                variables[f.name] = (("t", "side", dim), gridded(values), meaning)
                coords[dim] = list(f.components)
        for i, name in enumerate(model_columns(self.model)[2]):
            variables[name] = (("t", "side"), gridded(self.derived[:, i]), {})
        return xr.Dataset(variables, coords=coords,
                          attrs={"solver": self.solver, "status": self.status, "message": self.message,
                                 "model": self.model})  # fmt: skip

    def _body_rate_variable(self, axis, gridded) -> dict:
        if self.spin_rate is None:
            return {}
        meaning = {"units": "rad/s", "long_name": "the body's angular velocity, D components"}
        return {"body_rate": (axis, gridded(self.body_rate), meaning)}

    def write(self, directory: str | Path, scenario=None) -> Path:
        """Write run.json and, for a converged solve, trajectory.csv into ``directory``
        (atomically: see the module docstring). An OSError names the file it was writing."""
        directory = prepare_folder(Path(directory))
        try:
            return self._write(directory, scenario)
        except OSError as exc:
            if exc.filename is None:  # a write that fails (a full disk) names no file of its own
                raise OSError(exc.errno, exc.strerror or str(exc), str(directory / "trajectory.csv")) from None
            raise

    def _write(self, directory: Path, scenario) -> Path:
        record = {"solver": self.solver, "status": self.status, "message": self.message, "model": self.model}
        if scenario is not None:
            record["scenario"] = {"name": scenario.name, "content_hash": scenario.content_hash,
                                  "source": scenario.source}  # fmt: skip
        run_json, csv_path = directory / "run.json", directory / "trajectory.csv"
        run_json.unlink(missing_ok=True)  # no run.json may describe a CSV that is being replaced
        if self.ok:
            digest = {}

            def write_csv(partial: Path) -> None:
                np.savetxt(partial, self.table(), delimiter=",", header=",".join(self.columns), comments="",
                           fmt="%.17g")  # fmt: skip
                digest["sha256"] = file_digest(partial)

            write_atomic(csv_path, write_csv)
            record["trajectory"] = {"file": csv_path.name, "rows": len(self.t), "t_end": float(self.t[-1]),
                                    "sha256": digest["sha256"]}  # fmt: skip
        else:
            csv_path.unlink(missing_ok=True)
        record.update(self.info)
        if self.spin_rate is not None:
            record["spin_rate"] = float(self.spin_rate)
        write_text_atomic(run_json, json.dumps(jsonable(record), indent=2) + "\n")
        return directory

    @classmethod
    def read(cls, directory: str | Path) -> Trajectory:
        """Read a run written by :meth:`write`, verifying the trajectory against run.json
        (rows, final time, checksum). Raises RunDataError naming the damaged file."""
        directory = Path(directory)
        record = read_record(directory / "run.json")
        solver, status, message = record.pop("solver"), record.pop("status"), record.pop("message", "")
        model = record.pop("model", DEFAULT)  # a run written before runs named their model: the rigid body's
        try:
            columns = model_columns(str(model))[0]
        except Exception as exc:  # a model plugin that is not installed here
            raise RunDataError(
                f"{directory / 'run.json'}: the run's model {model!r} cannot be loaded ({exc})"
            ) from None
        if status != CONVERGED:
            return cls.failed(solver, str(message), record, status=status, model=model)
        path = directory / "trajectory.csv"
        expected = record.pop("trajectory", None)
        if not isinstance(expected, dict) or not {"rows", "sha256", "t_end"} <= set(expected):
            raise RunDataError(f"{directory / 'run.json'}: a converged run without the trajectory's row count and "
                               "checksum (damaged, or written by an older statetime): rerun it")  # fmt: skip
        if not path.is_file():
            raise RunDataError(f"{path}: missing, though {directory / 'run.json'} says converged")
        if file_digest(path) != expected["sha256"]:
            raise RunDataError(f"{path}: damaged (its SHA-256 differs from the one in run.json: cut or changed "
                               "after the run)")  # fmt: skip
        try:
            with path.open(encoding="utf-8") as handle:
                header = handle.readline().strip().split(",")
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except (OSError, ValueError) as exc:
            raise RunDataError(f"{path}: cannot read ({exc})") from None
        if sorted(header) != sorted(columns) or data.shape[1] != len(columns):
            raise RunDataError(f"{path}: header must be {','.join(columns)}")
        # by name: a run written before the columns took the state's order (w before C) reads alike
        data = data[:, [header.index(name) for name in columns]]
        if len(data) != expected["rows"] or data[-1, 0] != expected["t_end"]:
            raise RunDataError(f"{path}: {len(data)} rows ending at t = {data[-1, 0]:g} s; run.json says "
                               f"{expected['rows']} rows ending at {expected['t_end']:g} s")  # fmt: skip
        spin_rate = record.pop("spin_rate", None)
        spin_rate = float(spin_rate) if isinstance(spin_rate, int | float) else None
        return cls.from_table(data, solver, model, status=status, message=message, info=record, spin_rate=spin_rate)


def hermite_pairs(layout) -> tuple[tuple[slice, slice], ...]:
    """The (value, derivative) column pairs of a run's table that interpolate as Hermite cubics: the
    one position field and the one velocity field of a layout (its derivative, by their roles), and
    the one angle field and the one rate field, where they have the same size; none else."""
    pairs = []
    for value, derivative in (("position", "velocity"), ("angle", "rate")):
        a, b = layout.of_role(value), layout.of_role(derivative)
        if len(a) == 1 and len(b) == 1 and a[0].size == b[0].size:
            sa, sb = layout[a[0].name], layout[b[0].name]
            pairs.append((slice(2 + sa.start, 2 + sa.stop), slice(2 + sb.start, 2 + sb.stop)))
    return tuple(pairs)


def read_record(path: Path) -> dict:
    """A run.json as a dict with string ``solver`` and ``status``; RunDataError naming the
    file for anything else (missing, not UTF-8, not JSON, not an object, keys missing)."""
    record = read_json_object(path)
    for key in ("solver", "status"):
        if not isinstance(record.get(key), str):
            raise RunDataError(f"{path}: no {key!r} string: damaged")
    return record


def jsonable(value):
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value
