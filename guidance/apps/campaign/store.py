"""Nothing-lost persistence of a campaign: manifest, per-run files, append-only index.

Folder layout (everything written by the parent process only)::

    OUT/manifest.json        format, spec, run function, versions, start history (atomic)
    OUT/index.jsonl          one JSON line per finished run, appended and fsync'd
    OUT/runs/run_000012.json the run's row: parameters, status, metrics, error (atomic)
    OUT/runs/run_000012.npz  the run's log arrays, when it returned any (atomic)
    OUT/.lock                advisory lock: one campaign process per folder at a time

A run is *complete* when its index line exists and its files read back. The order of the
writes (NPZ, then row, then index line, each atomic) means a crash at any instant leaves
either a complete run or files that are simply overwritten when the run is redone; a torn
last index line (crash during the append) is cut off on the next open. On resume the index
is rebuilt without torn lines, duplicates or entries whose files fail to read, so every run
appears exactly once.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import os
import platform
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO, Any

import numpy as np

from dynamics import __version__
from guidance.apps.campaign.dispersion import CampaignSpec
from guidance.apps.campaign.executor import CampaignError, RunOutcome
from guidance.io.atomic import atomic_open, atomic_path
from guidance.io.folders import OutputFolderError

__all__ = [
    "MANIFEST_FORMAT",
    "CampaignFolderError",
    "CampaignStore",
    "IndexEntry",
    "describe_run_function",
    "dict_differences",
    "read_rows",
]

class CampaignFolderError(CampaignError, OutputFolderError):
    """The campaign folder cannot be used: another campaign's, unreadable, or locked."""


#: Format tag of manifest.json.
MANIFEST_FORMAT = "arpo-campaign/1"
INDEX_NAME = "index.jsonl"
MANIFEST_NAME = "manifest.json"
RUNS_DIR = "runs"


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _json_safe(value: Any) -> Any:
    """NaN and infinities become null (strict JSON); numpy scalars become Python ones."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform(),
           "arpo-toolkit": __version__}  # fmt: skip
    for dist in ("numpy", "casadi", "dask", "distributed"):
        with contextlib.suppress(PackageNotFoundError):
            out[dist] = version(dist)
    return out


def describe_run_function(run_fn: Any) -> str:
    """Stable identity of a run function: ``module.qualname``, plus the ``repr`` of a
    dataclass instance (its configuration). Part of the identity checked on resume."""
    import dataclasses

    if dataclasses.is_dataclass(run_fn) and not isinstance(run_fn, type):
        cls = type(run_fn)
        return f"{cls.__module__}.{cls.__qualname__}:{run_fn!r}"
    name = getattr(run_fn, "__qualname__", None) or type(run_fn).__qualname__
    module = getattr(run_fn, "__module__", None) or type(run_fn).__module__
    return f"{module}.{name}"


def dict_differences(old: Any, new: Any, path: str = "") -> list[str]:
    """Human-readable differences between two JSON-like values, by dotted path."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[str] = []
        for k in sorted(set(old) | set(new), key=str):
            sub = f"{path}.{k}" if path else str(k)
            if k not in old:
                out.append(f"{sub}: absent in the folder, {new[k]!r} now")
            elif k not in new:
                out.append(f"{sub}: {old[k]!r} in the folder, absent now")
            else:
                out.extend(dict_differences(old[k], new[k], sub))
        return out
    if old != new:
        return [f"{path or '<value>'}: {old!r} in the folder, {new!r} now"]
    return []


@dataclass(frozen=True)
class IndexEntry:
    """One line of the index: a finished run.

    Attributes:
        run: run index.
        status: ``"ok"`` or ``"failed"``.
        success: the run's success flag (False when failed).
        row: path of the row JSON, relative to the folder.
        log: path of the NPZ log, relative to the folder, or None.
        duration_s: wall time in the worker [s].
        worker: ``host:pid``.
        error: error text when failed.
        finished_utc: ISO time the parent recorded the run.
    """

    run: int
    status: str
    success: bool
    row: str
    log: str | None
    duration_s: float
    worker: str
    error: str | None
    finished_utc: str

    def to_json(self) -> str:
        """One JSON line (without the newline)."""
        return json.dumps(_json_safe(self.__dict__), allow_nan=False, sort_keys=True)

    @classmethod
    def from_json(cls, line: str) -> IndexEntry:
        """Parse a line (``ValueError``/``KeyError``/``TypeError`` if it is not one)."""
        d = json.loads(line)
        return cls(
            run=int(d["run"]),
            status=str(d["status"]),
            success=bool(d["success"]),
            row=str(d["row"]),
            log=None if d.get("log") is None else str(d["log"]),
            duration_s=float(d.get("duration_s") or 0.0),
            worker=str(d.get("worker", "")),
            error=d.get("error"),
            finished_utc=str(d.get("finished_utc", "")),
        )


def _lock(path: Path) -> IO[str] | None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory lock
        return None
    fh = open(path, "a+", encoding="utf-8")  # noqa: SIM115 - held for the store's life
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "another process"
        fh.close()
        raise CampaignFolderError(
            f"{path.parent}: another campaign process ({holder}) is writing to this folder; "
            "wait for it to finish or use another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"pid {os.getpid()}\n")
    fh.flush()
    return fh


class CampaignStore:
    """The campaign folder: open with :meth:`open`, record runs, close (context manager).

    Durability: every file is renamed into place complete (atomic), so a killed process
    never leaves a half-written file under its final name. The index line is fsync'd; the
    run files are not by default (``fsync_run_files = False``: three fsyncs per run cost
    about 10 ms on ext4, more than a cheap run): after a *power cut* a run whose index line
    reached the disk but whose files did not is found unreadable on the next open and
    redone. Set ``fsync_run_files = True`` to fsync them too.
    """

    #: Also fsync each run's NPZ and row JSON before renaming them into place.
    fsync_run_files: bool = False

    def __init__(self, root: Path, manifest: dict[str, Any], lock: IO[str] | None) -> None:
        self.root = root
        self.manifest = manifest
        self._lock = lock
        self.entries: dict[int, IndexEntry] = {}
        self.repaired: list[str] = []
        self._index: IO[str] | None = None

    # ------------------------------------------------------------------ open / close
    @classmethod
    def open(
        cls,
        out_dir: str | os.PathLike[str],
        spec: CampaignSpec,
        run_fn: Any,
        info: Mapping[str, Any],
    ) -> CampaignStore:
        """Create the folder or resume it.

        ``info`` (back end, runs requested ...) is appended to the manifest's start history.
        Raises ``CampaignError`` if the folder holds another campaign (the message lists
        every difference of spec or run function), or is locked by a running campaign.
        """
        root = Path(out_dir)
        root.mkdir(parents=True, exist_ok=True)
        (root / RUNS_DIR).mkdir(exist_ok=True)
        lock = _lock(root / ".lock")
        try:
            identity = {"spec": spec.to_dict(), "run_function": describe_run_function(run_fn)}
            start = {"started_utc": _utc_now(), **_json_safe(dict(info))}
            mpath = root / MANIFEST_NAME
            if mpath.exists():
                try:
                    manifest = json.loads(mpath.read_text(encoding="utf-8"))
                except (OSError, ValueError) as exc:
                    raise CampaignFolderError(
                        f"{mpath}: unreadable campaign manifest ({exc}); use another --out"
                    ) from exc
                if manifest.get("format") != MANIFEST_FORMAT:
                    raise CampaignFolderError(
                        f"{mpath}: format {manifest.get('format')!r} is not {MANIFEST_FORMAT!r}"
                    )
                old = {"spec": manifest.get("spec"), "run_function": manifest.get("run_function")}
                diffs = dict_differences(old, identity)
                if diffs:
                    raise CampaignFolderError(
                        f"{root} holds a different campaign; refusing to resume into it. "
                        "Differences: " + "; ".join(diffs) + ". Use another --out, or restore "
                        "the original spec to resume."
                    )
                manifest.setdefault("history", []).append(start)
                manifest["versions"] = _versions()
            else:
                manifest = {
                    "format": MANIFEST_FORMAT,
                    **identity,
                    "fingerprint": spec.fingerprint(),
                    "created_utc": start["started_utc"],
                    "versions": _versions(),
                    "history": [start],
                }
            with atomic_open(mpath) as fh:
                json.dump(manifest, fh, indent=2, sort_keys=True, allow_nan=False)
                fh.write("\n")
            store = cls(root, manifest, lock)
            store._remove_stale_temporaries()
            store._load_index()
        except BaseException:
            if lock is not None:
                lock.close()
            raise
        return store

    def close(self) -> None:
        """Close the index and release the folder lock (idempotent)."""
        if self._index is not None:
            self._index.close()
            self._index = None
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ index
    def _remove_stale_temporaries(self) -> None:
        """Delete temporaries of atomic writes interrupted by a crash (``.name.xxxx``)."""
        for folder in (self.root, self.root / RUNS_DIR, self.root / "plots"):
            if not folder.is_dir():
                continue
            for f in folder.glob(".*"):
                if f.name != ".lock" and f.is_file():
                    with contextlib.suppress(OSError):
                        f.unlink()
                        self.repaired.append(f"stale temporary {f.name} removed")

    def _verify(self, e: IndexEntry) -> str | None:
        """None if the run's files read back, else what is wrong."""
        try:
            row = json.loads((self.root / e.row).read_text(encoding="utf-8"))
            if row.get("run") != e.run or row.get("status") != e.status:
                return f"{e.row} does not belong to run {e.run}"
            if e.log is not None:
                with zipfile.ZipFile(self.root / e.log) as zf:
                    bad = zf.testzip()
                if bad is not None:
                    return f"{e.log}: member {bad} is corrupt"
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            return f"run {e.run}: {exc}"
        return None

    def _load_index(self) -> None:
        path = self.root / INDEX_NAME
        raw = path.read_bytes() if path.exists() else b""
        kept: dict[int, IndexEntry] = {}
        dirty = False
        body, _, tail = raw.rpartition(b"\n")
        if tail:  # no newline after the last bytes: a torn append
            self.repaired.append(f"torn last index line ({len(tail)} bytes) ignored")
            dirty = True
        lines = body.split(b"\n") if body else []
        for k, line in enumerate(lines):
            try:
                e = IndexEntry.from_json(line.decode("utf-8"))
            except (ValueError, KeyError, TypeError, UnicodeDecodeError):
                self.repaired.append(f"unreadable index line {k + 1} ignored")
                dirty = True
                continue
            if e.run in kept:
                dirty = True
            kept[e.run] = e
        for run, e in list(kept.items()):
            problem = self._verify(e)
            if problem is not None:
                self.repaired.append(f"run {run} will be redone: {problem}")
                del kept[run]
                dirty = True
        self.entries = dict(sorted(kept.items()))
        if dirty:
            self._rewrite_index()
        self._index = open(path, "a", encoding="utf-8")  # noqa: SIM115 - append handle

    def _rewrite_index(self) -> None:
        with atomic_open(self.root / INDEX_NAME) as fh:
            for e in self.entries.values():
                fh.write(e.to_json() + "\n")

    def forget(self, runs: Iterable[int]) -> None:
        """Drop runs from the index (to redo them, e.g. failed runs); rewrites the index."""
        drop = [r for r in runs if r in self.entries]
        if not drop:
            return
        for r in drop:
            del self.entries[r]
        if self._index is not None:
            self._index.close()
        self._rewrite_index()
        self._index = open(self.root / INDEX_NAME, "a", encoding="utf-8")  # noqa: SIM115

    # ------------------------------------------------------------------ record
    @contextlib.contextmanager
    def _run_file(self, path: Path, mode: str) -> Iterator[IO[Any]]:
        """Atomic write of a run file; fsync'd only when ``fsync_run_files`` is set."""
        if self.fsync_run_files:
            with atomic_open(path, mode) as fh:
                yield fh
            return
        enc = None if "b" in mode else "utf-8"
        with atomic_path(path) as tmp, open(tmp, mode, encoding=enc) as fh:
            yield fh

    def record(self, outcome: RunOutcome) -> IndexEntry:
        """Persist one finished run: NPZ log, row JSON, then the fsync'd index line."""
        p = outcome.params
        stem = f"{RUNS_DIR}/run_{p.run:06d}"
        log = None
        res = outcome.result
        if outcome.status == "ok" and res is not None and res.arrays:
            log = f"{stem}.npz"
            with self._run_file(self.root / log, "wb") as fh:
                np.savez(fh, **res.arrays)
        success = bool(res.success) if (outcome.status == "ok" and res is not None) else False
        row = {
            "run": p.run,
            "point": p.point,
            "replicate": p.replicate,
            "stream": p.stream,
            "status": outcome.status,
            "success": success,
            "params": dict(p.values),
            "metrics": dict(res.metrics) if res is not None else {},
            "error": outcome.error,
            "traceback": outcome.traceback,
            "duration_s": outcome.duration_s,
            "worker": outcome.worker,
        }
        with self._run_file(self.root / f"{stem}.json", "w") as fh:
            json.dump(_json_safe(row), fh, indent=1, sort_keys=True, allow_nan=False)
        entry = IndexEntry(
            run=p.run,
            status=outcome.status,
            success=success,
            row=f"{stem}.json",
            log=log,
            duration_s=outcome.duration_s,
            worker=outcome.worker,
            error=outcome.error,
            finished_utc=_utc_now(),
        )
        if self._index is None:
            raise CampaignError("the campaign store is closed")
        self._index.write(entry.to_json() + "\n")
        self._index.flush()
        os.fsync(self._index.fileno())
        self.entries[p.run] = entry
        return entry

    def rows(self, runs: Iterable[int] | None = None) -> list[dict[str, Any]]:
        """Row dicts of the completed runs (all, or those in ``runs``), by run index."""
        wanted = (
            self.entries
            if runs is None
            else {r: self.entries[r] for r in runs if r in self.entries}
        )
        return read_rows(self.root, [e.row for _, e in sorted(wanted.items())])


def read_rows(
    root: str | os.PathLike[str], rel_paths: Iterable[str] | None = None
) -> list[dict[str, Any]]:
    """Read row JSON files (default: every ``runs/run_*.json`` listed in the index).

    JSON ``null`` metrics (stored NaN) are returned as ``float('nan')``.
    """
    base = Path(root)
    if rel_paths is None:
        rel_paths = []
        index = base / INDEX_NAME
        seen: dict[int, str] = {}
        if index.exists():
            for line in index.read_text(encoding="utf-8").splitlines():
                with contextlib.suppress(ValueError, KeyError, TypeError):
                    e = IndexEntry.from_json(line)
                    seen[e.run] = e.row
        rel_paths = [seen[r] for r in sorted(seen)]
    out = []
    for rel in rel_paths:
        row = json.loads((base / rel).read_text(encoding="utf-8"))
        row["metrics"] = {k: (math.nan if v is None else v) for k, v in row["metrics"].items()}
        out.append(row)
    return out
