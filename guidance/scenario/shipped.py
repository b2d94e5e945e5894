"""The scenarios shipped with the toolkit, reachable from an installed wheel.

The repository's top-level ``scenarios/*.toml`` are the only copy. The wheel carries them
as package data of ``guidance.scenario.data`` (``pyproject.toml`` maps that package onto
``scenarios/`` with ``package-dir``), read through :mod:`importlib.resources`; in a source
checkout that is not installed the folder itself is used
(:func:`guidance.io.package_data.data_folder`). A shipped scenario's *name* is its
file name without ``.toml`` (``docking_tumbling``).

Every command that takes a SCENARIO accepts a path or a shipped name
(:func:`resolve_scenario`); ``arpo examples list`` and ``arpo examples copy NAME DIR`` list
them and copy one to a folder to edit (:func:`shipped_scenarios`, :func:`copy_shipped`).
"""

from __future__ import annotations

import os
from pathlib import Path

from dynamics.errors import ScenarioError
from guidance.io.package_data import ShippedFile, copy_out, data_folder
from guidance.scenario.loader import read_toml

__all__ = [
    "DATA_PACKAGE",
    "copy_shipped",
    "resolve_scenario",
    "shipped_names",
    "shipped_scenario",
    "shipped_scenarios",
]

#: The package whose data files are the shipped scenarios (mapped onto ``scenarios/``).
DATA_PACKAGE = "guidance.scenario.data"
_SUFFIX = ".toml"


def _root() -> Path:
    """The folder holding the shipped files (installed package data, else the checkout's)."""
    return data_folder(DATA_PACKAGE, "scenarios")


def _description(path: Path) -> str:
    table = read_toml(path).get("scenario", {})
    text = table.get("description") if isinstance(table, dict) else None
    if isinstance(text, str) and text.strip():
        return " ".join(text.split())
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip().lstrip("#").strip()
        if line:
            return line
    return "(no description)"


def shipped_scenarios() -> tuple[ShippedFile, ...]:
    """Every shipped scenario, sorted by name; its description is ``[scenario]
    description``, else the file's first line of text (its leading comment)."""
    files = sorted(p for p in _root().iterdir() if p.suffix == _SUFFIX and p.is_file())
    return tuple(ShippedFile(p.stem, p, _description(p)) for p in files)


def shipped_names() -> tuple[str, ...]:
    """The names of the shipped scenarios, sorted."""
    return tuple(p.stem for p in sorted(_root().glob("*" + _SUFFIX)))


def shipped_scenario(name: str) -> Path:
    """The file of the shipped scenario ``name`` (``docking_tumbling``; ``.toml`` optional).

    Raises:
        ScenarioError: no shipped scenario has that name; the message lists the names.
    """
    stem = name.removesuffix(_SUFFIX)
    names = shipped_names()
    if stem not in names:
        raise ScenarioError(
            f"no shipped scenario named {name!r}; shipped: {', '.join(names)} "
            "(arpo examples list describes them)"
        )
    return _root() / (stem + _SUFFIX)


def resolve_scenario(arg: str | os.PathLike[str]) -> Path:
    """The scenario file meant by a command-line SCENARIO: a path, or a shipped name.

    An existing file wins; otherwise a bare name (no folder part) is looked up among the
    shipped scenarios.

    Raises:
        ScenarioError: neither an existing file nor a shipped name; the message lists the
            shipped names.
    """
    path = Path(arg)
    if path.is_file():
        return path
    names = shipped_names()
    if len(path.parts) == 1 and path.name.removesuffix(_SUFFIX) in names:
        return shipped_scenario(path.name)
    raise ScenarioError(
        f"scenario {str(arg)!r} is neither a file nor a shipped scenario; give a TOML path "
        f"or one of: {', '.join(names)} (arpo examples list)"
    )


def copy_shipped(name: str, folder: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Copy the shipped scenario ``name`` into ``folder`` (created) and return the new file.

    The copy is written atomically (temporary file + rename), byte for byte.

    Raises:
        ScenarioError: unknown name (the names are listed).
        guidance.io.package_data.PackageDataError: ``folder`` is a file, or the destination
            exists and ``force`` is false.
    """
    return copy_out(shipped_scenario(name), folder, force=force)
