"""Packaging: what ``pyproject.toml`` declares ships every package, the scenarios, one version.

Every source folder must be a regular package (an ``__init__.py``) and be named in
``[tool.setuptools] packages``: a folder missing from either would install silently broken
(present in a source checkout, missing from the wheel). ``tests/test_wheel.py`` builds the
wheel and compares its contents with the checkout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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


def _setuptools() -> dict[str, Any]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _package_folders() -> set[str]:
    """Every regular package of the checkout (a folder with an ``__init__.py``)."""
    return {
        ".".join(init.parent.relative_to(ROOT).parts)
        for top in ("dynamics", "ocp", "guidance")
        for init in (ROOT / top).rglob("__init__.py")
    }


def test_pyproject_lists_every_package_and_maps_the_data_folders() -> None:
    """``packages`` is a list (``packages.find`` cannot see the mapped data packages): it
    has to name every package folder, or the wheel silently lacks it."""
    from guidance.apps.examples import NOTEBOOK_PACKAGE
    from guidance.scenario.shipped import DATA_PACKAGE

    data = {DATA_PACKAGE: "scenarios", NOTEBOOK_PACKAGE: "notebooks"}
    cfg = _setuptools()
    listed = set(cfg["packages"])
    assert listed - set(data) == _package_folders(), (
        "pyproject [tool.setuptools] packages differs from the package folders: "
        f"missing {sorted(_package_folders() - listed)}, extra "
        f"{sorted(listed - set(data) - _package_folders())}"
    )
    assert set(data) <= listed
    assert cfg["package-dir"] == data
    assert cfg["package-data"][DATA_PACKAGE] == ["*.toml"]
    assert cfg["package-data"][NOTEBOOK_PACKAGE] == ["*.ipynb"]
    assert any((ROOT / "scenarios").glob("*.toml")) and any((ROOT / "notebooks").glob("*.ipynb"))


def test_version_has_one_source() -> None:
    """pyproject takes the version from ``dynamics.__version__`` (read statically), so
    ``arpo --version``, the manifests and the wheel's metadata agree."""
    import ast

    import dynamics

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in meta and "version" in meta["dynamic"]
    assert _setuptools()["dynamic"]["version"] == {"attr": "dynamics.__version__"}
    tree = ast.parse((ROOT / "dynamics" / "__init__.py").read_text())
    literal = [
        node.value.value
        for node in tree.body
        if isinstance(node, ast.Assign)
        and [getattr(t, "id", None) for t in node.targets] == ["__version__"]
        and isinstance(node.value, ast.Constant)
    ]
    assert literal == [dynamics.__version__], "setuptools needs a top-level string literal"


def test_console_script_and_urls() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["scripts"]["arpo"] == "guidance.apps.cli:main"
    assert {"Source", "Changelog", "Documentation"} <= set(meta["urls"])
    assert all(url.startswith("https://") for url in meta["urls"].values())


def test_dev_extra_has_the_release_tools() -> None:
    """``.ci/run`` builds the sdist and wheel (build) and checks their metadata (twine)."""
    dev = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]["dev"]
    names = {d.split(">")[0].split("=")[0].split("[")[0].strip() for d in dev}
    assert {"build", "twine"} <= names
