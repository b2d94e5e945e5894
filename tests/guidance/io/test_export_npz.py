"""NPZ export: lossless round trip, plain-numpy readability, atomic writes, bad files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.orbits import OrbitElements
from dynamics.so3 import exp_so3
from guidance.io.export import ExportFormatError, read_npz, write_npz
from guidance.io.export import npz as npz_mod
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit


def _drifting_spinner(frame: ReferenceFrame = ReferenceFrame.TARGET_LVLH) -> Reference:
    """R = R0 exp(t Om0), b = b0 + v0 t: body velocity nu = R^T v0, nu' = -Om0 x nu (thesis
    eqs. 7-8), a consistent closed-form reference with a non-trivial feed-forward."""
    t = np.linspace(0.0, 120.0, 25)
    Om0 = np.array([0.01, -0.02, 0.05])
    R0 = exp_so3(np.array([0.4, 0.1, -0.7]))
    R = np.array([R0 @ exp_so3(tk * Om0) for tk in t])
    v0 = np.array([0.05, -0.1, 0.02])
    b = np.array([-50.0, 20.0, 5.0]) + np.outer(t, v0)
    nu = np.einsum("kji,j->ki", R, v0)
    n = len(t)
    orbit = TargetOrbit(OrbitElements(6_878_137.0, 0.001, math.radians(51.6), 0.3, 0.2, 1.0),
                        t_elements_s=30.0)
    return Reference.from_arrays(
        t, b, np.tile(Om0, (n, 1)), nu, R=R, Om_dot=np.zeros((n, 3)),
        nu_dot=-np.cross(Om0, nu), force=np.column_stack([np.sin(t), np.cos(t), t / 100]),
        moment=np.column_stack([t, -t, 0 * t]) * 1e-3, frame=frame,
        target_orbit=orbit if frame is ReferenceFrame.TARGET_LVLH else None,
        metadata=ReferenceMetadata("npz-test", "2025-03-01T12:00:00.5Z", "chaser-A", "tgt"),
    )


def test_npz_round_trip_is_exact(tmp_path: Path) -> None:
    """read_npz(write_npz(ref)) == ref: every array bit for bit, frame, orbit, metadata."""
    for frame in ReferenceFrame:
        ref = _drifting_spinner(frame)
        path = write_npz(tmp_path / f"{frame.value}.npz", ref)
        back = read_npz(path)
        assert back == ref
        assert back.target_orbit == ref.target_orbit and back.metadata == ref.metadata


def test_npz_is_plain_numpy_and_atomic(tmp_path: Path) -> None:
    """The archive opens with numpy.load(allow_pickle=False); the header is JSON; a suffix
    other than .npz is kept; only the destination file is left in the folder."""
    ref = _drifting_spinner()
    path = write_npz(tmp_path / "ref.data", ref)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ref.data"]
    with np.load(path, allow_pickle=False) as data:
        np.testing.assert_array_equal(data["t"], ref.t)
        assert data["R"].shape == (len(ref), 3, 3)
        header = json.loads(str(data["header"][()]))
    assert header["frame"] == "target_lvlh" and header["epoch_utc"] == "2025-03-01T12:00:00.5Z"
    assert header["target_orbit"]["t_elements_s"] == 30.0


def test_npz_failed_write_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A write that fails midway leaves the previous file intact and no temporary behind."""
    ref = _drifting_spinner()
    path = write_npz(tmp_path / "ref.npz", ref)
    before = path.read_bytes()

    def boom(*_a: object, **_k: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(npz_mod.np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        write_npz(path, ref.replace(b=ref.b + 1.0))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ref.npz"]


def test_npz_bad_files(tmp_path: Path) -> None:
    """Non-NPZ files, archives without our arrays and wrong format tags are named errors;
    a file that is not a zip archive is called damaged (numpy's own message would suggest
    loading it with pickles allowed, which the reader never does)."""
    junk = tmp_path / "junk.npz"
    for content in (b"not a zip", bytes(range(256)) * 8):
        junk.write_bytes(content)
        with pytest.raises(ExportFormatError, match="not a readable arpo reference NPZ "
                           r"\(damaged, or not a zip archive of arrays\)") as exc:
            read_npz(junk)
        assert "pickle" not in str(exc.value)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.arange(3))
    with pytest.raises(ExportFormatError, match="missing"):
        read_npz(other)
    ref = _drifting_spinner()
    arrays = {k: getattr(ref, k) for k in ("t", "R", "b", "Om", "nu", "Om_dot", "nu_dot",
                                           "force", "moment")}
    tagged = tmp_path / "tagged.npz"
    np.savez(tagged, header=np.array(json.dumps({"format": "something/9"})), **arrays)
    with pytest.raises(ExportFormatError, match="format tag"):
        read_npz(tagged)
    arrays["t"] = arrays["t"][::-1].copy()
    header = json.dumps({"format": npz_mod.NPZ_FORMAT, "frame": "inertial"})
    np.savez(tagged, header=np.array(header), **arrays)
    with pytest.raises(ExportFormatError, match="strictly increasing"):
        read_npz(tagged)
