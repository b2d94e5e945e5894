"""JSON run manifest: versions, standard JSON for numpy/enum/dataclass content, errors."""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass
from pathlib import Path

import casadi
import numpy as np
import pytest

from dynamics import __version__
from dynamics.errors import ModelParameterError
from guidance.io.export import ExportFormatError, package_versions, read_manifest, write_manifest
from guidance.reference.trajectory import ReferenceFrame


@dataclass(frozen=True)
class _Stats:
    iterations: int
    status: str
    time_s: float


def _strict_json(text: str) -> object:
    def no_constants(name: str) -> object:
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=no_constants)


def test_manifest_round_trip_and_versions(tmp_path: Path) -> None:
    """The manifest carries the caller's content, the format tag, a UTC creation time and the
    versions of casadi, numpy and python actually running; it reads back equal."""
    content = {
        "scenario": {"name": "docking-01", "frame": ReferenceFrame.TARGET_LVLH},
        "solver_stats": _Stats(iterations=42, status="Solve_Succeeded", time_s=np.float64(1.25)),
        "costs": {"total": np.float32(3.5), "terms": np.array([1.0, 2.5])},
        "files": [tmp_path / "ref.npz"],
        "count": np.int64(7),
    }
    path = tmp_path / "out" / "manifest.json"
    written = write_manifest(path, content)
    assert [p.name for p in path.parent.iterdir()] == ["manifest.json"]
    doc = read_manifest(path)
    assert doc == written == _strict_json(path.read_text())
    assert doc["format"] == "arpo-manifest/1" and doc["created_utc"].endswith("Z")
    assert doc["versions"]["numpy"] == np.__version__
    assert doc["versions"]["casadi"] == casadi.__version__
    assert doc["versions"]["python"] == platform.python_version()
    assert doc["versions"]["arpo"] == __version__  # the one version, also from a checkout
    assert doc["scenario"] == {"name": "docking-01", "frame": "target_lvlh"}
    assert doc["solver_stats"] == {"iterations": 42, "status": "Solve_Succeeded", "time_s": 1.25}
    assert doc["costs"] == {"total": 3.5, "terms": [1.0, 2.5]}
    assert doc["files"] == [str(tmp_path / "ref.npz")] and doc["count"] == 7
    assert package_versions()["numpy"] == np.__version__


def test_manifest_non_finite_values_stay_standard_json(tmp_path: Path) -> None:
    """NaN and infinities (a failed solve's cost) become strings: the file is strict JSON."""
    path = tmp_path / "m.json"
    write_manifest(path, {"costs": [float("nan"), np.inf, -np.inf, 1.0]}, versions=False)
    doc = _strict_json(path.read_text())
    assert isinstance(doc, dict) and "versions" not in doc
    assert doc["costs"] == ["NaN", "Infinity", "-Infinity", 1.0]


def test_manifest_errors(tmp_path: Path) -> None:
    """Reserved keys, content that is not JSON-able and files that are not manifests are
    named errors."""
    with pytest.raises(ModelParameterError, match="reserved"):
        write_manifest(tmp_path / "m.json", {"versions": {}})
    with pytest.raises(ModelParameterError, match="cannot be written to JSON"):
        write_manifest(tmp_path / "m.json", {"solver": object()})
    with pytest.raises(ModelParameterError, match="mapping"):
        write_manifest(tmp_path / "m.json", [1, 2])  # type: ignore[arg-type]
    assert not (tmp_path / "m.json").exists()
    other = tmp_path / "other.json"
    other.write_text('{"format": "something-else"}')
    with pytest.raises(ExportFormatError, match="not an arpo manifest"):
        read_manifest(other)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(ExportFormatError, match="cannot be read as JSON"):
        read_manifest(broken)
