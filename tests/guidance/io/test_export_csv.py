"""CSV export: documented columns with units, round trip, independent parsing, bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.orbits import OrbitElements
from dynamics.quaternion import quat_to_rot
from dynamics.so3 import exp_so3
from guidance.io.export import CSV_COLUMNS, ExportFormatError, read_csv, write_csv
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit


def _drifting_spinner(frame: ReferenceFrame = ReferenceFrame.TARGET_LVLH) -> Reference:
    """R = R0 exp(t Om0) turning through more than pi, b = b0 + v0 t, nu = R^T v0,
    nu' = -Om0 x nu (thesis eqs. 7-8): consistent closed form with feed-forward."""
    t = np.linspace(0.0, 120.0, 41)
    Om0 = np.array([0.01, -0.02, 0.05])
    R0 = exp_so3(np.array([0.4, 0.1, -0.7]))
    R = np.array([R0 @ exp_so3(tk * Om0) for tk in t])
    v0 = np.array([0.05, -0.1, 0.02])
    b = np.array([-50.0, 20.0, 5.0]) + np.outer(t, v0)
    nu = np.einsum("kji,j->ki", R, v0)
    n = len(t)
    orbit = TargetOrbit(OrbitElements(6_878_137.0, 0.001, math.radians(51.6), 0.3, 0.2, 1.0))
    return Reference.from_arrays(
        t, b, np.tile(Om0, (n, 1)), nu, R=R, Om_dot=np.zeros((n, 3)),
        nu_dot=-np.cross(Om0, nu), force=np.column_stack([np.sin(t), np.cos(t), t / 100]),
        moment=np.column_stack([t, -t, 0 * t]) * 1e-3, frame=frame,
        target_orbit=orbit if frame is ReferenceFrame.TARGET_LVLH else None,
        metadata=ReferenceMetadata("csv: test, \"quoted\"", "2025-03-01T12:00:00Z", "chaser"),
    )


def test_csv_round_trip(tmp_path: Path) -> None:
    """read_csv(write_csv(ref)): every column exact, R rebuilt from q to round-off, frame,
    orbit and metadata (with commas and quotes in the scenario name) equal."""
    for frame in ReferenceFrame:
        ref = _drifting_spinner(frame)
        back = read_csv(write_csv(tmp_path / "ref.csv", ref))
        for name in ("t", "b", "Om", "nu", "Om_dot", "nu_dot", "force", "moment"):
            np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))
        np.testing.assert_allclose(back.R, ref.R, rtol=0, atol=1e-15)
        assert back.allclose(ref, rtol=0, atol=1e-15)
        assert back.frame is frame and back.metadata == ref.metadata
        assert back.target_orbit == ref.target_orbit
        assert sorted(p.name for p in tmp_path.iterdir()) == ["ref.csv"]


def test_csv_columns_documented_and_readable_by_numpy(tmp_path: Path) -> None:
    """The header row is the documented column list; numpy reads the table by name with the
    comment block skipped; the quaternion columns are unit, sign-continuous and give R."""
    ref = _drifting_spinner()
    path = write_csv(tmp_path / "ref.csv", ref)
    lines = path.read_text().splitlines()
    assert lines[0] == '# format: "arpo-reference-csv/1"'
    assert '# frame: "target_lvlh"' in lines and '# epoch_utc: "2025-03-01T12:00:00Z"' in lines
    header = next(ln for ln in lines if not ln.startswith("#"))
    assert header.split(",") == list(CSV_COLUMNS)
    assert {"t_s", "b_x_m", "q_w", "Om_z_rad_s", "nu_y_m_s", "F_x_N", "M_z_Nm"} <= set(CSV_COLUMNS)
    n_comments = lines.index(header)
    table = np.genfromtxt(path, delimiter=",", skip_header=n_comments, names=True)
    np.testing.assert_array_equal(table["t_s"], ref.t)
    np.testing.assert_array_equal(table["F_y_N"], ref.force[:, 1])
    q = np.column_stack([table["q_w"], table["q_x"], table["q_y"], table["q_z"]])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)
    for k in (0, len(ref) // 2, len(ref) - 1):
        np.testing.assert_allclose(quat_to_rot(q[k]), ref.R[k], atol=1e-15)


def test_csv_bad_files(tmp_path: Path) -> None:
    """Wrong column header, wrong field count, bad header value or non-increasing times are
    ExportFormatError with the line."""
    ref = _drifting_spinner()
    good = write_csv(tmp_path / "ref.csv", ref).read_text().splitlines()
    hdr = next(i for i, ln in enumerate(good) if not ln.startswith("#"))
    cases = {
        "column header": good[:hdr] + [good[hdr].replace("b_x_m", "b_x_km")] + good[hdr + 1:],
        "fields, expected": good[:hdr + 2] + [good[hdr + 2] + ",1.0"] + good[hdr + 3:],
        "strictly increasing": good[:hdr + 1] + [good[hdr + 2], good[hdr + 1]] + good[hdr + 3:],
        "is not JSON": [good[0], "# frame: target_lvlh"] + good[2:],
        "format tag": ['# format: "other/1"'] + good[1:],
    }
    for message, lines in cases.items():
        bad = tmp_path / "bad.csv"
        bad.write_text("\n".join(lines) + "\n")
        with pytest.raises(ExportFormatError, match=message):
            read_csv(bad)
