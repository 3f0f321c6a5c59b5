"""Render a :class:`~reports.compare.page.Page` as self-contained HTML (figures embedded as
data URIs, readable offline) and as Markdown (figures beside it)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from statetime.reports.compare.page import Code, Figure, Heading, Link, Page, Paragraph, Table, Verdict, fmt
from statetime.running.outputs import write_text_atomic

CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.6em 0 1.4em;font-size:0.88em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f2f2f2}
td:first-child,th:first-child{text-align:left}
tr.fail td{background:#fbe3e3}tr.pass td{background:#e6f4e6}tr.warn td{background:#fff4d6}
.verdict-fail{color:#b00;font-weight:bold}.verdict-pass{color:#070;font-weight:bold}.verdict-incomplete{color:#b60;font-weight:bold}.verdict-no-gates{color:#555;font-weight:bold}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.85em;color:#555}code{background:#f5f5f5;padding:0 3px}
"""
# Marks the page once every image has decoded, so a headless browser can check them.
CHECK_IMAGES = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-total', imgs.length);
  document.body.setAttribute('data-images-loaded', ok);
});
"""


def _html_inline(part) -> str:
    if isinstance(part, Code):
        return f"<code>{html.escape(part.text)}</code>"
    if isinstance(part, Link):
        return f"<a href='{html.escape(part.href)}'>{html.escape(part.text)}</a>"
    if isinstance(part, Verdict):
        return f"<span class='verdict-{part.word.lower().replace(' ', '-')}'>{part.word}</span>"
    return html.escape(fmt(part))


def md_text(text: str) -> str:
    """Plain text for a Markdown page: as inert there as html.escape makes it in HTML (a scenario's
    description may hold ``<script>`` or ``[x](javascript:...)``): the HTML characters as entities,
    every Markdown metacharacter backslash-escaped, line breaks as spaces."""
    text = str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    text = " ".join(text.splitlines())
    return _MD_SPECIAL.sub(lambda m: "\\" + m.group(), text)


_MD_SPECIAL = re.compile(r"[\\`*_{}\[\]()#+!|~]")


def _md_code(text: str) -> str:
    """An inline code span that its text cannot end: more backticks around it than it holds in a row."""
    text = " ".join(str(text).splitlines())
    fence = "`" * (max((len(run) for run in re.findall("`+", text)), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _md_inline(part) -> str:
    if isinstance(part, Code):
        return _md_code(part.text)
    if isinstance(part, Link):
        return f"[{md_text(part.text)}](<{part.href.replace('>', '%3E').replace('<', '%3C')}>)"
    if isinstance(part, Verdict):
        return f"**{part.word}**"
    return md_text(fmt(part))


def render_html(page: Page, *, embed: bool = True) -> str:
    title = html.escape(page.title)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>",
             f"<style>{CSS}</style><script>{CHECK_IMAGES}</script></head><body>", f"<h1>{title}</h1>"]  # fmt: skip
    for block in page.blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append("<p>" + "".join(_html_inline(p) for p in block.parts) + "</p>")
        elif isinstance(block, Table):
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in block.header) + "</tr>")
            for row, cls in zip(block.rows, block.row_classes or [""] * len(block.rows), strict=True):
                cells = "".join(f"<td>{_html_inline(c)}</td>" for c in row)
                parts.append(f"<tr class='{cls}'>{cells}</tr>")
            parts.append("</table>")
        elif isinstance(block, Figure):
            src = _data_uri(block.path) if embed else html.escape(Path(block.path).name)
            caption = html.escape(block.caption)
            vector = Path(block.path).with_suffix(".svg")
            link = f" (<a href='{html.escape(vector.name)}'>SVG</a>)" if vector.is_file() and not embed else ""
            parts.append(f"<figure><img src='{src}' alt='{caption}'><figcaption>{caption}{link}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def render_markdown(page: Page, base: Path) -> str:
    lines = [f"# {md_text(page.title)}", ""]
    for block in page.blocks:
        if isinstance(block, Heading):
            lines += ["#" * block.level + " " + md_text(block.text), ""]
        elif isinstance(block, Paragraph):
            lines += ["".join(_md_inline(p) for p in block.parts), ""]
        elif isinstance(block, Table):
            lines.append("| " + " | ".join(md_text(h) for h in block.header) + " |")
            lines.append("|" + "---|" * len(block.header))
            lines += ["| " + " | ".join(_md_inline(c) for c in row) + " |" for row in block.rows]
            lines.append("")
        elif isinstance(block, Figure):
            rel = Path(block.path).resolve().relative_to(base.resolve())
            vector = Path(block.path).with_suffix(".svg")
            link = f" ([SVG]({rel.with_suffix('.svg').as_posix()}))" if vector.is_file() else ""
            lines += [f"![{md_text(block.caption)}]({rel.as_posix()}){link}", ""]
    return "\n".join(lines)


def write_page(directory: Path, stem: str, page: Page) -> tuple[Path, Path]:
    """Write ``stem``.html and ``stem``.md into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    html_path, md_path = directory / f"{stem}.html", directory / f"{stem}.md"
    write_text_atomic(html_path, render_html(page))
    write_text_atomic(md_path, render_markdown(page, directory))
    return html_path, md_path


def _data_uri(path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode()
