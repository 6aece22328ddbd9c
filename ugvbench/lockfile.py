"""The lock file: the exact version and hashes of every package ``make`` installs.

``requirements.lock`` is made by pip-compile (``make lock``) from ``pyproject.toml`` (runtime
dependencies, every extra, the build backend) and ``lock-pins.txt`` (constraints applied only when
locking: the CPU build of torch). ``make venv`` installs it with ``pip --require-hashes``.

This module reads the lock and keeps it honest:

- :func:`check_lock`: pyproject.toml and the lock agree (every requirement pinned at a version its
  range admits, no pin left over from a requirement that was removed, no pin nothing asks for);
- :func:`installed_differences`: the packages of the running environment are the locked ones;
- :func:`lock_provenance`: the lock's sha256 and whether the environment matches it, recorded in
  every run manifest so that a results folder says which locked environment produced it.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from packaging.requirements import InvalidRequirement, Requirement
from packaging.utils import canonicalize_name
from packaging.version import InvalidVersion, Version

from ugvbench.inputs import load_toml

__all__ = [
    "LOCK_NAME",
    "PINS_NAME",
    "LockError",
    "Pin",
    "check_lock",
    "check_project",
    "find_project_root",
    "installed_differences",
    "lock_provenance",
    "parse_lock",
    "project_requirements",
]

LOCK_NAME = "requirements.lock"
PINS_NAME = "lock-pins.txt"
#: What pip-compile writes in a pin's "# via" for a requirement of pyproject.toml.
_FROM_PROJECT = re.compile(r"^\S+ \(pyproject\.toml(::[\w.-]+)?\)$")
#: Installed but never locked: the installer itself and the project (installed editable).
_NOT_LOCKED = {"pip", "ugvbench"}


class LockError(ValueError):
    """A lock or pyproject.toml that cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class Pin:
    """One package of the lock: ``name==version`` with its hashes and what asked for it."""

    name: str
    version: str
    hashes: tuple[str, ...]
    via: tuple[str, ...]
    line: int

    @property
    def from_project(self) -> bool:
        """Whether pyproject.toml asks for it directly."""
        return any(_FROM_PROJECT.match(v) for v in self.via)


def parse_lock(text: str, source: str = LOCK_NAME) -> dict[str, Pin]:
    """The pins of a pip-compile lock (``--generate-hashes`` format), by canonical name."""
    entries: list[dict[str, Any]] = []  # name, version, hashes, via, line; in file order
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip().removesuffix("\\").strip()
        if not line:
            continue
        if not raw[:1].isspace():  # a pin, or a header or section comment
            if line.startswith("#"):
                continue
            if line.startswith("-"):
                raise LockError(f"{source}:{number}: option {line!r}; the lock holds pins only")
            name, sep, version = line.partition("==")
            if not sep or not version or re.search(r"[\s;<>!~=,\[]", name + version):
                raise LockError(f"{source}:{number}: {line!r} is not an exact pin name==version")
            pin = {"name": canonicalize_name(name), "version": version, "line": number}
            entries.append({**pin, "hashes": [], "via": []})
        elif not entries:
            raise LockError(f"{source}:{number}: {line!r} before the first pin")
        elif line.startswith("--hash="):
            entries[-1]["hashes"].append(line.removeprefix("--hash="))
        elif line.startswith("#"):  # "# via a", or "# via" then "#   a" lines
            comment = re.sub(r"^via\b", "", line.lstrip("#").strip()).strip()
            if comment:
                entries[-1]["via"].append(comment)
        else:
            raise LockError(f"{source}:{number}: cannot read {line!r}")
    return {
        e["name"]: Pin(e["name"], e["version"], tuple(e["hashes"]), tuple(e["via"]), e["line"])
        for e in entries
    }


def project_requirements(pyproject: dict[str, Any]) -> list[tuple[Requirement, str]]:
    """Every requirement of a parsed pyproject.toml with where it is declared.

    The runtime dependencies, every optional extra and ``build-system.requires``; requirements
    whose marker excludes this interpreter or platform are left out, as pip-compile leaves them.
    """
    project = pyproject.get("project", {})
    own = canonicalize_name(project.get("name", ""))
    declared: list[tuple[str, str]] = [(r, "dependencies") for r in project.get("dependencies", [])]
    for extra, reqs in project.get("optional-dependencies", {}).items():
        declared += [(r, f"optional-dependencies.{extra}") for r in reqs]
    declared += [
        (r, "build-system.requires") for r in pyproject.get("build-system", {}).get("requires", [])
    ]
    out = []
    for text, where in declared:
        try:
            req = Requirement(text)
        except InvalidRequirement as exc:
            raise LockError(
                f"pyproject.toml [{where}]: {text!r} is not a requirement ({exc})"
            ) from exc
        if canonicalize_name(req.name) == own or (req.marker and not req.marker.evaluate()):
            continue
        out.append((req, where))
    return out


def check_lock(
    pyproject: dict[str, Any], pins: dict[str, Pin], constraints: list[Requirement] = ()
) -> list[str]:
    """Every disagreement between pyproject.toml (and the locking constraints) and the lock."""
    fix = "run `make lock` and commit pyproject.toml and requirements.lock together"
    problems = []
    required = project_requirements(pyproject)
    names = {canonicalize_name(r.name) for r, _ in required}
    for req, where in [*required, *((c, PINS_NAME) for c in constraints)]:
        pin = pins.get(canonicalize_name(req.name))
        if pin is None:
            problems.append(f"{req} ({where}) has no pin in {LOCK_NAME}: {fix}")
        elif not req.specifier.contains(_version(pin), prereleases=True):
            problems.append(
                f"{LOCK_NAME}:{pin.line} pins {pin.name}=={pin.version}, outside {req} ({where}): "
                f"{fix}"
            )
    for pin in pins.values():
        if pin.from_project and pin.name not in names:
            problems.append(
                f"{LOCK_NAME}:{pin.line} pins {pin.name} as a requirement of pyproject.toml, "
                f"which no longer asks for it: {fix}"
            )
        asked = any(
            _FROM_PROJECT.match(v) or v.startswith("-c ") or canonicalize_name(v) in pins
            for v in pin.via
        )
        if not asked and pin.name not in names:
            problems.append(
                f"{LOCK_NAME}:{pin.line} pins {pin.name}, which nothing in the lock or in "
                f"pyproject.toml asks for: {fix}"
            )
        if not pin.hashes:
            problems.append(f"{LOCK_NAME}:{pin.line} pins {pin.name} without a hash: {fix}")
    return problems


def installed_differences(pins: dict[str, Pin]) -> list[str]:
    """How the running environment differs from the lock: missing, other versions, extras."""
    installed: dict[str, str] = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name:
            installed.setdefault(canonicalize_name(name), dist.version)
    out = []
    for name, pin in sorted(pins.items()):
        have = installed.get(name)
        if have is None:
            out.append(f"{name}: not installed (locked {pin.version})")
        elif not _same_version(have, pin.version):
            out.append(f"{name}: {have} installed, locked {pin.version}")
    out += [
        f"{name}: {have} installed, not in the lock"
        for name, have in sorted(installed.items())
        if name not in pins and name not in _NOT_LOCKED
    ]
    return out


def find_project_root() -> Path | None:
    """The source checkout this package runs from (holding pyproject.toml and the lock), if any."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / LOCK_NAME).is_file() else None


def check_project(root: Path, installed: bool = True) -> list[str]:
    """:func:`check_lock` on a checkout's files, and :func:`installed_differences` if asked."""
    pyproject = _read_toml(root / "pyproject.toml")
    pins = parse_lock(_read_text(root / LOCK_NAME), LOCK_NAME)
    constraints = []
    if (root / PINS_NAME).is_file():
        for number, line in enumerate(_read_text(root / PINS_NAME).splitlines(), start=1):
            line = line.split("#", 1)[0].strip()
            if line:
                try:
                    constraints.append(Requirement(line))
                except InvalidRequirement as exc:
                    raise LockError(f"{PINS_NAME}:{number}: {line!r}: {exc}") from exc
    problems = check_lock(pyproject, pins, constraints)
    if installed:
        problems += [
            f"the environment differs from {LOCK_NAME}: {d} (run `make venv`)"
            for d in installed_differences(pins)
        ]
    return problems


@cache
def lock_provenance() -> dict[str, Any] | None:
    """The lock this process runs under, for run manifests; None outside a source checkout.

    ``{"file", "sha256", "matches", "differs"}``: ``matches`` is whether the installed packages
    are exactly the locked ones, ``differs`` lists the first 20 differences.
    """
    root = find_project_root()
    if root is None:
        return None
    path = root / LOCK_NAME
    data = path.read_bytes()
    try:
        differs = installed_differences(parse_lock(data.decode(), LOCK_NAME))
    except (LockError, UnicodeDecodeError) as exc:
        differs = [f"unreadable lock: {exc}"]
    return {
        "file": LOCK_NAME,
        "sha256": hashlib.sha256(data).hexdigest(),
        "matches": not differs,
        "differs": differs[:20],
    }


def _version(pin: Pin) -> Version | str:
    try:
        return Version(pin.version)
    except InvalidVersion:
        return pin.version


def _same_version(a: str, b: str) -> bool:
    try:
        return Version(a) == Version(b)
    except InvalidVersion:
        return a == b


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise LockError(f"{path}: cannot read ({exc})") from exc


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return load_toml(_read_text(path))  # nesting bounded (ugvbench.inputs)
    except tomllib.TOMLDecodeError as exc:
        raise LockError(f"{path}: not TOML ({exc})") from exc
