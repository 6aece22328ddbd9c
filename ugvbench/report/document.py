"""A small document model rendered twice: Markdown (``report.md``, images linked) and a
self-contained HTML page (``report.html``, images embedded as data URIs).

The report is built once as a list of blocks (:class:`Heading`, :class:`Paragraph`,
:class:`Bullets`, :class:`Table`, :class:`Image`), so the two renderings always say the same.
Text is plain: each renderer escapes what its format needs, so that no text from a manifest, a
store, a spec or a name (a host name ``![t](//e.invalid/t.png)``, an error, a variant's name)
ever becomes markup. The Markdown renderer escapes through one function,
:func:`escape_markdown`: HTML's ``<``, ``>`` and ``&`` (Markdown passes raw HTML through) and
every character that can open a Markdown construct (links and images, emphasis, code, tables,
headings, lists, autolinks, math). The little markup the report means itself is spelt as
inline parts (:class:`Code`, :class:`Strong`) of a :data:`Span`, which each renderer writes in
its own format.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

__all__ = [
    "Block",
    "Bullets",
    "Code",
    "Document",
    "Heading",
    "Image",
    "Paragraph",
    "Span",
    "Strong",
    "Table",
    "escape_markdown",
]


@dataclass(frozen=True)
class Code:
    """Inline code (a command): Markdown's code span, HTML's ``<code>``; its text is shown as
    typed, whatever it holds."""

    text: str


@dataclass(frozen=True)
class Strong:
    """Strongly emphasised plain text."""

    text: str


#: Inline text: plain text, or a sequence of plain and marked-up parts.
Span = str | Code | Strong | tuple["str | Code | Strong", ...]


@dataclass(frozen=True)
class Heading:
    """A section heading, level 1 (title) to 4."""

    text: Span
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text (or a :data:`Span`)."""

    text: Span


@dataclass(frozen=True)
class Bullets:
    """A bulleted list."""

    items: Sequence[Span]


@dataclass(frozen=True)
class Table:
    """A table: a header row and body rows of plain-text cells (or :data:`Span` s)."""

    header: Sequence[Span]
    rows: Sequence[Sequence[Span]]


@dataclass(frozen=True)
class Image:
    """A figure: its PNG (shown), other files (linked) and caption; paths are relative to the
    document's folder."""

    title: str
    png: str
    caption: str
    others: Sequence[str] = ()


Block = Heading | Paragraph | Bullets | Table | Image


#: Characters that open a Markdown construct anywhere in a line (GitHub-flavoured: links and
#: images ``[`` ``]`` ``!``, emphasis ``*`` ``_``, code (a backtick), strikethrough ``~``, cells
#: of a table ``|``, headings ``#``, math ``$``), and the backslash itself. ``(`` and ``)`` are
#: left: they make a link only right after a ``]``, which is always escaped. ``<``, ``>`` and
#: ``&`` become HTML entities.
_MD_ANYWHERE = re.compile(r"([\\`*_\[\]!~|#$])")
#: What opens a block at the start of a line: a list item (``-``, ``+``, ``1.``, ``1)``) or a
#: setext underline (``=``).
_MD_LINE_START = re.compile(r"^([-+=])|^(\d+)([.)])")
#: Autolinks that GitHub makes of bare text: ``http://...`` and ``www....``.
_MD_AUTOLINK = re.compile(r"(?<=:)//|(?<=\bwww)\.", re.IGNORECASE)


def escape_markdown(text: object, start: bool = True) -> str:
    """Plain text as Markdown that renders as typed: raw HTML escaped (``&lt;script&gt;``),
    every character that could open a Markdown construct backslash-escaped (``\\[t\\]``),
    bare URLs kept from becoming links, and line breaks made spaces (a text is one line, so
    it cannot start a block of its own). ``start``: the text begins a line (a paragraph, a
    list item), where a list marker or an underline would also count. The one escape of every
    text the report and the README block write (:class:`Document`)."""
    out = re.sub(r"\s+", " ", str(text))  # line breaks and runs of spaces: one space
    if start:
        out = out.lstrip()
    out = html.escape(out, quote=False)
    out = _MD_ANYWHERE.sub(r"\\\1", out)
    out = _MD_AUTOLINK.sub(lambda m: "\\" + m.group(0), out)
    if start:
        out = _MD_LINE_START.sub(lambda m: f"\\{m[1]}" if m[1] else f"{m[2]}\\{m[3]}", out)
    return out


def _code_md(text: str, cell: bool) -> str:
    """A code span of ``text`` (shown as typed): fenced by more backticks than any run in it;
    in a table cell, ``|`` escaped (GitHub splits cells before it reads code spans)."""
    body = " ".join(str(text).split())
    runs = [len(r) for r in re.findall(r"`+", body)]
    fence = "`" * (max(runs, default=0) + 1)
    if body.startswith("`") or body.endswith("`"):
        body = f" {body} "
    if cell:
        body = body.replace("|", "\\|")
    return f"{fence}{body}{fence}"


def _md(text: Span, cell: bool = False) -> str:
    """Inline text for Markdown: plain text escaped (:func:`escape_markdown`), marked-up parts
    written as Markdown."""
    parts = text if isinstance(text, tuple) else (text,)
    out = []
    for i, part in enumerate(parts):
        if isinstance(part, Code):
            out.append(_code_md(part.text, cell))
        elif isinstance(part, Strong):
            out.append(f"**{escape_markdown(part.text, start=False).strip()}**")
        else:
            out.append(escape_markdown(part, start=i == 0 and not cell))
    return "".join(out).strip()


def _md_cell(text: Span) -> str:
    return _md(text, cell=True)


def _md_url(path: str) -> str:
    """A relative file path as a Markdown link destination: percent-encoded, so that no
    space, parenthesis or bracket in a folder's name ends the link."""
    return quote(str(path), safe="/")


def _html(text: Span) -> str:
    """Inline text for HTML: plain text escaped, marked-up parts as elements."""
    parts = text if isinstance(text, tuple) else (text,)
    out = []
    for part in parts:
        if isinstance(part, Code):
            out.append(f"<code>{html.escape(part.text)}</code>")
        elif isinstance(part, Strong):
            out.append(f"<strong>{html.escape(part.text)}</strong>")
        else:
            out.append(html.escape(str(part)))
    return "".join(out)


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
                links = " · ".join(
                    f"[{escape_markdown(Path(o).suffix.lstrip('.').upper())}]({_md_url(o)})"
                    for o in b.others
                )
                caption = f"*{_md(b.caption, cell=True)}*" + (f" {links}" if links else "")
                out.append(f"![{_md(b.title, cell=True)}]({_md_url(b.png)})\n\n{caption}")
        return "\n\n".join(out) + "\n"

    # --- HTML ----------------------------------------------------------------------------------
    def to_html(self, base: Path, title: str) -> str:
        """The document as one HTML page; PNGs (relative to ``base``) embedded as data URIs."""
        e = html.escape
        body: list[str] = []
        for b in self.blocks:
            if isinstance(b, Heading):
                body.append(f"<h{b.level}>{_html(b.text)}</h{b.level}>")
            elif isinstance(b, Paragraph):
                body.append(f"<p>{_html(b.text)}</p>")
            elif isinstance(b, Bullets):
                items = "".join(f"<li>{_html(i)}</li>" for i in b.items)
                body.append(f"<ul>{items}</ul>")
            elif isinstance(b, Table):
                head = "".join(f"<th>{_html(h)}</th>" for h in b.header)
                rows = "".join(
                    "<tr>" + "".join(f"<td>{_html(c)}</td>" for c in row) + "</tr>"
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
