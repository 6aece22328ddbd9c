"""The docs' generated tables of defaults: the environment's constants (docs/environment.md,
"Every constant") and every method's settings (docs/algorithms.md, "Every method's
defaults"), each made from the fields' declarations (:func:`ugvbench.fields.fields_markdown`)
with the one legend of source tags (:data:`ugvbench.fields.SOURCES`).

Each table lies between the markers :data:`BEGIN` and :data:`END` in its file;
``make docs-tables`` (``python -m ugvbench.docs_tables``) rewrites them, and a test fails while
a file's table is not the one its declarations give.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["BEGIN", "DOCS", "END", "generated", "stale", "update"]

BEGIN = "<!-- generated from the field declarations: `make docs-tables` rewrites it -->"
END = "<!-- end of the generated table -->"
#: The files that hold a generated table, relative to the repository's root.
DOCS = ("docs/environment.md", "docs/algorithms.md")


def generated() -> dict[str, str]:
    """The generated block of each file of :data:`DOCS` (without its markers)."""
    from ugvbench.algos.registry import configs_markdown
    from ugvbench.env.config import fields_markdown
    from ugvbench.fields import legend_markdown

    return {
        "docs/environment.md": f"{legend_markdown()}\n\n{fields_markdown()}",
        "docs/algorithms.md": configs_markdown(),
    }


def _split(text: str, name: str) -> tuple[str, str, str]:
    head, begin, rest = text.partition(BEGIN)
    body, end, tail = rest.partition(END)
    if not begin or not end:
        raise ValueError(f"{name}: no generated table (the lines {BEGIN!r} ... {END!r})")
    return head, body, tail


def _outdated(root: Path) -> list[tuple[str, str]]:
    """The files under ``root`` whose generated table is not the one the declarations give,
    each with its text as it should be."""
    out = []
    for name, block in generated().items():
        head, body, tail = _split((root / name).read_text(encoding="utf-8"), name)
        if body.strip("\n") != block:
            out.append((name, f"{head}{BEGIN}\n{block}\n{END}{tail}"))
    return out


def stale(root: Path) -> list[str]:
    """The files under ``root`` whose generated table is not the one the declarations give."""
    return [name for name, _ in _outdated(root)]


def update(root: Path) -> list[str]:
    """Rewrite the generated tables of the files under ``root``; the files changed."""
    changed = _outdated(root)
    for name, text in changed:
        (root / name).write_text(text, encoding="utf-8")
    return [name for name, _ in changed]


if __name__ == "__main__":  # pragma: no cover - make docs-tables
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd()
    for name in update(root):
        print(f"rewrote the table of {name}")
