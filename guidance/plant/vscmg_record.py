"""The VSCMG units' record of a closed-loop run: ``vscmg.csv`` in the run folder.

:meth:`guidance.plant.vscmg_truth.VscmgTruthPlant.unit_history` keeps, per control sample,
the gimbal angles ``alpha``, gimbal rates ``alpha'`` and wheel speeds ``Omega`` of the
``n`` units, their stored momentum ``h`` (body axes, relative to the hub; the docking
OCP's, :func:`ocp.problems.docking.vscmg_model.stored_momentum`) and the singularity
measure ``m = det(C C^T)`` of the unit gimbal-torque directions. :func:`write_unit_log`
writes it as CSV (atomically; SI columns named with their unit), :func:`read_unit_log`
reads it back strictly (header checked, every value a finite number, times increasing),
for ``arpo animate``'s inset.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dynamics.hints import Arr
from guidance.io.atomic import atomic_open
from guidance.io.folders import OutputFolderError

__all__ = ["UNIT_LOG_NAME", "UnitLog", "UnitLogError", "read_unit_log", "unit_log_columns",
           "write_unit_log"]  # fmt: skip

#: File name of the record in a run folder.
UNIT_LOG_NAME = "vscmg.csv"


class UnitLogError(OutputFolderError):
    """A ``vscmg.csv`` that is not a record of :func:`write_unit_log` (a file of a run
    folder that cannot be used: the CLI's exit status 4)."""


def unit_log_columns(n: int) -> tuple[str, ...]:
    """The header of the record of ``n`` units (SI units in the names)."""
    return ("t_s", *(f"alpha{i}_rad" for i in range(n)),
            *(f"alpha_dot{i}_rad_s" for i in range(n)), *(f"Omega{i}_rad_s" for i in range(n)),
            "hx_Nms", "hy_Nms", "hz_Nms", "singularity_measure")  # fmt: skip


@dataclass(frozen=True, eq=False)
class UnitLog:
    """The record of one run (module docstring); time along axis 0.

    Attributes:
        t: sample times (k,) [s].
        alpha, alpha_dot: gimbal angles [rad] and rates [rad/s] (k, n).
        Omega: wheel speeds (k, n) [rad/s].
        h: stored momentum (k, 3) [N m s], body axes.
        m: singularity measure (k,) [-].
    """

    t: Arr
    alpha: Arr
    alpha_dot: Arr
    Omega: Arr
    h: Arr
    m: Arr

    @property
    def n(self) -> int:
        """Number of units."""
        return int(self.alpha.shape[1])

    @classmethod
    def from_history(cls, history: Arr, n: int) -> UnitLog:
        """From ``VscmgTruthPlant.unit_history()`` rows ``[t, alpha, alpha', Omega, h, m]``."""
        H = np.atleast_2d(np.asarray(history, dtype=float))
        if H.shape[1] != 3 * n + 5:
            raise UnitLogError(f"unit history has {H.shape[1]} columns, {3 * n + 5} expected "
                               f"for {n} units")  # fmt: skip
        return cls(H[:, 0], H[:, 1 : 1 + n], H[:, 1 + n : 1 + 2 * n],
                   H[:, 1 + 2 * n : 1 + 3 * n], H[:, 1 + 3 * n : 4 + 3 * n], H[:, -1])

    def sample(self, t: Arr) -> UnitLog:
        """The record at times ``t`` [s] (linear interpolation, held at the ends)."""
        ts = np.asarray(t, dtype=float).reshape(-1)

        def at(a: Arr) -> Arr:
            a2 = a.reshape(a.shape[0], -1)
            out = np.column_stack([np.interp(ts, self.t, a2[:, j]) for j in range(a2.shape[1])])
            return out.reshape((ts.size, *a.shape[1:]))

        return UnitLog(ts, at(self.alpha), at(self.alpha_dot), at(self.Omega), at(self.h),
                       at(self.m))  # fmt: skip


def write_unit_log(path: str | os.PathLike[str], record: UnitLog) -> Path:
    """Write ``record`` as ``vscmg.csv`` (header :func:`unit_log_columns`), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(unit_log_columns(record.n))
    rows = np.column_stack([record.t, record.alpha, record.alpha_dot, record.Omega, record.h,
                            record.m])  # fmt: skip
    for row in rows:
        w.writerow([repr(float(v)) for v in row])
    out = Path(path)
    with atomic_open(out, "w") as fh:
        fh.write(buf.getvalue())
    return out


def read_unit_log(path: str | os.PathLike[str]) -> UnitLog:
    """Read a ``vscmg.csv`` written by :func:`write_unit_log`.

    Raises:
        UnitLogError: an unreadable file, a header that is not the record's, a value that
            is not a finite number, times not increasing (one line naming the file).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UnitLogError(f"{p}: cannot read the VSCMG record: {exc}") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise UnitLogError(f"{p}: empty VSCMG record (no header)")
    header = tuple(rows[0])
    n = (len(header) - 5) // 3
    if n < 1 or header != unit_log_columns(n):
        raise UnitLogError(f"{p}: header {','.join(header[:4])},... is not a VSCMG record's "
                           f"({','.join(unit_log_columns(1)[:2])},...); rewrite it with the run")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)
    except ValueError as exc:
        raise UnitLogError(f"{p}: a value is not a number ({exc})") from None
    if data.size == 0 or data.ndim != 2 or data.shape[1] != len(header):
        raise UnitLogError(f"{p}: need rows of {len(header)} numbers after the header")
    if not np.all(np.isfinite(data)):
        raise UnitLogError(f"{p}: non-finite value in the VSCMG record")
    if data.shape[0] > 1 and not np.all(np.diff(data[:, 0]) > 0.0):
        raise UnitLogError(f"{p}: the times t_s are not increasing")
    return UnitLog.from_history(data, n)
