"""CSV export of a :class:`~guidance.reference.Reference`: one row per knot, units in names.

Layout (UTF-8, ``,`` separated, ``\\n`` line ends):

1. A comment block, one ``# key: value`` line per item, each value JSON-encoded:
   ``format`` (``"arpo-reference-csv/1"``), ``frame`` (``"inertial"`` or
   ``"target_lvlh"``), ``epoch_utc`` (UTC of ``t = 0``, or ``null``), ``scenario``,
   ``chaser``, ``target``, ``target_orbit`` (``null`` or an object with ``a_m``, ``e``,
   ``i_rad``, ``raan_rad``, ``argp_rad``, ``nu_rad``, ``t_elements_s``, ``mu_m3_s2``),
   ``rotation_tol``. Lines ``# | ...`` describe the columns for a human reader.
2. The header row, then the data rows (floats in shortest round-trip form).

Columns (body frame = the chaser's reference body frame):

=========================================  =========================================
``t_s``                                    time after ``epoch_utc`` [s]
``b_x_m, b_y_m, b_z_m``                    position ``b_r`` [m], frame components
``q_w, q_x, q_y, q_z``                     unit quaternion of ``R_r`` (body -> frame),
                                           scalar first, Hamilton, sign-continuous
``Om_x_rad_s, Om_y_rad_s, Om_z_rad_s``     body angular velocity ``Om_r`` [rad/s]
``nu_x_m_s, nu_y_m_s, nu_z_m_s``           body velocity ``nu_r`` [m/s]
``Om_dot_x_rad_s2`` ... ``Om_dot_z_rad_s2``  ``Om_r'`` [rad/s^2]
``nu_dot_x_m_s2`` ... ``nu_dot_z_m_s2``    ``nu_r'`` [m/s^2]
``F_x_N, F_y_N, F_z_N``                    feed-forward force [N], body frame
``M_x_Nm, M_y_Nm, M_z_Nm``                 feed-forward moment [N m], body frame
=========================================  =========================================

:func:`read_csv` rebuilds the reference: every column is exact; ``R_r`` comes back from the
quaternion, equal to round-off (``~1e-16``).
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import ArpoError
from guidance.io.atomic import atomic_open
from guidance.io.export._meta import header_fields, reference_header
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import Reference

__all__ = ["CSV_COLUMNS", "CSV_FORMAT", "read_csv", "write_csv"]

#: Format tag of the comment block.
CSV_FORMAT = "arpo-reference-csv/1"


def _xyz(stem: str, unit: str) -> list[str]:
    return [f"{stem}_{c}_{unit}" for c in "xyz"]


#: Column names, in order.
CSV_COLUMNS: tuple[str, ...] = tuple(
    ["t_s", *_xyz("b", "m"), "q_w", "q_x", "q_y", "q_z", *_xyz("Om", "rad_s"),
     *_xyz("nu", "m_s"), *_xyz("Om_dot", "rad_s2"), *_xyz("nu_dot", "m_s2"),
     *_xyz("F", "N"), *_xyz("M", "Nm")]
)

_DESCRIPTION = (
    "t_s: time after epoch_utc [s]",
    "b_*_m: position b_r [m] in the frame",
    "q_*: unit quaternion (w, x, y, z) of R_r, body -> frame, Hamilton, sign-continuous",
    "Om_*_rad_s, nu_*_m_s: body angular [rad/s] and translational [m/s] velocity, body frame",
    "Om_dot_*_rad_s2, nu_dot_*_m_s2: their time derivatives, body frame",
    "F_*_N, M_*_Nm: feed-forward force [N] and moment [N m], body frame",
)


def write_csv(path: str | os.PathLike[str], ref: Reference) -> Path:
    """Write ``ref`` as CSV (module docstring) to ``path``, atomically. Returns the path."""
    dest = Path(path)
    data = np.column_stack(
        (ref.t, ref.b, ref.q_wxyz, ref.Om, ref.nu, ref.Om_dot, ref.nu_dot, ref.force,
         ref.moment)
    )
    with atomic_open(dest, "w", encoding="utf-8") as fh:
        for key, value in reference_header(ref, CSV_FORMAT).items():
            fh.write(f"# {key}: {json.dumps(value, allow_nan=False)}\n")
        for line in _DESCRIPTION:
            fh.write(f"# | {line}\n")
        fh.write(",".join(CSV_COLUMNS) + "\n")
        for row in data:
            fh.write(",".join(repr(float(x)) for x in row) + "\n")
    return dest


def read_csv(path: str | os.PathLike[str]) -> Reference:
    """Read a file written by :func:`write_csv` (``ExportFormatError`` if malformed)."""
    src = Path(path)
    try:
        text = src.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExportFormatError(f"{src}: cannot be read as UTF-8 text: {exc}") from exc
    header: dict[str, Any] = {}
    lines = text.splitlines()
    first_data = 0
    for lineno, line in enumerate(lines, start=1):
        if not line.startswith("#"):
            first_data = lineno - 1
            break
        body = line[1:].strip()
        if body.startswith("|") or not body:
            continue
        key, sep, value = body.partition(":")
        if not sep:
            raise ExportFormatError(f"{src}:{lineno}: comment line is not '# key: value'")
        try:
            header[key.strip()] = json.loads(value)
        except json.JSONDecodeError as exc:
            raise ExportFormatError(
                f"{src}:{lineno}: value of {key.strip()!r} is not JSON"
            ) from exc
    else:
        raise ExportFormatError(f"{src}: no column header row after the comment block")
    fields = header_fields(header, CSV_FORMAT, str(src))
    rows = list(csv.reader(io.StringIO("\n".join(lines[first_data:]))))
    if tuple(c.strip() for c in rows[0]) != CSV_COLUMNS:
        raise ExportFormatError(
            f"{src}:{first_data + 1}: column header {rows[0]!r} differs from the expected "
            f"{list(CSV_COLUMNS)!r}"
        )
    values = []
    for i, row in enumerate(rows[1:], start=first_data + 2):
        if len(row) != len(CSV_COLUMNS):
            raise ExportFormatError(
                f"{src}:{i}: {len(row)} fields, expected {len(CSV_COLUMNS)}"
            )
        try:
            values.append([float(x) for x in row])
        except ValueError as exc:
            raise ExportFormatError(f"{src}:{i}: non-numeric field: {exc}") from exc
    arr = np.array(values, dtype=float).reshape(-1, len(CSV_COLUMNS))
    col = {name: j for j, name in enumerate(CSV_COLUMNS)}

    def block(first: str) -> Any:
        j = col[first]
        return arr[:, j : j + 3]

    try:
        return Reference.from_arrays(
            arr[:, 0],
            block("b_x_m"),
            block("Om_x_rad_s"),
            block("nu_x_m_s"),
            q_wxyz=arr[:, col["q_w"] : col["q_w"] + 4],
            Om_dot=block("Om_dot_x_rad_s2"),
            nu_dot=block("nu_dot_x_m_s2"),
            force=block("F_x_N"),
            moment=block("M_x_Nm"),
            frame=fields["frame"],
            target_orbit=fields["target_orbit"],
            metadata=fields["metadata"],
        ).replace(rotation_tol=fields["rotation_tol"])
    except ArpoError as exc:
        raise ExportFormatError(f"{src}: invalid reference data: {exc}") from exc
