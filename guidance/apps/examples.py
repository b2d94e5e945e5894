"""``arpo examples`` and ``arpo schema``: what an installed toolkit ships, outside a checkout.

``arpo examples list`` prints each shipped scenario and notebook with a one-line
description from the file; ``arpo examples copy NAME DIR [--force]`` copies one into a
folder to edit or run (atomic; an existing file is kept unless ``--force``). ``arpo schema``
prints the scenario file reference (every table and key with units, ranges and defaults),
the text of the repository's ``docs/scenario-schema.md``, generated from the code so it
cannot be missing from the wheel.

The scenarios are :mod:`guidance.scenario.shipped`; the notebooks are the package data of
:data:`NOTEBOOK_PACKAGE`, which ``pyproject.toml`` maps onto the repository's
``notebooks/`` (one copy of the files).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from guidance.io.package_data import PackageDataError, ShippedFile, copy_out, data_folder

# The scenario modules import the problem families (CasADi): they are imported when a
# command runs, not when the parser is built, so `arpo --help` stays instant.
# `sub` is annotated without type parameters: the API reference (pdoc) evaluates the
# annotations, and argparse._SubParsersAction is not subscriptable at run time.

__all__ = [
    "NOTEBOOK_PACKAGE",
    "add_examples_parser",
    "add_schema_parser",
    "copy_example",
    "examples_table",
    "shipped_notebooks",
]

#: The package whose data files are the notebooks (mapped onto ``notebooks/``).
NOTEBOOK_PACKAGE = "guidance.apps.notebooks"
_NOTEBOOK_SUFFIX = ".ipynb"


def _notebook_title(path: Path) -> str:
    """The first line of the notebook's first Markdown cell, without the ``#``."""
    try:
        cells = json.loads(path.read_text(encoding="utf-8")).get("cells", [])
    except (OSError, ValueError) as exc:
        raise PackageDataError(
            f"{path}: not a readable notebook ({exc}); reinstall arpo-toolkit"
        ) from exc
    for cell in cells:
        if cell.get("cell_type") == "markdown":
            text = "".join(cell.get("source", [])).strip()
            if text:
                return text.splitlines()[0].lstrip("#").strip()
    return "(no description)"


def shipped_notebooks() -> tuple[ShippedFile, ...]:
    """Every shipped notebook, sorted by name (``01_dynamics``, ...)."""
    folder = data_folder(NOTEBOOK_PACKAGE, "notebooks")
    files = sorted(folder.glob("*" + _NOTEBOOK_SUFFIX))
    return tuple(ShippedFile(p.stem, p, _notebook_title(p)) for p in files)


def copy_example(name: str, folder: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Copy the shipped scenario or notebook ``name`` into ``folder``; the new file.

    Raises:
        PackageDataError: no shipped scenario or notebook has that name (both lists are
            given), ``folder`` is a file, or the file exists there and ``force`` is false.
    """
    from guidance.scenario.shipped import copy_shipped, shipped_names

    notebooks = {nb.name: nb for nb in shipped_notebooks()}
    stem = name.removesuffix(_NOTEBOOK_SUFFIX)
    if stem in notebooks:
        return copy_out(notebooks[stem].path, folder, force=force)
    scenarios = shipped_names()
    if name.removesuffix(".toml") in scenarios:
        return copy_shipped(name, folder, force=force)
    raise PackageDataError(
        f"no shipped example named {name!r}; scenarios: {', '.join(scenarios)}; "
        f"notebooks: {', '.join(notebooks)} (arpo examples list)"
    )


def examples_table() -> str:
    """The shipped scenarios and notebooks as aligned ``name  description`` lines."""
    from guidance.scenario.shipped import shipped_scenarios

    groups = (
        ("scenarios (a name also works wherever a SCENARIO is asked for)", shipped_scenarios()),
        ("notebooks (run a copy with Jupyter)", shipped_notebooks()),
    )
    width = max(len(f.name) for _, files in groups for f in files)
    lines: list[str] = []
    for title, files in groups:
        lines.append(f"{title}:")
        lines += [f"  {f.name:<{width}}  {f.description}" for f in files]
    return "\n".join(lines)


def add_examples_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``arpo examples list|copy``."""
    p = sub.add_parser(
        "examples",
        help="list the shipped scenarios and notebooks, or copy one to a folder",
        description=(
            "The scenarios and notebooks shipped with the toolkit. Every command that takes "
            "a SCENARIO (solve, nmpc, track, campaign, bridge) accepts a shipped name such "
            "as docking_tumbling as well as a path; copy one to change it."
        ),
    )
    actions = p.add_subparsers(title="actions", dest="action", metavar="ACTION", required=True)
    actions.add_parser("list", help="print each shipped example's name and description")
    cp = actions.add_parser(
        "copy",
        help="copy a shipped scenario or notebook into a folder",
        description="Copy the shipped scenario or notebook NAME to DIR (created). An "
        "existing file is kept unless --force; the copy is written atomically.",
    )
    cp.add_argument("name", metavar="NAME", help="shipped example name (arpo examples list)")
    cp.add_argument("dir", metavar="DIR", help="destination folder (created if missing)")
    cp.add_argument("--force", action="store_true", help="overwrite the file if it exists")

    def run(args: argparse.Namespace) -> int:
        if args.action == "list":
            print(examples_table())
            return 0
        dest = copy_example(args.name, args.dir, force=args.force)
        print(f"[examples] wrote {dest}")
        return 0

    p.set_defaults(handler=run)


def add_schema_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``arpo schema [--out FILE]``."""
    p = sub.add_parser(
        "schema",
        help="print the scenario file reference (every table and key, units, ranges)",
        description="Print the scenario file reference (Markdown; docs/scenario-schema.md in "
        "the repository), or write it to --out atomically.",
    )
    p.add_argument("--out", default=None, metavar="FILE", help="write it to FILE instead")

    def run(args: argparse.Namespace) -> int:
        from guidance.scenario.docs import main as write_schema

        return write_schema([] if args.out is None else [args.out])

    p.set_defaults(handler=run)
