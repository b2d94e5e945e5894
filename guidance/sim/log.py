"""Incremental, crash-tolerant log of a closed-loop run, and its loaders.

A run directory holds (names in :data:`FILES`):

``steps.csv``
    One row per sample, appended and flushed every step (survives a killed process: at most
    the last line is torn, and the loader drops it). A first comment line
    ``# format: arpo-closed-loop-steps/1``, a second comment line saying against what and
    in which axes every rate column is measured (:data:`RATES_NOTE`; readers skip comment
    lines before the header), the header row, then the rows: the numeric
    columns of :data:`COLUMNS` (floats in shortest round-trip form, so reading back is
    exact) and a last column ``stats_json``: the controller's stats as a JSON object.
``events.jsonl``
    One JSON object per event (``k``, ``t_s``, ``kind``, ``cause``, ``message``, ...),
    flushed as written: run start, guard replacements with their cause, controller
    statuses other than ``ok``, controller events, dwell start, termination, errors.
``snapshot.npz``
    Every ``snapshot_every_steps`` steps (and at the end, also after an exception) an
    atomic rewrite of the whole log so far: ``rows`` ``(N, len(COLUMNS))``, ``columns``,
    ``stats_json`` ``(N,)``, the controller predictions packed as ``prediction_k``,
    ``prediction_offsets``, ``prediction_shapes``, ``prediction_data``, and ``header`` (a JSON
    object: format tag, code tables, run constants). Read with ``allow_pickle=False``.
``manifest.json``
    ``guidance.io.export.manifest`` format, written atomically at the start (status
    ``running``), at the end, and on any exception or ``KeyboardInterrupt``: status, reason,
    final errors, delta-v, timing statistics, fallback counts.

Row ``k`` is the sample at ``t_k``: the true state at ``t_k`` (before the step), the
measurement taken then, the controller's command, the command sent to the plant after the
guard, the actuator output held over ``[t_k, t_k + dt)``, the true docking errors at
``t_k``, status codes (``guidance.sim.status``) and wall times. The final row (the
state at which the run ended) has no command (NaN, codes -1).

Column groups (``log[group]`` is ``(N,)`` or ``(N, n)``):

==================  =====  ==============================================================
``k``, ``t_s``      1      sample index, plant time [s]
``x_truth``         26     plant state ``[b, q_wxyz, v, Om]`` chaser then target (inertial
                           position/velocity, body rates; ``guidance.plant.truth``)
``rel_truth``       20     true relative state, ``measurement_vector`` layout (LVLH)
``meas``            20     measurement given to the controller (NaN: dropout)
``u_controller``    6      the controller's ``u_body`` as returned (NaN if it raised)
``u_command``       6      sent to the plant after the guard [N, N m], body frame
``u_limited``       6      after saturation / minimum impulse (actuator model)
``u_applied``       6      acting on the chaser (misalignment included)
``saturated``       6      1 where a limit changed the command
``min_impulse``     6      1 where the minimum impulse rule changed it
``dock``            20     true port errors (``DockingErrors``): position LVLH, target
                           frame; velocity LVLH, target frame; relative rate (target
                           frame); misalignment, roll [rad]; norms
``controller_status``  1   ``ControlStatus`` code of the controller's decision
``guard``           1      ``GuardCause`` code
``source``          1      ``CommandSource`` code
``criteria_met``    1      1 when every success criterion held at ``t_k`` (no dwell)
``time_controller_s``  1   wall time of the controller call(s) [s]
``time_plant_s``    1      wall time of the plant calls (truth, measure, step) [s]
``time_loop_s``     1      the rest of the iteration (guard, checks, bookkeeping), before
                           this row's own write [s]
==================  =====  ==============================================================
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ArpoError, ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import check_nonnegative
from guidance.io.atomic import atomic_open
from guidance.io.export.errors import ExportFormatError
from guidance.io.export.manifest import read_manifest, to_jsonable, write_manifest

__all__ = [
    "COLUMNS",
    "COLUMN_GROUPS",
    "FILES",
    "SNAPSHOT_FORMAT",
    "STEPS_FORMAT",
    "ClosedLoopLog",
    "LogOptions",
    "RunLogger",
    "group_slices",
    "load_log",
    "read_events",
    "read_snapshot",
    "read_steps_csv",
    "slices_of",
]


#: Format tag of ``steps.csv``.
STEPS_FORMAT = "arpo-closed-loop-steps/1"
#: Format tag of ``snapshot.npz``.
SNAPSHOT_FORMAT = "arpo-closed-loop-snapshot/1"
#: File names inside a run directory.
FILES = {
    "steps": "steps.csv",
    "events": "events.jsonl",
    "snapshot": "snapshot.npz",
    "manifest": "manifest.json",
}

_XYZ = ("x", "y", "z")
_Q = ("w", "x", "y", "z")


def _vec(prefix: str, comps: Sequence[str] = _XYZ) -> list[str]:
    return [f"{prefix}_{c}" for c in comps]


_STATE = [
    name
    for body in ("c", "t")
    for name in (_vec(f"{body}_b_m") + _vec(f"{body}_q", _Q) + _vec(f"{body}_v_m_s")
                 + _vec(f"{body}_Om_rad_s"))
]
_REL = (_vec("rho_m") + _vec("rho_dot_m_s") + _vec("q_cl", _Q) + _vec("q_tl", _Q)
        + _vec("Om_c_rad_s") + _vec("Om_t_rad_s"))
_U = _vec("phi_N") + _vec("tau_Nm")

#: The second comment line of ``steps.csv``: what every angular rate is measured against,
#: and in which axes (the column names alone do not say).
RATES_NOTE = (
    "rates: c_Om_rad_s_*, t_Om_rad_s_* (x_truth) and Om_c_rad_s_*, Om_t_rad_s_* "
    "(rel_truth, meas) are each body's angular velocity relative to INERTIAL space in its "
    "own body axes; w_rel_rad_s_* (dock) is the chaser's relative to the target, in target "
    "body axes; rho_m_*, rho_dot_m_s_* are LVLH, rho_dot as seen in the rotating LVLH frame"
)
_DOCK = (_vec("d_lvlh_m") + _vec("d_target_m") + _vec("v_lvlh_m_s") + _vec("v_target_m_s")
         + _vec("w_rel_rad_s") + ["axis_misalignment_rad", "roll_error_rad",
                                  "position_error_m", "relative_speed_m_s",
                                  "angular_rate_rad_s"])

#: ``(group, sub-column names or None for a scalar column)``, in column order.
COLUMN_GROUPS: tuple[tuple[str, tuple[str, ...] | None], ...] = (
    ("k", None),
    ("t_s", None),
    ("x_truth", tuple(_STATE)),
    ("rel_truth", tuple(_REL)),
    ("meas", tuple(_REL)),
    ("u_controller", tuple(_U)),
    ("u_command", tuple(_U)),
    ("u_limited", tuple(_U)),
    ("u_applied", tuple(_U)),
    ("saturated", tuple(_U)),
    ("min_impulse", tuple(_U)),
    ("dock", tuple(_DOCK)),
    ("controller_status", None),
    ("guard", None),
    ("source", None),
    ("criteria_met", None),
    ("time_controller_s", None),
    ("time_plant_s", None),
    ("time_loop_s", None),
)

#: Numeric column names (``group`` or ``group.sub``), in order.
COLUMNS: tuple[str, ...] = tuple(
    name
    for group, subs in COLUMN_GROUPS
    for name in ([group] if subs is None else [f"{group}.{s}" for s in subs])
)

_STATS_COLUMN = "stats_json"


def slices_of(columns: Sequence[str]) -> dict[str, slice | int]:
    """Column index (scalar group: a name without ``.``) or slice (vector group: consecutive
    names ``group.sub``) of each group of a row with these ``columns``."""
    out: dict[str, slice | int] = {}
    k = 0
    while k < len(columns):
        group, dot, _ = columns[k].partition(".")
        if not dot:
            out[group] = k
            k += 1
            continue
        j = k
        while j < len(columns) and columns[j].partition(".")[0] == group:
            j += 1
        out[group] = slice(k, j)
        k = j
    return out


def group_slices() -> dict[str, slice | int]:
    """Column index (scalar group) or slice (vector group) of each group in a docking row."""
    return slices_of(COLUMNS)


_SLICES = group_slices()


def _stats_json(stats: Mapping[str, Any]) -> str:
    try:
        return json.dumps(to_jsonable(dict(stats), "stats"), allow_nan=False,
                          separators=(",", ":"))
    except (ArpoError, TypeError, ValueError) as exc:
        return json.dumps({"_unserialisable": str(exc)})


# ----------------------------------------------------------------------- loaded log
@dataclass(frozen=True, eq=False)
class ClosedLoopLog:
    """A closed-loop log in memory (from a run, the CSV, or a snapshot).

    Attributes:
        rows: ``(N, len(COLUMNS))`` numeric rows.
        stats: the controller's stats of each row (``{}`` where none).
        events: the event records, in order.
        predictions: ``{k: prediction array}`` for the rows that had one.
        manifest: the manifest, if one was read.
        torn_lines: lines dropped because the file ended inside them (0 or 1 per file).
        header: the snapshot header (run constants), if read from one.
        columns: names of the numeric columns (:data:`COLUMNS` for the docking loop; other
            plants of :class:`guidance.sim.runner.ClosedLoopRun` log their own).
    """

    rows: Arr
    stats: tuple[dict[str, Any], ...] = ()
    events: tuple[dict[str, Any], ...] = ()
    predictions: Mapping[int, Arr] = field(default_factory=dict)
    manifest: dict[str, Any] | None = None
    torn_lines: int = 0
    header: dict[str, Any] | None = None
    columns: tuple[str, ...] = COLUMNS
    _slices: dict[str, slice | int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "columns", tuple(self.columns))
        object.__setattr__(self, "_slices",
                           _SLICES if self.columns == COLUMNS else slices_of(self.columns))

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    def __getitem__(self, group: str) -> Arr:
        """Columns of ``group`` (:data:`COLUMN_GROUPS` for the docking loop): ``(N,)`` or
        ``(N, n)``."""
        slices = self._slices
        try:
            sl = slices[group]
        except KeyError:
            raise KeyError(
                f"unknown log group {group!r}; groups are {list(slices)}"
            ) from None
        return self.rows[:, sl]

    def column(self, name: str) -> Arr:
        """One column by its full name (:data:`COLUMNS`, e.g. ``"u_applied.phi_N_x"``)."""
        try:
            return self.rows[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"unknown log column {name!r}") from None

    def stat(self, name: str) -> Arr:
        """The numeric stat ``name`` of each row (NaN where absent or not a number)."""
        out = np.full(len(self), np.nan)
        for i, s in enumerate(self.stats):
            v = s.get(name)
            if isinstance(v, bool | int | float) and not isinstance(v, str):
                out[i] = float(v)
        return out

    @property
    def commanded_rows(self) -> NDArray[np.bool_]:
        """Rows at which a command was applied (all but the final / abort row)."""
        return np.asarray(self["source"] >= 0)


# ----------------------------------------------------------------------- writer
@dataclass(frozen=True)
class LogOptions:
    """When the log is written.

    Attributes:
        snapshot_every_steps: steps between NPZ snapshots (>= 1).
        snapshot_min_interval_s: least wall time between two snapshots [s]; the interval is
            also at least 10x the last snapshot's write time, so rewriting a growing
            snapshot never costs more than ~10 % of the run.
        fsync_csv: ``os.fsync`` the CSV and events files at every snapshot (flushing, which
            is done every step, already survives a killed process; fsync also survives a
            power loss).
    """

    snapshot_every_steps: int = 100
    snapshot_min_interval_s: float = 2.0
    fsync_csv: bool = True

    def __post_init__(self) -> None:
        n = self.snapshot_every_steps
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ModelParameterError(f"snapshot_every_steps = {n!r} must be an integer >= 1")
        object.__setattr__(self, "snapshot_min_interval_s",
                           check_nonnegative(self.snapshot_min_interval_s,
                                             "snapshot_min_interval_s", "s"))


class RunLogger:
    """Keeps a run's log in memory and, with a directory, writes it incrementally
    (module docstring). ``path=None`` logs in memory only.

    Use: ``open()``, then ``record()`` once per row and ``event()`` as needed,
    ``write_manifest()`` whenever, ``close()`` at the end (idempotent; writes the final
    snapshot).
    """

    def __init__(self, path: str | os.PathLike[str] | None, options: LogOptions | None = None,
                 header: Mapping[str, Any] | None = None,
                 columns: Sequence[str] = COLUMNS) -> None:
        self.path = None if path is None else Path(path)
        self.options = options if options is not None else LogOptions()
        if not isinstance(self.options, LogOptions):
            raise ModelParameterError(
                f"log options must be LogOptions, got {type(self.options).__name__}"
            )
        self.columns = tuple(columns)
        self.header: dict[str, Any] = {"format": SNAPSHOT_FORMAT, "columns": list(self.columns),
                                       **to_jsonable(dict(header or {}), "header")}
        self._rows: list[Arr] = []
        self._stats: list[str] = []
        self._stats_dicts: list[dict[str, Any]] = []
        self._events: list[dict[str, Any]] = []
        self._predictions: dict[int, Arr] = {}
        self._csv: IO[str] | None = None
        self._jsonl: IO[str] | None = None
        self._since_snapshot = 0
        self._last_snapshot_wall = time.perf_counter()
        self._last_snapshot_cost = 0.0
        self.write_times_s: list[float] = []
        """Wall time of each row's write (CSV line, flush, snapshot if due) [s]."""
        self._closed = False

    def file(self, key: str) -> Path | None:
        """Path of ``FILES[key]`` in the run directory (``None`` in memory)."""
        return None if self.path is None else self.path / FILES[key]

    def open(self) -> None:
        """Create the directory and (re)write the CSV header and an empty events file."""
        if self.path is None:
            return
        self.path.mkdir(parents=True, exist_ok=True)
        self._csv = open(self.path / FILES["steps"], "w", encoding="utf-8", newline="")
        self._csv.write(f"# format: {STEPS_FORMAT}\n")
        self._csv.write(f"# {RATES_NOTE}\n")
        self._csv.write(",".join((*self.columns, _STATS_COLUMN)) + "\n")
        self._csv.flush()
        self._jsonl = open(self.path / FILES["events"], "w", encoding="utf-8", newline="")
        snap = self.path / FILES["snapshot"]
        if snap.exists():
            snap.unlink()

    def record(self, row: Arr, stats: Mapping[str, Any] | None = None,
               prediction: Arr | None = None) -> None:
        """Append one row (``len(columns)`` floats) with its stats and prediction."""
        t0 = time.perf_counter()
        r = np.array(row, dtype=float).reshape(-1)
        if r.size != len(self.columns):
            raise ModelParameterError(
                f"log row has {r.size} entries, expected {len(self.columns)}"
            )
        sd = dict(stats or {})
        sj = _stats_json(sd)
        k = len(self._rows)
        self._rows.append(r)
        self._stats.append(sj)
        self._stats_dicts.append(json.loads(sj))
        if prediction is not None:
            self._predictions[k] = np.array(prediction, dtype=float)
        if self._csv is not None:
            line = ",".join(map(repr, r.tolist()))
            self._csv.write(line + ',"' + sj.replace('"', '""') + '"\n')
            self._csv.flush()
        self._since_snapshot += 1
        if self.path is not None and self._snapshot_due():
            self.snapshot()
        self.write_times_s.append(time.perf_counter() - t0)

    def event(self, k: int, t: float, kind: str, message: str = "", cause: str = "",
              **extra: Any) -> dict[str, Any]:
        """Append an event record (written and flushed at once); returns it."""
        ev = {"k": int(k), "t_s": float(t), "kind": kind, "cause": cause, "message": message}
        ev.update(to_jsonable(extra, "event"))
        ev = to_jsonable(ev, "event")
        self._events.append(ev)
        if self._jsonl is not None:
            self._jsonl.write(json.dumps(ev, allow_nan=False) + "\n")
            self._jsonl.flush()
        return ev

    def _snapshot_due(self) -> bool:
        if self._since_snapshot < self.options.snapshot_every_steps:
            return False
        wait = max(self.options.snapshot_min_interval_s, 10.0 * self._last_snapshot_cost)
        return time.perf_counter() - self._last_snapshot_wall >= wait

    def snapshot(self) -> Path | None:
        """Atomically rewrite ``snapshot.npz`` with everything logged so far."""
        if self.path is None:
            return None
        t0 = time.perf_counter()
        if self.options.fsync_csv:
            for fh in (self._csv, self._jsonl):
                if fh is not None and not fh.closed:
                    fh.flush()
                    os.fsync(fh.fileno())
        ks = sorted(self._predictions)
        preds = [self._predictions[k] for k in ks]
        shapes = np.array([p.shape for p in preds], dtype=np.int64).reshape(-1, 2)
        sizes = shapes.prod(axis=1) if len(preds) else np.zeros(0, dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        data = (np.concatenate([p.reshape(-1) for p in preds]) if preds
                else np.zeros(0))
        rows = (np.vstack(self._rows) if self._rows else np.zeros((0, len(self.columns))))
        dest = self.path / FILES["snapshot"]
        with atomic_open(dest, "wb") as fh:
            np.savez(
                fh,  # type: ignore[arg-type]
                header=np.array(json.dumps(self.header, allow_nan=False)),
                columns=np.array(self.columns),
                rows=rows,
                stats_json=np.array(self._stats, dtype=str),
                prediction_k=np.array(ks, dtype=np.int64),
                prediction_offsets=offsets,
                prediction_shapes=shapes,
                prediction_data=data,
            )
        self._since_snapshot = 0
        self._last_snapshot_wall = time.perf_counter()
        self._last_snapshot_cost = self._last_snapshot_wall - t0
        return dest

    def write_manifest(self, content: Mapping[str, Any]) -> Path | None:
        """Atomically (re)write ``manifest.json`` (``guidance.io.export.manifest`` format)."""
        dest = self.file("manifest")
        if dest is None:
            return None
        write_manifest(dest, content)
        return dest

    def close(self) -> None:
        """Final snapshot, then close the files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.snapshot()
        finally:
            for fh in (self._csv, self._jsonl):
                if fh is not None and not fh.closed:
                    fh.flush()
                    os.fsync(fh.fileno())
                    fh.close()

    @property
    def n_rows(self) -> int:
        """Rows recorded so far."""
        return len(self._rows)

    @property
    def events(self) -> tuple[dict[str, Any], ...]:
        """Event records so far."""
        return tuple(self._events)

    def to_log(self, manifest: dict[str, Any] | None = None) -> ClosedLoopLog:
        """The log so far as a :class:`ClosedLoopLog`."""
        rows = np.vstack(self._rows) if self._rows else np.zeros((0, len(self.columns)))
        return ClosedLoopLog(rows, tuple(self._stats_dicts), tuple(self._events),
                             dict(self._predictions), manifest, 0, dict(self.header),
                             self.columns)


# ----------------------------------------------------------------------- readers
def _split_complete(text: str) -> tuple[list[str], int]:
    """Lines of ``text``; a last line without its newline is torn and dropped."""
    lines = text.split("\n")
    torn = 0
    if lines and lines[-1] != "":
        torn = 1
    return lines[:-1], torn


def read_steps_csv(
    path: str | os.PathLike[str], columns: Sequence[str] = COLUMNS,
) -> tuple[Arr, tuple[dict[str, Any], ...], int]:
    """Read ``steps.csv``: ``(rows (N, len(columns)), stats per row, torn lines)``;
    ``columns`` are the expected numeric columns (the docking loop's by default).

    A last line cut short (the process was killed while writing it) is dropped and counted
    in ``torn``; any other malformed line raises ``ExportFormatError``.
    """
    src = Path(path)
    try:
        text = src.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExportFormatError(f"{src}: cannot be read: {exc}") from exc
    lines, torn = _split_complete(text)
    if not lines or lines[0] != f"# format: {STEPS_FORMAT}":
        raise ExportFormatError(
            f"{src}: not a closed-loop steps file (first line must be "
            f"'# format: {STEPS_FORMAT}')"
        )
    head = 1  # comment lines (the frames note) may follow the format line
    while head < len(lines) and lines[head].startswith("#"):
        head += 1
    if len(lines) <= head:
        raise ExportFormatError(f"{src}: the header row is missing")
    header = lines[head].split(",")
    if header != [*columns, _STATS_COLUMN]:
        raise ExportFormatError(f"{src}: unexpected columns (format {STEPS_FORMAT} expected)")
    rows: list[list[float]] = []
    stats: list[dict[str, Any]] = []
    n = len(columns)
    body = lines[head + 1:]
    for i, line in enumerate(body):
        try:
            fields = next(csv.reader(io.StringIO(line)))
            if len(fields) != n + 1:
                raise ValueError(f"{len(fields)} fields, expected {n + 1}")
            rows.append([float(x) for x in fields[:n]])
            st = json.loads(fields[n])
            stats.append(st if isinstance(st, dict) else {})
        except (ValueError, StopIteration, csv.Error) as exc:
            if i == len(body) - 1 and torn == 0:
                torn = 1  # the newline made it to disk but the line is incomplete
                break
            raise ExportFormatError(f"{src}: line {i + head + 2} is malformed: {exc}") from exc
    arr = np.array(rows, dtype=float).reshape(-1, n)
    return arr, tuple(stats), torn


def read_events(path: str | os.PathLike[str]) -> tuple[tuple[dict[str, Any], ...], int]:
    """Read ``events.jsonl``: ``(events, torn lines)`` (a cut-short last line is dropped)."""
    src = Path(path)
    try:
        text = src.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExportFormatError(f"{src}: cannot be read: {exc}") from exc
    lines, torn = _split_complete(text)
    out: list[dict[str, Any]] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if i == len(lines) - 1 and torn == 0:
                torn = 1
                break
            raise ExportFormatError(f"{src}: line {i + 1} is not JSON: {exc}") from exc
    return tuple(out), torn


def read_snapshot(path: str | os.PathLike[str],
                  columns: Sequence[str] = COLUMNS) -> ClosedLoopLog:
    """Read ``snapshot.npz`` with the expected numeric ``columns`` (``ExportFormatError``
    if it is not one)."""
    src = Path(path)
    try:
        with np.load(src, allow_pickle=False) as data:
            header = json.loads(str(data["header"][()]))
            if header.get("format") != SNAPSHOT_FORMAT:
                raise ExportFormatError(
                    f"{src}: format tag {header.get('format')!r}, expected {SNAPSHOT_FORMAT!r}"
                )
            if tuple(str(c) for c in data["columns"]) != tuple(columns):
                raise ExportFormatError(f"{src}: unexpected columns")
            rows = np.array(data["rows"], dtype=float).reshape(-1, len(columns))
            stats = tuple(json.loads(str(s)) for s in data["stats_json"])
            ks = data["prediction_k"]
            offs = data["prediction_offsets"]
            shapes = data["prediction_shapes"]
            flat = data["prediction_data"]
            preds = {
                int(k): np.array(flat[offs[i] : offs[i + 1]]).reshape(tuple(shapes[i]))
                for i, k in enumerate(ks)
            }
    except ExportFormatError:
        raise
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else (
            f"missing entry {exc}" if isinstance(exc, KeyError)
            else "damaged, or not a zip archive of arrays")
        raise ExportFormatError(
            f"{src}: not a readable closed-loop snapshot ({why}); run the command again "
            "into an empty folder"
        ) from exc
    return ClosedLoopLog(rows, stats, (), preds, None, 0, header, tuple(columns))


def load_log(directory: str | os.PathLike[str],
             columns: Sequence[str] = COLUMNS) -> ClosedLoopLog:
    """Load a run directory: rows and stats from ``steps.csv`` (the most complete record),
    events from ``events.jsonl``, predictions and header from ``snapshot.npz`` and the
    manifest when those exist. Works on the directory of a killed run. ``columns``: the
    plant's numeric columns (the docking loop's by default)."""
    d = Path(directory)
    rows, stats, torn = read_steps_csv(d / FILES["steps"], columns)
    events: tuple[dict[str, Any], ...] = ()
    ev_file = d / FILES["events"]
    if ev_file.exists():
        events, torn_ev = read_events(ev_file)
        torn += torn_ev
    preds: Mapping[int, Arr] = {}
    header = None
    snap = d / FILES["snapshot"]
    if snap.exists():
        s = read_snapshot(snap, columns)
        preds, header = s.predictions, s.header
    manifest = None
    man = d / FILES["manifest"]
    if man.exists():
        manifest = read_manifest(man)
    return ClosedLoopLog(rows, stats, events, preds, manifest, torn, header, tuple(columns))


def summary_stats(values: Sequence[float] | Arr) -> dict[str, float]:
    """``{count, median, p95, max, mean}`` of the finite ``values`` (NaN when none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        nan = math.nan
        return {"count": 0, "median": nan, "p95": nan, "max": nan, "mean": nan}
    return {
        "count": int(v.size),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95.0)),
        "max": float(np.max(v)),
        "mean": float(np.mean(v)),
    }
