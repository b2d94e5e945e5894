"""Packaging: every source folder is a regular package, so ``pip install .`` ships it.

``[tool.setuptools.packages.find]`` only finds folders with an ``__init__.py``; a folder of
modules without one would install silently broken (present in a source checkout, missing
from the wheel).
"""

from __future__ import annotations

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from 3.11")

ROOT = Path(__file__).resolve().parents[1]


def test_every_source_folder_has_init() -> None:
    missing = []
    for top in ("dynamics", "ocp", "guidance"):
        for folder in [ROOT / top, *(p for p in (ROOT / top).rglob("*") if p.is_dir())]:
            if folder.name == "__pycache__":
                continue
            if any(folder.glob("*.py")) and not (folder / "__init__.py").exists():
                missing.append(str(folder.relative_to(ROOT)))
    assert not missing, f"folders with modules but no __init__.py: {missing}"


def test_pyproject_finds_all_three_packages() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = cfg["tool"]["setuptools"]["packages"]["find"]["include"]
    assert {"dynamics*", "ocp*", "guidance*"} <= set(include)
    assert cfg["project"]["scripts"]["arpo"] == "guidance.apps.cli:main"
