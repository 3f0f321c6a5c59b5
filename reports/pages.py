"""Report pages: one per scenario and an index, each as self-contained HTML (figures
embedded as data URIs, readable offline) and as Markdown (figures beside it).

A page is a list of blocks, rendered twice: ("h", level, text), ("p", text),
("table", header, rows, row_classes), ("figure", path, caption).
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.6em 0 1.4em;font-size:0.88em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f2f2f2}
td:first-child,th:first-child{text-align:left}
tr.fail td{background:#fbe3e3}tr.pass td{background:#e6f4e6}
.verdict-fail{color:#b00;font-weight:bold}.verdict-pass{color:#070;font-weight:bold}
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


def fmt(value) -> str:
    """Numbers for tables: 4 significant digits, scientific where small or large."""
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


def render_html(title: str, blocks: list, *, embed: bool = True) -> str:
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             f"<style>{CSS}</style><script>{CHECK_IMAGES}</script></head><body>",
             f"<h1>{html.escape(title)}</h1>"]  # fmt: skip
    for block in blocks:
        kind = block[0]
        if kind == "h":
            parts.append(f"<h{block[1]}>{html.escape(block[2])}</h{block[1]}>")
        elif kind == "p":
            parts.append(f"<p>{block[1]}</p>")  # trusted: built by this module's callers
        elif kind == "table":
            _, header, rows, classes = block
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
            for row, cls in zip(rows, classes or [""] * len(rows), strict=True):
                cells = "".join(f"<td>{c if str(c).startswith('<a ') else html.escape(fmt(c))}</td>" for c in row)
                parts.append(f"<tr class='{cls}'>{cells}</tr>")
            parts.append("</table>")
        elif kind == "figure":
            _, path, caption = block
            src = _data_uri(path) if embed else html.escape(Path(path).name)
            parts.append(f"<figure><img src='{src}' alt='{html.escape(caption)}'>"
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip
    parts.append("</body></html>")
    return "\n".join(parts)


def render_markdown(title: str, blocks: list, base: Path) -> str:
    lines = [f"# {title}", ""]
    for block in blocks:
        kind = block[0]
        if kind == "h":
            lines += ["#" * block[1] + " " + block[2], ""]
        elif kind == "p":
            lines += [_strip_tags(block[1]), ""]
        elif kind == "table":
            _, header, rows, _ = block
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "---|" * len(header))
            lines += ["| " + " | ".join(_strip_tags(fmt(c)) for c in row) + " |" for row in rows]
            lines.append("")
        elif kind == "figure":
            _, path, caption = block
            rel = Path(path).resolve().relative_to(base.resolve())
            lines += [f"![{caption}]({rel.as_posix()})", ""]
    return "\n".join(lines)


def write_page(directory: Path, stem: str, title: str, blocks: list) -> tuple[Path, Path]:
    directory.mkdir(parents=True, exist_ok=True)
    html_path, md_path = directory / f"{stem}.html", directory / f"{stem}.md"
    html_path.write_text(render_html(title, blocks))
    md_path.write_text(render_markdown(title, blocks, directory))
    return html_path, md_path


def link(href: str, text: str) -> str:
    return f"<a href='{html.escape(href)}'>{html.escape(text)}</a>"


def _data_uri(path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode()


def _strip_tags(text: str) -> str:
    import re

    match = re.match(r"<a href='([^']*)'>(.*)</a>$", text)
    if match:
        return f"[{html.unescape(match.group(2))}]({html.unescape(match.group(1))})"
    return html.unescape(re.sub(r"<[^>]+>", "", text))
