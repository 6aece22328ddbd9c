"""A small document model rendered twice: Markdown (``report.md``, images linked) and a
self-contained HTML page (``report.html``, images embedded as data URIs).

The report is built once as a list of blocks (:class:`Heading`, :class:`Paragraph`,
:class:`Bullets`, :class:`Table`, :class:`Image`), so the two renderings always say the same.
Text is plain: each renderer escapes what its format needs (HTML's ``<``, ``>`` and ``&`` in
both, since Markdown passes raw HTML through: a spec's description or a variant's name must
never become markup in ``report.md``).
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Block", "Bullets", "Document", "Heading", "Image", "Paragraph", "Table"]


@dataclass(frozen=True)
class Heading:
    """A section heading, level 1 (title) to 4."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text."""

    text: str


@dataclass(frozen=True)
class Bullets:
    """A bulleted list."""

    items: Sequence[str]


@dataclass(frozen=True)
class Table:
    """A table: a header row and body rows of plain-text cells."""

    header: Sequence[str]
    rows: Sequence[Sequence[str]]


@dataclass(frozen=True)
class Image:
    """A figure: its PNG (shown), other files (linked) and caption; paths are relative to the
    document's folder."""

    title: str
    png: str
    caption: str
    others: Sequence[str] = ()


Block = Heading | Paragraph | Bullets | Table | Image


def _md(text: str) -> str:
    """Plain text for Markdown: raw HTML escaped (``&lt;script&gt;`` shows as typed)."""
    return html.escape(str(text), quote=False)


def _md_cell(text: str) -> str:
    return _md(text).replace("|", "\\|").replace("\n", " ")


@dataclass
class Document:
    """An ordered list of blocks."""

    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> None:
        """Append blocks."""
        self.blocks.extend(blocks)

    # --- Markdown ------------------------------------------------------------------------------
    def to_markdown(self) -> str:
        """The document as GitHub-flavoured Markdown."""
        out: list[str] = []
        for b in self.blocks:
            if isinstance(b, Heading):
                out.append(f"{'#' * b.level} {_md(b.text)}")
            elif isinstance(b, Paragraph):
                out.append(_md(b.text))
            elif isinstance(b, Bullets):
                out.append("\n".join(f"- {_md(item)}" for item in b.items))
            elif isinstance(b, Table):
                lines = [
                    "| " + " | ".join(_md_cell(h) for h in b.header) + " |",
                    "|" + "|".join(" --- " for _ in b.header) + "|",
                ]
                lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
                out.append("\n".join(lines))
            elif isinstance(b, Image):
                links = " · ".join(f"[{Path(o).suffix.lstrip('.').upper()}]({o})" for o in b.others)
                caption = f"*{_md(b.caption)}*" + (f" {links}" if links else "")
                out.append(f"![{_md(b.title)}]({b.png})\n\n{caption}")
        return "\n\n".join(out) + "\n"

    # --- HTML ----------------------------------------------------------------------------------
    def to_html(self, base: Path, title: str) -> str:
        """The document as one HTML page; PNGs (relative to ``base``) embedded as data URIs."""
        e = html.escape
        body: list[str] = []
        for b in self.blocks:
            if isinstance(b, Heading):
                body.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
            elif isinstance(b, Paragraph):
                body.append(f"<p>{e(b.text)}</p>")
            elif isinstance(b, Bullets):
                items = "".join(f"<li>{e(i)}</li>" for i in b.items)
                body.append(f"<ul>{items}</ul>")
            elif isinstance(b, Table):
                head = "".join(f"<th>{e(h)}</th>" for h in b.header)
                rows = "".join(
                    "<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in row) + "</tr>"
                    for row in b.rows
                )
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif isinstance(b, Image):
                data = base64.b64encode((base / b.png).read_bytes()).decode("ascii")
                links = " ".join(
                    f'<a href="{e(o)}">{e(Path(o).suffix.lstrip(".").upper())}</a>'
                    for o in b.others
                )
                body.append(
                    f'<figure><img alt="{e(b.title)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{e(b.caption)} {links}</figcaption></figure>"
                )
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{e(title)}</title><style>{_CSS}</style></head>\n<body>\n"
            + "\n".join(body)
            + "\n</body></html>\n"
        )


_CSS = (
    "body{font-family:system-ui,sans-serif;max-width:72em;margin:2em auto;padding:0 1em;"
    "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:.92em}"
    "th,td{border:1px solid #ccc;padding:.3em .55em;text-align:left;vertical-align:top}"
    "th{background:#f3f3f3}figure{margin:1.5em 0}img{max-width:100%}"
    "figcaption{font-size:.9em;color:#444}"
)
