"""A structured report page: blocks of headings, paragraphs, tables and figures, with
inline spans for code, links and verdicts. :mod:`reports.compare.render` writes one page as
HTML and as Markdown; content never carries markup of either."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Code:
    """Inline code (a name, a hash, a path)."""

    text: str


@dataclass(frozen=True)
class Link:
    """A link to ``href`` (relative to the page) shown as ``text``."""

    href: str
    text: str


@dataclass(frozen=True)
class Verdict:
    """A scenario's or a suite's verdict, marked: one of VERDICTS (metrics.verdict)."""

    word: str


Inline = str | Code | Link | Verdict


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    parts: tuple[Inline, ...]

    @classmethod
    def of(cls, *parts: Inline) -> Paragraph:
        return cls(tuple(parts))


@dataclass(frozen=True)
class Table:
    """Rows of cells (numbers, strings, lists or :class:`Link`); ``row_classes`` marks
    rows "pass" or "fail" (or "")."""

    header: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    row_classes: tuple[str, ...] | None = None

    @classmethod
    def of(cls, header, rows, row_classes=None) -> Table:
        return cls(tuple(header), tuple(tuple(r) for r in rows), None if row_classes is None else tuple(row_classes))


@dataclass(frozen=True)
class Figure:
    path: Path
    caption: str


Block = Heading | Paragraph | Table | Figure


@dataclass(frozen=True)
class Page:
    title: str
    blocks: tuple[Block, ...] = field(default_factory=tuple)


def fmt(value) -> str:
    """Numbers for tables: 6 significant digits, scientific where small or large."""
    if isinstance(value, bool):
        return "PASS" if value else "FAIL"
    if isinstance(value, float):
        if value != value:
            return "-"
        if value == 0 or 1e-3 <= abs(value) < 1e5:
            return f"{value:.6g}"
        return f"{value:.3e}"
    if isinstance(value, (list, tuple)):
        return ", ".join(fmt(v) for v in value)
    return str(value)
