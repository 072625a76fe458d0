"""Render report blocks (headings, paragraphs, tables, figures) as Markdown and self-contained HTML."""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Para:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[Any]]
    caption: str = ""


@dataclass
class Figure:
    png: bytes
    caption: str
    name: str


@dataclass
class Report:
    title: str
    blocks: list[Heading | Para | Table | Figure] = field(default_factory=list)

    def add(self, block: Heading | Para | Table | Figure) -> None:
        self.blocks.append(block)


def cell(v: Any, digits: int = 4) -> str:
    """Table cell text: floats to ``digits`` decimals, NaN/None as an em dash, inf as ∞."""
    if v is None:
        return "—"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if math.isinf(v):
            return "∞"
        return f"{v:.{digits}f}"
    return str(v)


def to_markdown(report: Report, figure_dir: str = "figures") -> str:
    out = [f"# {report.title}", ""]
    for b in report.blocks:
        if isinstance(b, Heading):
            out += ["#" * b.level + " " + b.text, ""]
        elif isinstance(b, Para):
            out += [b.text, ""]
        elif isinstance(b, Table):
            if b.caption:
                out += [f"**{b.caption}**", ""]
            out.append("| " + " | ".join(_md(h) for h in b.header) + " |")
            out.append("|" + "|".join("---" for _ in b.header) + "|")
            out += ["| " + " | ".join(_md(cell(c)) for c in row) + " |" for row in b.rows]
            out.append("")
        elif isinstance(b, Figure):
            out += [f"![{b.caption}]({figure_dir}/{b.name})", "", f"*{b.caption}*", ""]
    return "\n".join(out)


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}caption{text-align:left;font-weight:600;padding:4px 0}
td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eef}
td:first-child,th:first-child{text-align:left}figure{margin:1em 0}img{max-width:100%}
.bad{color:#b00;font-weight:600}.good{color:#070}
"""


def to_html(report: Report) -> str:
    """One HTML file; figures embedded as base64 PNG data URIs (no external resources)."""
    out = [
        "<!DOCTYPE html>",
        "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(report.title)}</h1>",
    ]
    for b in report.blocks:
        if isinstance(b, Heading):
            lvl = min(max(b.level, 2), 6)
            out.append(f"<h{lvl}>{html.escape(b.text)}</h{lvl}>")
        elif isinstance(b, Para):
            out.append(f"<p>{html.escape(b.text)}</p>")
        elif isinstance(b, Table):
            out.append("<table>")
            if b.caption:
                out.append(f"<caption>{html.escape(b.caption)}</caption>")
            out.append("<tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in b.header) + "</tr>")
            for row in b.rows:
                tds = []
                for c in row:
                    text = cell(c)
                    cls = (
                        " class='bad'"
                        if text.startswith("DISAGREES")
                        else (" class='good'" if text.startswith("agrees") else "")
                    )
                    tds.append(f"<td{cls}>{html.escape(text)}</td>")
                out.append("<tr>" + "".join(tds) + "</tr>")
            out.append("</table>")
        elif isinstance(b, Figure):
            data = base64.b64encode(b.png).decode("ascii")
            out.append(
                f"<figure><img alt='{html.escape(b.caption)}' src='data:image/png;base64,{data}'>"
                f"<figcaption>{html.escape(b.caption)}</figcaption></figure>"
            )
    out.append("</body></html>")
    return "\n".join(out)
