"""NPZ export of a :class:`~guidance.reference.Reference`: every array, lossless.

The archive holds the arrays ``t`` ``(N,)`` [s], ``R`` ``(N, 3, 3)`` (body -> frame),
``b`` [m], ``Om`` [rad/s], ``nu`` [m/s], ``Om_dot`` [rad/s^2], ``nu_dot`` [m/s^2],
``force`` [N], ``moment`` [N m] (each ``(N, 3)``, body frame except ``b``; the field
docstrings of :class:`~guidance.reference.Reference`), and ``header``: a 0-d unicode array
holding a JSON object with the format tag ``arpo-reference-npz/1``, the frame, the
metadata (scenario, epoch_utc, chaser, target), the target orbit (SI, unit-suffixed keys)
and the rotation tolerance. Read with ``numpy.load(path, allow_pickle=False)`` anywhere;
:func:`read_npz` rebuilds an equal ``Reference``.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from dynamics.errors import ArpoError
from guidance.io.atomic import atomic_open
from guidance.io.export._meta import header_fields, reference_header
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import ARRAY_FIELDS, Reference

__all__ = ["NPZ_FORMAT", "read_npz", "write_npz"]

#: Format tag stored in the header.
NPZ_FORMAT = "arpo-reference-npz/1"


def write_npz(path: str | os.PathLike[str], ref: Reference) -> Path:
    """Write ``ref`` to ``path`` (atomically; any suffix is kept as given). Returns the path."""
    dest = Path(path)
    header = json.dumps(reference_header(ref, NPZ_FORMAT), allow_nan=False)
    arrays = {name: np.asarray(getattr(ref, name)) for name in ARRAY_FIELDS}
    with atomic_open(dest, "wb") as fh:
        np.savez(fh, header=np.array(header), **arrays)  # type: ignore[arg-type]
    return dest


def read_npz(path: str | os.PathLike[str]) -> Reference:
    """Read a file written by :func:`write_npz` (``ExportFormatError`` if it is not one)."""
    src = Path(path)
    try:
        with np.load(src, allow_pickle=False) as data:
            missing = [k for k in ("header", *ARRAY_FIELDS) if k not in data.files]
            if missing:
                raise ExportFormatError(f"{src}: not an arpo reference NPZ; missing {missing}")
            header = json.loads(str(data["header"][()]))
            arrays = {name: data[name] for name in ARRAY_FIELDS}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        if isinstance(exc, ExportFormatError):
            raise
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else (
            "damaged, or not a zip archive of arrays")
        raise ExportFormatError(
            f"{src}: not a readable arpo reference NPZ ({why}); write it again with arpo "
            "solve or arpo export --to npz"
        ) from exc
    fields = header_fields(header, NPZ_FORMAT, str(src))
    try:
        return Reference(**arrays, **fields)
    except ArpoError as exc:
        raise ExportFormatError(f"{src}: invalid reference data: {exc}") from exc
