"""Output folders have one kind, and what a manifest claims is checked against the files.

Every command that writes a folder writes one *kind* of output (:data:`FOLDER_KINDS`):
``arpo solve`` a reference (``solve``), ``arpo nmpc`` / ``arpo track`` a closed-loop run log
(``closed_loop_run``), ``arpo campaign`` a campaign store (``campaign``), ``arpo simulate``
a free-motion trajectory (``simulate``). :func:`prepare_output_folder` creates the folder,
checks that it can be written (a probe file, removed at once) and refuses a folder that
already holds the output of another kind: a mixed folder (a new ``manifest.json`` beside an
old run's ``steps.csv``) would otherwise be read back as one consistent result.

Writers record each data file's size and SHA-256 (FIPS 180-4) in their manifest at write
time (:func:`file_records`); readers call :func:`check_file_records` before trusting the
files, so a truncated, replaced or missing file is reported as such, never drawn or
converted as if it were the run the manifest describes.

Every problem raises :class:`OutputFolderError` (a ``ValueError``) naming the folder, what
was found and the fix.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dynamics.errors import ArpoError
from guidance.io.export.manifest import read_manifest

__all__ = [
    "FOLDER_KINDS",
    "check_reference_against_manifest",
    "OutputFolderError",
    "check_file_records",
    "file_record",
    "file_records",
    "folder_kind",
    "manifest_number",
    "prepare_output_folder",
    "read_checked_manifest",
    "read_solve_manifest",
]

#: Kind of output folder -> the command that writes it (for messages).
FOLDER_KINDS: dict[str, str] = {
    "solve": "arpo solve (an optimal reference)",
    "closed_loop_run": "arpo nmpc / arpo track (a closed-loop run)",
    "campaign": "arpo campaign (a Monte-Carlo campaign)",
    "simulate": "arpo simulate (a free-motion trajectory)",
}

#: Files whose presence marks a folder's kind when its manifest does not say it.
_MARKERS: tuple[tuple[str, str], ...] = (
    ("steps.csv", "closed_loop_run"),
    ("index.jsonl", "campaign"),
    ("reference.npz", "solve"),
    ("trajectory.npz", "simulate"),
)

_CHUNK = 1 << 20
_RERUN_SOLVE = "run arpo solve again into an empty folder"


class OutputFolderError(ArpoError, ValueError):
    """An output folder cannot be used, or its files do not match its manifest."""


def _manifest_kind(path: Path) -> str | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(doc, dict):
        return None
    if str(doc.get("format", "")).startswith("arpo-campaign/"):
        return "campaign"
    kind = doc.get("kind")
    if isinstance(kind, str) and kind in FOLDER_KINDS:
        return kind
    if "scenario_table" in doc and "solver_stats" in doc:  # a solve manifest before "kind"
        return "solve"
    return None


def folder_kind(directory: str | os.PathLike[str]) -> str | None:
    """The kind of output ``directory`` holds (a key of :data:`FOLDER_KINDS`), or ``None``.

    The manifest's ``kind`` (or format tag) decides; without a readable one, the marker
    files (``steps.csv``, ``index.jsonl``, ``reference.npz``, ``trajectory.npz``) do.
    """
    d = Path(directory)
    if not d.is_dir():
        return None
    kind = _manifest_kind(d / "manifest.json")
    if kind is not None:
        return kind
    for name, marked in _MARKERS:
        if (d / name).is_file():
            return marked
    return None


def prepare_output_folder(
    directory: str | os.PathLike[str], kind: str, option: str = "--out"
) -> Path:
    """Create ``directory`` for output of ``kind`` and check that it can be written.

    An existing folder of the same kind is reused (its writer replaces its files); an empty
    or unrelated folder is used as is.

    Raises:
        OutputFolderError: ``directory`` is a file or lies under one, holds the output of
            another kind, or cannot be created or written (permissions, read-only file
            system); the message names ``option`` and the path.
    """
    if kind not in FOLDER_KINDS:
        raise OutputFolderError(
            f"prepare_output_folder: kind {kind!r} is not one of {', '.join(FOLDER_KINDS)}"
        )
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise OutputFolderError(
            f"{option} {d}: is a file, not a folder; give a folder path (it is created)"
        )
    found = folder_kind(d)
    if found is not None and found != kind:
        raise OutputFolderError(
            f"{option} {d}: holds the output of {FOLDER_KINDS[found]}, not of "
            f"{FOLDER_KINDS[kind]}; give another folder, or delete this one first"
        )
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".arpo-write-probe-", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputFolderError(
            f"{option} {d}: cannot create or write the folder ({exc.strerror or exc}); give "
            "a writable folder path"
        ) from exc
    return d


def file_record(path: str | os.PathLike[str]) -> dict[str, Any]:
    """``{"bytes": size, "sha256": hex digest}`` of the file at ``path`` (SHA-256, FIPS
    180-4)."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
            size += len(chunk)
    return {"bytes": size, "sha256": h.hexdigest()}


def file_records(directory: str | os.PathLike[str], names: Iterable[str]) -> dict[str, Any]:
    """:func:`file_record` of each of ``names`` that exists in ``directory``, by name."""
    d = Path(directory)
    return {n: file_record(d / n) for n in names if (d / n).is_file()}


def check_file_records(
    directory: str | os.PathLike[str],
    manifest: Mapping[str, Any],
    names: Iterable[str] | None = None,
    rerun: str = "run the command again into an empty folder",
) -> None:
    """Check the files of ``directory`` against the manifest's ``checksums`` record.

    ``names`` limits the check to those files (default: every recorded file). A manifest
    without a ``checksums`` record (written by an older version) passes.

    Raises:
        OutputFolderError: a recorded file is missing, has another size or another SHA-256
            (truncated, replaced or edited after the manifest was written); ``rerun`` is the
            fix given in the message.
    """
    d = Path(directory)
    rec = manifest.get("checksums")
    if rec is None:
        return
    if not isinstance(rec, Mapping):
        raise OutputFolderError(f"{d / 'manifest.json'}: 'checksums' is not a table; {rerun}")
    wanted = list(rec) if names is None else [n for n in names if n in rec]
    for name in wanted:
        want = rec[name]
        path = d / name
        if not path.is_file():
            raise OutputFolderError(
                f"{d}: incomplete folder: {name} is missing but the manifest records it; "
                f"{rerun}"
            )
        try:
            got = file_record(path)
        except OSError as exc:
            raise OutputFolderError(
                f"{path}: cannot be read ({exc.strerror or exc}); {rerun}"
            ) from exc
        if not isinstance(want, Mapping) or got != {"bytes": want.get("bytes"),
                                                    "sha256": want.get("sha256")}:
            size = want.get("bytes") if isinstance(want, Mapping) else None
            raise OutputFolderError(
                f"{d}: inconsistent folder: {name} has {got['bytes']} bytes and another "
                f"SHA-256 than the manifest records ({size} bytes): it was truncated or "
                f"changed after the run; {rerun}"
            )



def read_checked_manifest(
    directory: str | os.PathLike[str],
    kind: str,
    data_names: Iterable[str],
    rerun: str,
) -> dict[str, Any]:
    """The manifest of an output folder of ``kind``, after checking the folder against it.

    Checks, in order: the folder exists; it holds output of ``kind`` (:func:`folder_kind`);
    it has a readable ``manifest.json``; the files ``data_names`` match the sizes and
    SHA-256 the manifest records (:func:`check_file_records`).

    Raises:
        OutputFolderError: any check fails (one line naming the folder and ``rerun``, the
            fix).
        ExportFormatError: ``manifest.json`` is not an arpo manifest.
    """
    d = Path(directory)
    if not d.is_dir():
        raise OutputFolderError(f"{d}: no such folder; give a folder written by "
                                f"{FOLDER_KINDS[kind]}")  # fmt: skip
    found = folder_kind(d)
    if found is None:
        raise OutputFolderError(f"{d}: not a folder written by {FOLDER_KINDS[kind]} (no "
                                "manifest.json or data files of that kind)")  # fmt: skip
    if found != kind:
        raise OutputFolderError(
            f"{d}: holds the output of {FOLDER_KINDS[found]}, not of {FOLDER_KINDS[kind]}"
        )
    man = d / "manifest.json"
    if not man.is_file():
        raise OutputFolderError(f"{d}: incomplete folder: no manifest.json; {rerun}")
    manifest = read_manifest(man)
    check_file_records(d, manifest, data_names, rerun)
    return manifest


def read_solve_manifest(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of an ``arpo solve`` folder whose solve succeeded, after checking the
    reference files against the sizes and SHA-256 it records.

    Raises:
        OutputFolderError: missing folder, another kind of folder, a failed solve (its
            recorded failure is quoted), a missing or changed reference file.
    """
    d = Path(directory)
    names = ("reference.npz", "target_attitude.npz")
    manifest = read_checked_manifest(d, "solve", names, _RERUN_SOLVE)
    if manifest.get("success") is False:
        why = " ".join(str(manifest.get("failure") or "no reason recorded").split())
        raise OutputFolderError(f"{d}: the solve recorded in its manifest failed ({why}), so "
                                "there is no reference; fix the scenario and solve again")
    if not (d / "reference.npz").is_file():
        raise OutputFolderError(f"{d}: incomplete folder: {'reference.npz'} is "
                                f"missing; {_RERUN_SOLVE}")  # fmt: skip
    return manifest


def check_reference_against_manifest(
    directory: str | os.PathLike[str], manifest: Mapping[str, Any], ref: Any
) -> None:
    """The knot count and time span of ``ref`` equal those the solve manifest records.

    ``ref`` is a :class:`~guidance.reference.Reference` (its ``t`` [s] and length).

    Raises:
        OutputFolderError: they differ (the reference was replaced after the solve).
    """
    rec = manifest.get("reference")
    if not isinstance(rec, Mapping):
        return
    knots, span = rec.get("knots"), rec.get("t_span_s")
    t0, t1 = float(ref.t[0]), float(ref.t[-1])
    bad = isinstance(knots, int) and knots != len(ref)
    if isinstance(span, list) and len(span) == 2:
        s0, s1 = (manifest_number(v) for v in span)
        bad = bad or s0 is None or s1 is None or abs(t0 - s0) > 1e-9 * max(1.0, abs(s0)) \
            or abs(t1 - s1) > 1e-9 * max(1.0, abs(s1))
    if bad:
        raise OutputFolderError(
            f"{directory}: inconsistent folder: {'reference.npz'} has {len(ref)} "
            f"knots over [{t0:g}, {t1:g}] s but the manifest records {knots} knots over "
            f"{span} s; {_RERUN_SOLVE}"
        )


def manifest_number(value: Any) -> float | None:
    """A finite manifest number, else ``None`` (``"NaN"`` strings included)."""
    if value is None or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None
