"""The built wheel holds every module, shipped scenario and notebook of the checkout.

The wheel is built with ``pip wheel`` (PEP 517, isolated build environment, as a user's
``pip install .`` does) from a copy of the files an sdist carries, into a temporary folder,
so the checkout gets no ``build/`` or ``*.egg-info``. Its contents are compared with the
checkout's file lists, so a module, scenario or notebook that the packaging misses fails
here and not on a user's machine. It takes about 6 s (not marked slow). ``.ci/run`` then
installs the wheel outside the checkout and runs the commands on a copied example.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from email.parser import Parser
from pathlib import Path

import pytest

import dynamics
from guidance.apps.examples import NOTEBOOK_PACKAGE
from guidance.scenario.shipped import DATA_PACKAGE

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dynamics", "ocp", "guidance")
#: The files and folders a build needs (what the sdist holds besides docs and tests).
BUILD_INPUTS = ("pyproject.toml", "README.md", "LICENSE", "scenarios", "notebooks", *PACKAGES)


def _checkout_modules() -> set[str]:
    return {
        p.relative_to(ROOT).as_posix()
        for top in PACKAGES
        for p in (ROOT / top).rglob("*.py")
        if "__pycache__" not in p.parts
    }


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Iterator[zipfile.ZipFile]:
    """The wheel built from a copy of the checkout's build inputs."""
    base = tmp_path_factory.mktemp("wheel")
    src, out = base / "src", base / "dist"
    for name in BUILD_INPUTS:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(path, src / name)
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"pip wheel failed:\n{proc.stdout}\n{proc.stderr}"
    (built,) = out.glob("arpo_toolkit-*.whl")
    with zipfile.ZipFile(built) as zf:
        yield zf


def test_wheel_holds_every_module(wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    in_wheel = {n for n in names if n.endswith(".py") and n.split("/")[0] in PACKAGES}
    missing = _checkout_modules() - in_wheel
    assert not missing, f"modules missing from the wheel: {sorted(missing)}"
    assert in_wheel == _checkout_modules(), f"unexpected: {sorted(in_wheel - _checkout_modules())}"
    assert {f"{top}/py.typed" for top in PACKAGES} <= names


@pytest.mark.parametrize(
    ("package", "folder", "pattern"),
    [(DATA_PACKAGE, "scenarios", "*.toml"), (NOTEBOOK_PACKAGE, "notebooks", "*.ipynb")],
)
def test_wheel_holds_every_shipped_file_byte_for_byte(
    wheel: zipfile.ZipFile, package: str, folder: str, pattern: str
) -> None:
    inside = package.replace(".", "/")
    shipped = sorted((ROOT / folder).glob(pattern))
    assert shipped
    in_wheel = sorted(n for n in wheel.namelist() if n.startswith(inside + "/"))
    assert in_wheel == [f"{inside}/{p.name}" for p in shipped]
    for path in shipped:
        assert wheel.read(f"{inside}/{path.name}") == path.read_bytes(), path.name
    # The repository layout stays: no such folder at the top of site-packages.
    assert not [n for n in wheel.namelist() if n.startswith(folder + "/")]


def test_wheel_metadata_version_entry_point_and_urls(wheel: zipfile.ZipFile) -> None:
    info = next(n for n in wheel.namelist() if n.endswith(".dist-info/METADATA"))
    meta = Parser().parsestr(wheel.read(info).decode())
    assert meta["Name"] == "arpo-toolkit"
    assert meta["Version"] == dynamics.__version__
    assert {"validation", "dev", "cluster"} <= set(meta.get_all("Provides-Extra") or [])
    assert any(u.startswith("Changelog, https://") for u in meta.get_all("Project-URL") or [])
    entry = next(n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt"))
    assert "arpo = guidance.apps.cli:main" in wheel.read(entry).decode()
