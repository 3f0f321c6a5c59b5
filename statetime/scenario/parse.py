"""Typed reading of one TOML table with key paths for error messages."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import stat
import zlib
from pathlib import Path
from typing import Any, NoReturn

from statetime.errors import ScenarioError, did_you_mean

_MISSING = object()
BARE_KEY = re.compile(r"[A-Za-z0-9_-]+(\[\d+\])*")  # a bare key, with list indices

PERTURB_ULP = "STATETIME_PERTURB_ULP"  # the round-off test mode (make roundoff): see perturbed()
# the tables whose numbers the round-off mode perturbs: the flight's data (the top level's duration
# among them), not the solver's settings, tolerances and gates, which no machine computes
PHYSICAL_TABLES = ("duration", "craft", "environment", "aero", "initial", "pulses")


def perturb_ulps() -> int:
    """n of the round-off mode (``STATETIME_PERTURB_ULP``; 0: off)."""
    return int(os.environ.get(PERTURB_ULP, "0") or 0)


def perturbed_document(data: dict, source: str) -> dict:
    """A parsed scenario file with every float of its flight's tables (``PHYSICAL_TABLES``)
    :func:`perturbed`; the same document where the round-off mode is off."""
    ulps = perturb_ulps()
    if not ulps:
        return data

    def walk(value, key):
        if isinstance(value, dict):
            return {k: walk(v, f"{key}.{k}" if key else k) for k, v in value.items()}
        if isinstance(value, list):
            return [walk(v, f"{key}[{i}]") for i, v in enumerate(value)]
        return perturbed(value, f"{source}:{key}", ulps) if isinstance(value, float) else value

    return {k: walk(v, k) if k in PHYSICAL_TABLES else v for k, v in data.items()}


def perturbed(value: float, key: str, ulps: int) -> float:
    """``value`` moved by 1 to ``ulps`` ulp towards zero (0: ``value`` itself; :func:`perturb_ulps`
    reads it from ``STATETIME_PERTURB_ULP``), the count fixed by the key path (the file's name and
    the key), so that a run is repeatable wherever the checkout lies.

    This is the round-off test mode: every number of a scenario's flight (``PHYSICAL_TABLES``),
    in its file or in its tables, is read a few ulp off, as if another CPU, BLAS or compiler had
    produced the last bits of everything computed from it; a test whose verdict survives it does
    not hang on round-off. An exact zero stays zero: no machine changes it.
    """
    if not ulps or value == 0.0 or not math.isfinite(value):  # a non-finite value is refused as it is
        return value
    for _ in range(1 + zlib.crc32(key.encode()) % ulps):
        value = math.nextafter(value, 0.0)  # towards zero: a value at a bound (C11 = 1) stays inside it
    return value


class Table:
    """A view on one TOML table that checks types and remembers which keys were read.

    Parameters
    ----------
    data : dict
        The table's content (an empty dict for an absent table).
    path : str
        Key path of the table ("" for the top level, "craft" ...).
    source : str
        File name, for messages.
    """

    def __init__(self, data: Any, path: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(source, path, f"must be a table, got {type(data).__name__}")
        self.data = data
        self.path = path
        self.source = source
        self._read: set[str] = set()

    def key(self, name: str) -> str:
        """The key path of ``name`` in this table; a key that is not a bare TOML key ("a b",
        ".", a tab) is quoted as TOML quotes it, so that the path stays unambiguous."""
        if not isinstance(name, str) or not BARE_KEY.fullmatch(name):
            name = json.dumps(str(name), ensure_ascii=True)
        return f"{self.path}.{name}" if self.path else name

    def fail(self, name: str, message: str) -> NoReturn:
        raise ScenarioError(self.source, self.key(name), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = _MISSING, *, required: bool = False) -> Any:
        self._read.add(name)
        if name in self.data:
            return self.data[name]
        if required:
            self.fail(name, "is required")
        return default

    def unread(self) -> list[str]:
        """The keys that nothing has read yet (what :meth:`finish` refuses)."""
        return [name for name in self.data if name not in self._read]

    def finish(self) -> None:
        """Raise for the first key that nothing read (a typo or an unsupported key)."""
        for name in self.unread():
            self.fail(name, f"unknown key{did_you_mean(name, self._read)}")

    def table(self, name: str, *, required: bool = False) -> Table:
        value = self.raw(name, {}, required=required)
        return Table(value, self.key(name), self.source)

    def string(self, name: str, default: Any = _MISSING, *, required: bool = False) -> str:
        value = self.raw(name, default, required=required)
        if not isinstance(value, str):
            self.fail(name, f"must be a string, got {type(value).__name__}")
        return value

    def choice(self, name: str, options: tuple[str, ...], default: str) -> str:
        value = self.string(name, default)
        if value not in options:
            listed = ", ".join(repr(o) for o in options)
            self.fail(name, f"must be one of {listed}, got {value!r}{did_you_mean(value, options)}")
        return value

    def string_list(self, name: str, default: list[str]) -> list[str]:
        value = self.raw(name, default)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            self.fail(name, "must be a list of strings")
        return value

    def _check_number(self, key: str, value: Any, positive: bool, nonnegative: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(self.source, key, f"must be a number, got {type(value).__name__}")
        try:
            value = float(value)
        except OverflowError:  # an integer beyond a double (1 followed by 400 zeros)
            raise ScenarioError(self.source, key, "must be finite, got an integer beyond 1.8e308") from None
        if not math.isfinite(value):
            raise ScenarioError(self.source, key, f"must be finite, got {value}")
        if positive and value <= 0:
            raise ScenarioError(self.source, key, f"must be > 0, got {value}")
        if nonnegative and value < 0:
            raise ScenarioError(self.source, key, f"must be >= 0, got {value}")
        return value

    def number(
        self,
        name: str,
        default: Any = _MISSING,
        *,
        required: bool = False,
        positive: bool = False,
        nonnegative: bool = False,
    ) -> Any:
        value = self.raw(name, default, required=required)
        if value is None and default is None and name not in self.data:
            return None
        return self._check_number(self.key(name), value, positive, nonnegative)

    def integer(self, name: str, default: Any = _MISSING, *, required: bool = False, minimum: int | None = None,
                maximum: int | None = None) -> int:  # fmt: skip
        value = self.raw(name, default, required=required)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(name, f"must be an integer, got {type(value).__name__}")
        if minimum is not None and value < minimum:
            self.fail(name, f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            self.fail(name, f"must be <= {maximum}, got {value}" if value < 10**20 else
                      f"must be <= {maximum}, got about 1e{int(value.bit_length() * math.log10(2))}")  # fmt: skip
        return value

    def number_list(self, name: str, default: Any = _MISSING, *, required: bool = False) -> list[float]:
        value = self.raw(name, default, required=required)
        if not isinstance(value, list):
            self.fail(name, f"must be a list of numbers, got {type(value).__name__}")
        return [self._check_number(f"{self.key(name)}[{i}]", v, False, False) for i, v in enumerate(value)]

    def vector(self, name: str, size: int, default: Any = _MISSING, *, required: bool = False) -> list[float]:
        values = self.number_list(name, default, required=required)
        if len(values) != size:
            self.fail(name, f"must have {size} entries, got {len(values)}")
        return values

    def matrix(self, name: str, rows: int, cols: int) -> list[list[float]]:
        value = self.raw(name, required=True)
        if not isinstance(value, list) or len(value) != rows:
            self.fail(name, f"must be a {rows}x{cols} list of lists")
        out = []
        for i, row in enumerate(value):
            key = f"{self.key(name)}[{i}]"
            if not isinstance(row, list) or len(row) != cols:
                raise ScenarioError(self.source, key, f"must have {cols} entries")
            out.append([self._check_number(f"{key}[{j}]", v, False, False) for j, v in enumerate(row)])
        return out


MAX_SCENARIO_BYTES = 64 * 2**20  # a scenario file larger than this is not one (the 15 s pulse table is 30 KB)


def check_regular_file(path: Path, source: str, key: str, limit: int) -> None:
    """Refuse what would block or never end before it is read: a FIFO, a device (/dev/zero), a
    socket, or a file larger than ``limit`` bytes, or a path no file can have (a NUL in it). A
    missing file is left to the reader's message."""
    if "\0" in str(path):
        raise ScenarioError(source, key, f"{str(path)!r}: a path cannot hold a NUL character")
    try:
        info = path.stat()
    except OSError:
        return
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file (a pipe, a device or a socket)"
        raise ScenarioError(source, key, f"{path} is {kind}: give a file")
    if info.st_size > limit:
        raise ScenarioError(source, key, f"{path} has {info.st_size} bytes, more than any sane one ({limit}): not read")


def read_number_table(t: Table, name: str, path: Path, columns: tuple[str, ...], max_rows: int,
                      what: str) -> list[tuple[float, ...]]:  # fmt: skip
    """The rows of a CSV table of numbers with header ``columns`` (the pulse and the aerodynamic
    tables): refused before reading if it is not a regular file or too large, and every problem a
    ScenarioError naming the key ``name`` of table ``t``, the file and the line. Blank lines and
    comment lines (starting with ``#``, before or after the header) are skipped; at most ``max_rows``
    rows; every entry finite."""
    check_regular_file(path, t.source, t.key(name), MAX_SCENARIO_BYTES)
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # a byte-order mark is not a column
            rows = list(csv.reader(handle))
    except OSError as exc:
        t.fail(name, f"cannot read {what} {path} ({exc.strerror or exc})")
    except UnicodeDecodeError as exc:
        t.fail(name, f"{path}: not UTF-8 text (byte {exc.start})")
    except csv.Error as exc:
        t.fail(name, f"{path}: not a CSV table ({exc})")

    def skipped(row) -> bool:  # blank, or a comment
        return not row or not any(c.strip() for c in row) or row[0].lstrip().startswith("#")

    head = next((i for i, row in enumerate(rows) if not skipped(row)), None)
    if head is None or tuple(c.strip() for c in rows[head]) != columns:
        t.fail(name, f"{path}: header must be {','.join(columns)}")
    if len(rows) - 1 - head > max_rows:
        t.fail(name, f"{path}: {len(rows) - 1 - head} rows; at most {max_rows}")
    out, ulps = [], perturb_ulps()
    for line, row in enumerate(rows[head + 1 :], start=head + 2):
        if skipped(row):
            continue
        try:
            values = tuple(float(c) for c in row)
        except ValueError:
            t.fail(name, f"{path} line {line}: not a number")
        if len(values) != len(columns) or not all(math.isfinite(v) for v in values):
            t.fail(name, f"{path} line {line}: needs {len(columns)} finite numbers")
        out.append(tuple(perturbed(v, f"{path.name}:{line}:{i}", ulps) for i, v in enumerate(values)))
    return out
