"""Scenario files: reading, validation against the key table, defaults, and the resolved form.

``load(path)`` returns a :class:`Scenario` or raises :class:`ScenarioError` listing every problem,
each with the key path, the value and what was expected. Nothing else in floejam reads scenario
TOML directly.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .checks import BASELINE, cross_check
from .keys import ENTRIES, KEYS, TABLES
from .tomlwrite import dumps
from .validate import Problem, resolve

__all__ = ["BASELINE", "ENTRIES", "KEYS", "TABLES", "Problem", "Scenario", "ScenarioError",
           "load", "loads"]


class ScenarioError(Exception):
    """A scenario that cannot run; ``problems`` holds every problem found."""

    def __init__(self, source: str, problems: list[Problem]):
        self.source = source
        self.problems = list(problems)
        n = len(self.problems)
        lines = [f"{source}: {n} problem{'s' if n != 1 else ''}"]
        lines += [f"  {pr}" for pr in self.problems]
        super().__init__("\n".join(lines))


@dataclass(frozen=True)
class Scenario:
    """A valid scenario with every default filled in."""
    data: dict[str, Any]
    source: str
    base_dir: Path

    def __getitem__(self, dotted: str) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            node = node[part]
        return node

    def design_names(self) -> list[str]:
        """The runs after the spin-up, in order: the baseline (if asked for), then the designs."""
        chosen = self.data["run"]["designs"] or list(self.data["designs"])
        return ([BASELINE] if self.data["run"]["include_baseline"] else []) + list(chosen)

    def to_toml(self) -> str:
        return dumps(self.data)


def loads(text: str, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
    """Validate TOML text; relative file names are taken from ``base_dir`` (default: cwd)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, [Problem("", None, message=f"not valid TOML: {exc}",
                                             whole_file=True)]) from exc
    resolved, problems = resolve(raw)
    base = base_dir if base_dir is not None else Path.cwd()
    if not problems:
        problems = cross_check(resolved, base)
    if problems:
        raise ScenarioError(source, problems)
    _absolute_geometry_files(resolved, base)
    return Scenario(resolved, source, base)


def _absolute_geometry_files(resolved: dict[str, Any], base: Path) -> None:
    """Geometry files named relative to the scenario's folder become absolute paths in the
    resolved scenario, so the nodes (which may run in another working folder) and the run folder's
    copy of the scenario name the files that were checked."""
    g = resolved.get("geometry", {})
    if g.get("kind") != "files":
        return
    for name in ("centerline_file", "sections_file"):
        f = Path(g[name])
        if not f.is_absolute():
            g[name] = str((base / f).resolve())


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(str(p), [Problem("", None, message=f"cannot read the file: "
                                             f"{exc.strerror or exc}", whole_file=True)]) from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(p), [Problem("", None, message=f"not UTF-8 text: {exc.reason}",
                                             whole_file=True)]) from exc
    return loads(text, str(p), p.resolve().parent)
