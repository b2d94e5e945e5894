"""JSON run manifest: what produced a set of output files, with which versions and results.

:func:`write_manifest` is generic: callers pass a mapping with whatever describes their run
(conventionally ``scenario``, ``solver_stats``, ``costs``, ``files``); the manifest adds

* ``format``: ``"arpo-manifest/1"``;
* ``created_utc``: the UTC time of writing (ISO-8601, ``Z``);
* ``versions``: ``arpo`` (``dynamics.__version__``, the toolkit's one version, the same
  from a source tree and from the installed wheel), ``casadi``, ``numpy``, ``scipy``, ``python``
  and ``platform`` (:func:`package_versions`).

Values are converted to JSON by :func:`to_jsonable`: mappings, sequences, numpy arrays and
scalars, enums (their value), dataclasses (their fields), paths and datetimes. JSON has no
NaN or infinity: non-finite floats are written as the strings ``"NaN"``, ``"Infinity"``,
``"-Infinity"`` (the file stays standard JSON; :func:`read_manifest` leaves them strings).
"""

from __future__ import annotations

import dataclasses
import datetime
import enum
import json
import math
import os
import platform
import sys
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from dynamics import __version__
from dynamics.errors import ModelParameterError
from guidance.io.atomic import atomic_open
from guidance.io.export.errors import ExportFormatError

__all__ = [
    "MANIFEST_FORMAT",
    "package_versions",
    "read_manifest",
    "to_jsonable",
    "write_manifest",
]

#: Format tag of a manifest.
MANIFEST_FORMAT = "arpo-manifest/1"

_RESERVED = ("format", "created_utc", "versions")


def package_versions() -> dict[str, str | None]:
    """Versions of the toolkit and its numerical stack."""
    import casadi
    import scipy

    return {
        "arpo": __version__,
        "casadi": str(getattr(casadi, "__version__", None) or casadi.CasadiMeta.version()),
        "numpy": str(np.__version__),
        "scipy": str(scipy.__version__),
        "python": platform.python_version(),
        "platform": f"{sys.platform}-{platform.machine()}",
    }


def to_jsonable(obj: Any, where: str = "manifest") -> Any:
    """``obj`` as plain JSON types (module docstring); ``ModelParameterError`` if impossible."""
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, enum.Enum):
        return to_jsonable(obj.value, where)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        x = float(obj)
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "Infinity" if x > 0 else "-Infinity"
        return x
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return [to_jsonable(x, f"{where}[{i}]") for i, x in enumerate(obj.tolist())]
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v, f"{where}.{k}") for k, v in obj.items()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_jsonable(getattr(obj, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(obj)
            if f.repr
        }
    if isinstance(obj, list | tuple | set | frozenset):
        items = sorted(obj, key=str) if isinstance(obj, set | frozenset) else obj
        return [to_jsonable(x, f"{where}[{i}]") for i, x in enumerate(items)]
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, datetime.datetime | datetime.date):
        return obj.isoformat()
    raise ModelParameterError(
        f"{where}: a {type(obj).__name__} cannot be written to JSON; convert it to numbers, "
        "strings, lists or dicts first"
    )


def write_manifest(
    path: str | os.PathLike[str], content: Mapping[str, Any], *, versions: bool = True
) -> dict[str, Any]:
    """Write ``content`` plus format, creation time and versions as JSON to ``path``.

    Atomic (temporary file + rename). ``content`` keys must not be ``format``,
    ``created_utc`` or ``versions`` (``ModelParameterError``). ``versions=False`` leaves the
    versions out (for reproducible test files). Returns the dict written.
    """
    if not isinstance(content, Mapping):
        raise ModelParameterError(
            f"write_manifest: content must be a mapping, got {type(content).__name__}"
        )
    clash = [k for k in _RESERVED if k in content]
    if clash:
        raise ModelParameterError(
            f"write_manifest: keys {clash} are reserved (the manifest fills them in); "
            "rename them"
        )
    now = datetime.datetime.now(datetime.timezone.utc).replace(tzinfo=None)
    doc: dict[str, Any] = {
        "format": MANIFEST_FORMAT,
        "created_utc": now.isoformat(timespec="seconds") + "Z",
    }
    if versions:
        doc["versions"] = package_versions()
    doc.update(to_jsonable(dict(content), "content"))
    text = json.dumps(doc, indent=2, sort_keys=False, allow_nan=False)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    return doc


def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a manifest written by :func:`write_manifest` (``ExportFormatError`` otherwise)."""
    src = Path(path)
    try:
        doc = json.loads(src.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ExportFormatError(f"{src}: cannot be read as JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        tag = doc.get("format") if isinstance(doc, dict) else None
        raise ExportFormatError(
            f"{src}: not an arpo manifest (format tag {tag!r}, expected {MANIFEST_FORMAT!r})"
        )
    return doc
