"""The mesh-refinement record of a solve: ``refinement.npz`` and its history as CSV/markdown.

``arpo solve`` with ``[refinement] enabled = true`` writes, beside the reference of the
refined solution, the refined mesh and the refinement history (:mod:`ocp.refinement`):

``refinement.npz`` (``numpy.savez``, no pickles), fields:

=========================  ===========  ====================================================
field                      shape        meaning
=========================  ===========  ====================================================
``format``                 ()           ``"arpo-refinement-1"``
``node_fractions``         (N+1,)       the refined mesh: node times / horizon (0 ... 1)
``node_times_s``           (N+1,)       its node times [s]
``horizon_s``              ()           the refined solution's horizon [s]
``defects``                (N,)         CVODES defect per interval on the refined mesh
``initial_node_fractions`` (N0+1,)      the mesh the refinement started from
``initial_defects``        (N0,)        the defect per interval of the first solve
``converged``              ()           whether the tolerances were met
``history_<column>``       (n,)         one entry per solve, :data:`HISTORY_COLUMNS`
=========================  ===========  ====================================================

A refinement of the phases of a multi-phase problem (:mod:`ocp.refinement_phases`) records
the phases' meshes end to end as the mesh (fractions of the total duration) and adds:

=============================  =======  ==================================================
field                          shape    meaning
=============================  =======  ==================================================
``phase_names``                (m,)     the phases, in time order
``phase_intervals``            (m,)     each phase's intervals on the refined mesh
``initial_phase_intervals``    (m,)     ... on the first mesh
``phase_history_<column>``     (n, m)   per solve and phase, :data:`PHASE_COLUMNS`
=============================  =======  ==================================================

A defect is ``max_i |x_CVODES(t_k+1) - x_k+1|_i / s_i`` over the interval (states divided by
their NLP scaling: dimensionless). ``history_degree`` is -1 for multiple shooting.
:func:`write_history_csv` and :func:`write_history_markdown` write the history as a table
(one row per solve); every writer is atomic.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dynamics.errors import DimensionError
from dynamics.hints import Arr
from guidance.io.atomic import atomic_open, atomic_path
from guidance.io.export.errors import ExportFormatError

__all__ = [
    "HISTORY_COLUMNS",
    "PHASE_COLUMNS",
    "REFINEMENT_FORMAT",
    "RefinementRecord",
    "history_markdown",
    "read_refinement_npz",
    "write_history_csv",
    "write_history_markdown",
    "write_refinement_npz",
]

#: ``format`` field of ``refinement.npz``.
REFINEMENT_FORMAT = "arpo-refinement-1"

#: History columns: name, unit ("" dimensionless), description.
HISTORY_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("iteration", "", "0: the solve the refinement started from"),
    ("N", "", "intervals of the mesh"),
    ("degree", "", "collocation degree (-1: multiple shooting)"),
    ("max_defect", "", "largest CVODES defect per interval (scaled states)"),
    ("max_violation", "", "largest path-constraint violation between the nodes (scaled)"),
    ("worst_interval", "", "the interval of the largest defect"),
    ("intervals_over", "", "intervals over the defect or constraint tolerance"),
    ("objective", "SI", "objective of the solve"),
    ("T_s", "s", "horizon"),
    ("solver_iterations", "", "NLP solver iterations"),
    ("solve_time_s", "s", "wall time of the solve"),
    ("success", "", "1 if the solver converged"),
    ("action", "", "what was done next"),
)
_NAMES = tuple(c[0] for c in HISTORY_COLUMNS)

#: Per-phase history columns of a multi-phase refinement: name, unit, description.
PHASE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("N", "", "the phase's intervals"),
    ("max_defect", "", "its largest CVODES defect per interval (scaled states)"),
    ("max_violation", "", "its largest path-constraint violation between the nodes"),
    ("objective", "SI", "its share of the objective"),
    ("T_s", "s", "its duration"),
)
_PHASE_NAMES = tuple(c[0] for c in PHASE_COLUMNS)
_INT = frozenset({"iteration", "N", "degree", "worst_interval", "intervals_over",
                  "solver_iterations", "success"})  # fmt: skip


@dataclass(frozen=True, eq=False)
class RefinementRecord:
    """What ``refinement.npz`` holds (module docstring), SI.

    Attributes:
        node_fractions: refined mesh ``(N + 1,)``, 0 to 1.
        horizon_s: horizon of the refined solution [s].
        defects: defect per interval on the refined mesh ``(N,)``.
        initial_node_fractions: the first mesh ``(N0 + 1,)``.
        initial_defects: defect per interval of the first solve ``(N0,)``.
        converged: whether the refinement met its tolerances.
        history: one array per :data:`HISTORY_COLUMNS` name, one entry per solve.
        phase_names: a multi-phase refinement's phases (empty: one phase).
        phase_intervals, initial_phase_intervals: their intervals on the refined and the
            first mesh.
        phase_history: one ``(solves, phases)`` array per :data:`PHASE_COLUMNS` name.
    """

    node_fractions: Arr
    horizon_s: float
    defects: Arr
    initial_node_fractions: Arr
    initial_defects: Arr
    converged: bool
    history: dict[str, np.ndarray]
    phase_names: tuple[str, ...] = ()
    phase_intervals: tuple[int, ...] = ()
    initial_phase_intervals: tuple[int, ...] = ()
    phase_history: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        m = len(self.phase_names)
        if m:
            if len(self.phase_intervals) != m or len(self.initial_phase_intervals) != m:
                raise DimensionError(
                    f"RefinementRecord: {m} phases but {len(self.phase_intervals)} and "
                    f"{len(self.initial_phase_intervals)} phase interval counts"
                )
            if sum(self.phase_intervals) != np.asarray(self.defects).size or sum(
                    self.initial_phase_intervals) != np.asarray(self.initial_defects).size:
                raise DimensionError(
                    f"RefinementRecord: the phases' intervals {list(self.phase_intervals)} "
                    f"(first mesh {list(self.initial_phase_intervals)}) do not add up to the "
                    f"mesh's {np.asarray(self.defects).size} "
                    f"({np.asarray(self.initial_defects).size})"
                )  # fmt: skip
            for n in _PHASE_NAMES:
                shape = np.shape(self.phase_history.get(n, np.zeros(0)))
                if len(shape) != 2 or shape[1] != m:
                    raise DimensionError(
                        f"RefinementRecord.phase_history[{n!r}] has shape {shape}, need "
                        f"(solves, {m})"
                    )
        missing = [n for n in _NAMES if n not in self.history]
        if missing:
            raise DimensionError(f"RefinementRecord.history lacks the columns {missing}")
        sizes = {int(np.asarray(self.history[n]).size) for n in _NAMES}
        if len(sizes) != 1:
            raise DimensionError(f"RefinementRecord.history: columns of different lengths {sizes}")
        for mesh, d, label in ((self.node_fractions, self.defects, "refined"),
                               (self.initial_node_fractions, self.initial_defects, "initial")):
            if np.asarray(mesh).size != np.asarray(d).size + 1:
                raise DimensionError(
                    f"RefinementRecord: the {label} mesh has {np.asarray(mesh).size} nodes "
                    f"but {np.asarray(d).size} interval defects (need one per interval)"
                )  # fmt: skip

    @property
    def node_times_s(self) -> Arr:
        """Node times of the refined mesh [s]."""
        return np.asarray(self.node_fractions, dtype=float) * self.horizon_s

    @property
    def rows(self) -> int:
        """Number of solves in the history."""
        return int(np.asarray(self.history["iteration"]).size)

    def cell(self, name: str, i: int) -> str:
        """Row ``i`` of column ``name`` as text (floats to 10 significant digits)."""
        v = np.asarray(self.history[name])[i]
        if name == "action":
            return str(v)
        if name in _INT:
            return str(int(v))
        return f"{float(v):.10g}"


def write_refinement_npz(path: str | os.PathLike[str], rec: RefinementRecord) -> Path:
    """Write ``rec`` as ``refinement.npz`` (module docstring), atomically."""
    dest = Path(path)
    fields: dict[str, np.ndarray] = {
        "format": np.array(REFINEMENT_FORMAT),
        "node_fractions": np.asarray(rec.node_fractions, dtype=float),
        "node_times_s": rec.node_times_s,
        "horizon_s": np.array(float(rec.horizon_s)),
        "defects": np.asarray(rec.defects, dtype=float),
        "initial_node_fractions": np.asarray(rec.initial_node_fractions, dtype=float),
        "initial_defects": np.asarray(rec.initial_defects, dtype=float),
        "converged": np.array(bool(rec.converged)),
    }
    for name in _NAMES:
        col = np.asarray(rec.history[name])
        fields[f"history_{name}"] = (col.astype(str) if name == "action" else
                                     col.astype(np.int64 if name in _INT else float))  # fmt: skip
    if rec.phase_names:
        fields["phase_names"] = np.asarray(rec.phase_names, dtype=str)
        fields["phase_intervals"] = np.asarray(rec.phase_intervals, dtype=np.int64)
        fields["initial_phase_intervals"] = np.asarray(rec.initial_phase_intervals,
                                                       dtype=np.int64)  # fmt: skip
        for name in _PHASE_NAMES:
            fields[f"phase_history_{name}"] = np.asarray(
                rec.phase_history[name], dtype=np.int64 if name == "N" else float)
    with atomic_path(dest) as tmp:
        np.savez(tmp, **fields)  # type: ignore[arg-type]
    return dest


def read_refinement_npz(path: str | os.PathLike[str]) -> RefinementRecord:
    """Read a ``refinement.npz`` written by :func:`write_refinement_npz`.

    Raises:
        ExportFormatError: not a readable NPZ, another format, a missing field or
            inconsistent sizes (the message names the file and the field).
    """
    src = Path(path)
    try:
        with np.load(src, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ExportFormatError(f"{src}: not a readable NPZ file ({exc})") from exc
    fmt = str(data.get("format", ""))
    if fmt != REFINEMENT_FORMAT:
        raise ExportFormatError(
            f"{src}: format {fmt or 'missing'!r}, expected {REFINEMENT_FORMAT!r} (a "
            "refinement.npz written by arpo solve with [refinement] enabled)"
        )
    need = ["node_fractions", "horizon_s", "defects", "initial_node_fractions",
            "initial_defects", "converged"] + [f"history_{n}" for n in _NAMES]  # fmt: skip
    missing = [k for k in need if k not in data]
    if missing:
        raise ExportFormatError(f"{src}: fields {missing} are missing")
    horizon = float(data["horizon_s"])
    if not (math.isfinite(horizon) and horizon > 0.0):
        raise ExportFormatError(f"{src}: horizon_s = {horizon!r} must be a finite time > 0")
    phases: dict[str, object] = {}
    if "phase_names" in data:  # a multi-phase refinement
        need = ["phase_intervals", "initial_phase_intervals"] + [
            f"phase_history_{n}" for n in _PHASE_NAMES]  # fmt: skip
        missing = [k for k in need if k not in data]
        if missing:
            raise ExportFormatError(f"{src}: phase_names is given but {missing} are missing")
        phases = {
            "phase_names": tuple(str(v) for v in np.atleast_1d(data["phase_names"])),
            "phase_intervals": tuple(int(v) for v in np.atleast_1d(data["phase_intervals"])),
            "initial_phase_intervals": tuple(
                int(v) for v in np.atleast_1d(data["initial_phase_intervals"])),
            "phase_history": {n: data[f"phase_history_{n}"] for n in _PHASE_NAMES},
        }  # fmt: skip
    try:
        return RefinementRecord(
            node_fractions=data["node_fractions"], horizon_s=horizon,
            defects=data["defects"], initial_node_fractions=data["initial_node_fractions"],
            initial_defects=data["initial_defects"], converged=bool(data["converged"]),
            history={n: data[f"history_{n}"] for n in _NAMES}, **phases,  # type: ignore[arg-type]
        )  # fmt: skip
    except ValueError as exc:
        raise ExportFormatError(f"{src}: {exc}") from exc


def _header(rec: RefinementRecord) -> list[str]:
    cols = [f"{n} [{u}]" if u else n for n, u, _ in HISTORY_COLUMNS]
    return cols + [f"{n} ({p})" + (f" [{u}]" if u else "") for p in rec.phase_names
                   for n, u, _ in PHASE_COLUMNS]  # fmt: skip


def _row(rec: RefinementRecord, i: int) -> list[str]:
    """Row ``i`` of the history, the phases' columns after the solve's."""
    cells = [rec.cell(n, i) for n in _NAMES]
    for j in range(len(rec.phase_names)):
        for n in _PHASE_NAMES:
            v = np.asarray(rec.phase_history[n])[i, j]
            cells.append(str(int(v)) if n == "N" else f"{float(v):.10g}")
    return cells


def write_history_csv(path: str | os.PathLike[str], rec: RefinementRecord) -> Path:
    """The history as CSV (a header row with the units, one row per solve), atomically."""
    dest = Path(path)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_header(rec))
    for i in range(rec.rows):
        w.writerow(_row(rec, i))
    with atomic_open(dest) as fh:
        fh.write(buf.getvalue())
    return dest


def history_markdown(rec: RefinementRecord) -> str:
    """The history as a markdown table, with a line on the final mesh."""
    state = "converged" if rec.converged else "NOT converged"
    lines = [
        f"Mesh refinement {state}: N {rec.initial_defects.size} -> {rec.defects.size}, "
        f"largest defect {float(np.max(rec.initial_defects)):.3e} -> "
        f"{float(np.max(rec.defects)):.3e}, T = {rec.horizon_s:.10g} s.",
    ]
    if rec.phase_names:
        lines.append("Phases (intervals, first mesh -> refined): " + ", ".join(
            f"{p} {a} -> {b}" for p, a, b in zip(rec.phase_names, rec.initial_phase_intervals,
                                                rec.phase_intervals, strict=True)) + ".")
    head = _header(rec)
    lines += ["", "| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for i in range(rec.rows):
        cells = [c.replace("|", "/") for c in _row(rec, i)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_history_markdown(path: str | os.PathLike[str], rec: RefinementRecord) -> Path:
    """:func:`history_markdown` written to ``path``, atomically."""
    dest = Path(path)
    with atomic_open(dest) as fh:
        fh.write(history_markdown(rec))
    return dest
