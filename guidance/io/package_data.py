"""Files shipped inside the package (scenarios, notebooks), and copying one out to edit.

The repository keeps each such folder once, at the top level (``scenarios/``,
``notebooks/``); ``pyproject.toml`` maps it onto a data package without ``__init__.py``
(setuptools ``package-dir``), so the wheel carries the files as package data.
:func:`data_folder` finds them through :mod:`importlib.resources` in an installed toolkit,
and falls back to the repository folder in a source checkout, where the data package does
not exist. :func:`copy_out` copies one file into a user's folder atomically.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from dynamics.errors import ArpoError
from guidance.io.atomic import atomic_open

__all__ = ["PackageDataError", "ShippedFile", "copy_out", "data_folder"]

#: The repository root of a source checkout (``guidance/io/package_data.py`` -> root).
_CHECKOUT = Path(__file__).resolve().parents[2]


class PackageDataError(ArpoError, ValueError):
    """A shipped file cannot be found, or cannot be copied where asked."""


@dataclass(frozen=True)
class ShippedFile:
    """One shipped file (a scenario, a notebook).

    Attributes:
        name: the file name without its suffix; what ``arpo examples copy`` (and, for a
            scenario, every SCENARIO argument) accepts.
        path: the file on disk (inside the installed package, or the checkout's folder).
        description: one line taken from the file itself.
    """

    name: str
    path: Path
    description: str


def data_folder(package: str, checkout_folder: str) -> Path:
    """The folder of the data package ``package`` (``a.b.data``) on disk.

    Args:
        package: dotted name of the data package; its parent must be a regular package.
        checkout_folder: the repository folder it is mapped onto (``scenarios``), used when
            running from a source checkout.

    Raises:
        PackageDataError: neither exists as a folder (a broken install).
    """
    # The data package has no __init__.py: reach it through its parent, a regular
    # package, whose files() is a plain folder for a file-system install.
    parent, _, leaf = package.rpartition(".")
    installed = resources.files(parent) / leaf
    if isinstance(installed, Path) and installed.is_dir():
        return installed
    checkout = _CHECKOUT / checkout_folder
    if checkout.is_dir():
        return checkout
    raise PackageDataError(
        f"the shipped files of {package} are missing: neither {installed} nor {checkout} is "
        "a folder; reinstall arpo-toolkit from its wheel or sdist (pip install --force-reinstall)"
    )


def copy_out(src: Path, folder: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Copy the file ``src`` into ``folder`` (created), byte for byte and atomically.

    Raises:
        PackageDataError: ``folder`` is a file, or ``folder/src.name`` exists and ``force``
            is false (it is left as it was).
    """
    dest_dir = Path(folder)
    if dest_dir.exists() and not dest_dir.is_dir():
        raise PackageDataError(f"{dest_dir} is a file, not a folder; give a folder to copy into")
    dest = dest_dir / src.name
    if dest.exists() and not force:
        raise PackageDataError(
            f"{dest} exists; pass --force (force=True) to overwrite it or choose another folder"
        )
    with atomic_open(dest, "wb") as fh:
        fh.write(src.read_bytes())
    return dest
