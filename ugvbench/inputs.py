"""Bounded reading of what the commands are given: JSON and TOML of bounded nesting, paths of
bounded length.

Every JSON and TOML text ugvbench parses (run manifests, ``store.json``, ``bundle.json`` and a
bundle's ``manifests.json``, timings files, ``--set`` / ``--env`` values, specs,
``pyproject.toml``) goes through :func:`load_json` or :func:`load_toml`. They refuse a text
nested deeper than :data:`MAX_DEPTH` levels (arrays, objects, inline tables, dotted keys)
before the parser recurses into it, with a :class:`NestingError` naming the line and column:
the parsers of the standard library recurse once per level and end in ``RecursionError`` a
thousand levels down, and so would the code that walks what they return. The files ugvbench
writes are at most 8 levels deep.

:func:`path_problem` says why a path cannot name a file here: a component longer than the
filesystem's ``NAME_MAX`` (255 bytes on Linux), or a whole path (made absolute) longer than
:data:`MAX_PATH_BYTES`, ``PATH_MAX`` (4,096) less :data:`PATH_ROOM` for the files a command
writes beneath it.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_DEPTH",
    "MAX_PATH_BYTES",
    "NAME_MAX",
    "PATH_ROOM",
    "JSONNestingError",
    "NestingError",
    "TOMLNestingError",
    "load_json",
    "load_toml",
    "path_problem",
]

#: The deepest nesting of arrays and objects (tables) accepted in a JSON or TOML text.
MAX_DEPTH = 64
#: The longest path component (bytes) where the filesystem does not say (Linux's NAME_MAX).
NAME_MAX = 255
#: Room left under a path given on the command line for what is written beneath it (an
#: experiment's folder, a kind's folder, a run id of up to 128 characters, a temporary name).
PATH_ROOM = 512
#: The longest path accepted (bytes, made absolute): Linux's PATH_MAX less :data:`PATH_ROOM`.
MAX_PATH_BYTES = 4096 - PATH_ROOM


class NestingError(ValueError):
    """A JSON or TOML text nested deeper than :data:`MAX_DEPTH`; the message says where."""


class JSONNestingError(NestingError, json.JSONDecodeError):
    """:class:`NestingError` of a JSON text (a ``JSONDecodeError``, as its callers expect)."""


class TOMLNestingError(NestingError, tomllib.TOMLDecodeError):
    """:class:`NestingError` of a TOML text (a ``TOMLDecodeError``, as its callers expect)."""


def _too_deep(max_depth: int) -> str:
    return f"nested more than {max_depth} levels deep, past the bound ugvbench reads"


# a JSON string (escapes included; an unterminated one runs to the end) or a bracket
_JSON_TOKENS = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?|[\[\]{}]', re.DOTALL)
# TOML's four kinds of string, a comment, or a bracket
_TOML_TOKENS = re.compile(
    r'"""(?:[^\\]|\\.)*?(?:"""|\Z)|\'\'\'.*?(?:\'\'\'|\Z)|"[^"\\\n]*(?:\\.[^"\\\n]*)*"?'
    r"|'[^'\n]*'?|#[^\n]*|[\[\]{}]",
    re.DOTALL,
)


def _deepest(text: str, tokens: re.Pattern[str], max_depth: int) -> int | None:
    """The offset where ``text``'s brackets (outside strings and comments) first open more than
    ``max_depth`` levels, or None."""
    depth = 0
    for m in tokens.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > max_depth:
                return m.start()
        elif c in "]}":
            depth = max(depth - 1, 0)
    return None


def _depth_exceeds(value: Any, max_depth: int) -> bool:
    """Whether a parsed value nests lists and dicts deeper than ``max_depth`` (no recursion)."""
    stack = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            if d > max_depth:
                return True
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return False


def load_json(data: str | bytes, max_depth: int = MAX_DEPTH) -> Any:
    """``json.loads(data)``, refusing a text nested deeper than ``max_depth`` before parsing it
    (:class:`JSONNestingError`); every error is a ``JSONDecodeError`` (an integer of more than
    4,300 digits too) or, for bytes, a ``UnicodeDecodeError``."""
    text = (
        data.decode(json.detect_encoding(data), "surrogatepass")
        if isinstance(data, bytes)
        else data
    )
    at = _deepest(text, _JSON_TOKENS, max_depth)
    if at is not None:
        raise JSONNestingError(_too_deep(max_depth), text, at)
    try:
        return json.loads(text)
    except RecursionError:  # not reached below the bound; a guard all the same
        raise JSONNestingError(_too_deep(max_depth), text, 0) from None
    except json.JSONDecodeError:
        raise
    except ValueError as err:  # an integer past Python's 4,300 digits
        raise json.JSONDecodeError(f"a value that cannot be read ({err})", text, 0) from None


def _where(text: str, at: int) -> str:
    line = text.count("\n", 0, at) + 1
    return f"line {line}, column {at - (text.rfind(chr(10), 0, at) + 1) + 1}"


def load_toml(text: str, max_depth: int = MAX_DEPTH) -> dict[str, Any]:
    """``tomllib.loads(text)``, refusing arrays and inline tables nested deeper than
    ``max_depth`` before parsing, and tables (dotted keys, ``[a.b.c]``) nested deeper after
    (:class:`TOMLNestingError`); every error is a ``TOMLDecodeError`` (an integer of more than
    4,300 digits too)."""
    at = _deepest(text, _TOML_TOKENS, max_depth)
    if at is not None:
        raise TOMLNestingError(f"{_too_deep(max_depth)} (at {_where(text, at)})")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise TOMLNestingError(_too_deep(max_depth)) from None
    except tomllib.TOMLDecodeError:
        raise
    except ValueError as err:  # an integer past Python's 4,300 digits
        raise tomllib.TOMLDecodeError(f"a value that cannot be read ({err})") from None
    if any(_depth_exceeds(v, max_depth) for v in data.values()):  # the document is no level
        raise TOMLNestingError(f"{_too_deep(max_depth)} (its tables, with their dotted keys)")
    return data


def _nearest_existing(path: Path) -> Path:
    for p in (path, *path.parents):
        try:
            if p.exists():
                return p
        except OSError:
            continue
    return Path("/")


def _limit(path: Path, name: str, default: int) -> int:
    try:
        return int(os.pathconf(_nearest_existing(path), name))
    except (OSError, ValueError):
        return default


def path_problem(path: str | os.PathLike[str]) -> str:
    """Why ``path`` cannot name a file or folder here ("" if it can): a component longer than
    the filesystem's ``NAME_MAX`` (255 bytes where it does not say), a path longer than
    :data:`MAX_PATH_BYTES`, or a NUL character."""
    text = os.fspath(path)
    if "\0" in text:
        return "holds a NUL character, which no file name can"
    absolute = Path(os.path.abspath(text))
    name_max = _limit(absolute, "PC_NAME_MAX", NAME_MAX)
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > name_max:
            return (
                f"a name of {size:,} bytes ({part[:24]}...); the filesystem allows at most "
                f"{name_max:,} per name: choose a shorter one"
            )
    size = len(os.fsencode(str(absolute)))
    if size > MAX_PATH_BYTES:
        return (
            f"a path of {size:,} bytes; at most {MAX_PATH_BYTES:,} are accepted (PATH_MAX "
            f"4,096 less room for what is written beneath): choose a shorter one"
        )
    return ""
