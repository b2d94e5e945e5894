"""Keyword = value notation (KVN) of CCSDS navigation data messages: writer and strict reader.

Common to the OEM (CCSDS 502.0-B-3 §5) and AEM (CCSDS 504.0-B-2 §4) writers and readers:
a version line ``CCSDS_xxx_VERS = v``, header keywords, then segments of
``META_START`` ... ``META_STOP`` and data lines (in AEM between ``DATA_START`` and
``DATA_STOP``). ``COMMENT`` lines may open the header, the metadata and the data sections.
The reader is strict: unknown, duplicated or missing keywords, comments elsewhere,
misplaced block markers and malformed lines all raise ``ExportFormatError`` with the line.
"""

from __future__ import annotations

import datetime
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError
from guidance.io.atomic import atomic_open
from guidance.io.export._time import parse_utc
from guidance.io.export.errors import ExportFormatError

_KV_RE = re.compile(r"^([A-Z][A-Z0-9_]*)\s*=\s*(.*?)\s*(\[[^\]]*\])?\s*$")


def kvn_value(value: str, name: str) -> str:
    """Check a free-text value for a KVN line (one line, printable ASCII, not empty)."""
    text = str(value).strip()
    if not text or not text.isascii() or not text.isprintable():
        raise ModelParameterError(
            f"{name} = {value!r}: CCSDS KVN values must be non-empty printable ASCII on one line"
        )
    return text


def kvn_line(key: str, value: str) -> str:
    """``KEY = value`` with the keyword padded to a column (as in the standards' examples)."""
    return f"{key:<20} = {value}"


def comment_lines(comments: Iterable[str]) -> list[str]:
    """``COMMENT text`` lines (each comment must be one line of printable ASCII)."""
    out = []
    for c in comments:
        text = str(c)
        if "\n" in text or not text.isascii() or not text.isprintable():
            raise ModelParameterError(
                f"CCSDS comment {c!r} must be one line of printable ASCII"
            )
        out.append(f"COMMENT {text}".rstrip())
    return out


def header_lines(
    version_key: str,
    version: str,
    comments: Iterable[str],
    *,
    creation: str | None,
    originator: str,
    message_id: str | None,
) -> list[str]:
    """The header of a KVN message (OEM CCSDS 502.0-B-3 §5.2.2, AEM CCSDS 504.0-B-2 §4.2.2).

    ``KEY_VERS = version`` (``version_key`` is ``CCSDS_OEM_VERS`` or ``CCSDS_AEM_VERS``),
    the ``COMMENT`` lines, ``CREATION_DATE`` (``creation``, UTC; now if ``None``),
    ``ORIGINATOR`` and, if given, ``MESSAGE_ID``. Values are checked by :func:`kvn_value`.
    """
    lines = [kvn_line(version_key, version)]
    lines += comment_lines(comments)
    lines += [kvn_line("CREATION_DATE", creation_date(creation)),
              kvn_line("ORIGINATOR", kvn_value(originator, "originator"))]  # fmt: skip
    if message_id is not None:
        lines.append(kvn_line("MESSAGE_ID", kvn_value(message_id, "message_id")))
    return lines


@dataclass
class KvnSegment:
    """One ``META_START``/``META_STOP`` block and the data lines that follow it."""

    metadata: dict[str, str] = field(default_factory=dict)
    metadata_comments: list[str] = field(default_factory=list)
    data_comments: list[str] = field(default_factory=list)
    data: list[tuple[int, list[str]]] = field(default_factory=list)
    """``(line number, whitespace-separated fields)`` of each data line."""


@dataclass
class KvnMessage:
    """A parsed KVN message."""

    version: str
    header: dict[str, str]
    header_comments: list[str]
    segments: list[KvnSegment]


def parse_kvn(
    text: str,
    *,
    source: str,
    version_key: str,
    versions: Sequence[str],
    header_keys: Sequence[str],
    required_header: Sequence[str],
    meta_keys: Sequence[str],
    required_meta: Sequence[str],
    data_block: bool,
) -> KvnMessage:
    """Parse ``text`` strictly (module docstring). ``data_block``: data inside DATA_START/STOP."""
    lines = [(i, raw.strip()) for i, raw in enumerate(text.splitlines(), start=1)]
    lines = [(i, s) for i, s in lines if s]
    pos = 0

    def err(lineno: int, msg: str) -> ExportFormatError:
        return ExportFormatError(f"{source}:{lineno}: {msg}")

    def keyval(lineno: int, line: str) -> tuple[str, str]:
        m = _KV_RE.match(line)
        if m is None:
            raise err(lineno, f"expected 'KEYWORD = value', got {line!r}")
        return m.group(1), m.group(2)

    if not lines:
        raise ExportFormatError(f"{source}: empty file")
    lineno, line = lines[0]
    key, value = keyval(lineno, line)
    if key != version_key:
        raise err(lineno, f"the first line must be '{version_key} = ...', got {line!r}")
    if value not in versions:
        raise err(lineno, f"{version_key} = {value!r}; this reader supports {list(versions)}")
    version = value
    pos = 1
    header: dict[str, str] = {}
    header_comments: list[str] = []
    while pos < len(lines) and lines[pos][1] != "META_START":
        lineno, line = lines[pos]
        if line.startswith("COMMENT"):
            if header:
                raise err(lineno, "COMMENT lines must precede the header keywords")
            header_comments.append(line[7:].strip())
        else:
            key, value = keyval(lineno, line)
            if key not in header_keys:
                raise err(lineno, f"keyword {key} is not allowed in the header")
            if key in header:
                raise err(lineno, f"keyword {key} appears twice")
            header[key] = value
        pos += 1
    missing = [k for k in required_header if k not in header]
    if missing:
        raise ExportFormatError(f"{source}: header lacks the required keyword(s) {missing}")

    segments: list[KvnSegment] = []
    while pos < len(lines):
        lineno, line = lines[pos]
        if line != "META_START":
            raise err(lineno, f"expected META_START, got {line!r}")
        seg = KvnSegment()
        pos += 1
        while True:
            if pos >= len(lines):
                raise ExportFormatError(f"{source}: metadata block opened at line {lineno} "
                                        "has no META_STOP")
            ln, line = lines[pos]
            pos += 1
            if line == "META_STOP":
                break
            if line.startswith("COMMENT"):
                if seg.metadata:
                    raise err(ln, "COMMENT lines must precede the metadata keywords")
                seg.metadata_comments.append(line[7:].strip())
                continue
            key, value = keyval(ln, line)
            if key not in meta_keys:
                raise err(ln, f"keyword {key} is not allowed in the metadata")
            if key in seg.metadata:
                raise err(ln, f"keyword {key} appears twice")
            seg.metadata[key] = value
        missing = [k for k in required_meta if k not in seg.metadata]
        if missing:
            raise ExportFormatError(
                f"{source}: metadata block at line {lineno} lacks the required keyword(s) "
                f"{missing}"
            )
        if data_block:
            if pos >= len(lines) or lines[pos][1] != "DATA_START":
                at = lines[pos][0] if pos < len(lines) else "end of file"
                raise ExportFormatError(f"{source}:{at}: expected DATA_START after META_STOP")
            pos += 1
        closed = not data_block
        while pos < len(lines):
            ln, line = lines[pos]
            if data_block and line == "DATA_STOP":
                pos += 1
                closed = True
                break
            if line == "META_START" and not data_block:
                break
            if line.startswith("COMMENT"):
                if seg.data:
                    raise err(ln, "COMMENT lines must precede the data lines")
                seg.data_comments.append(line[7:].strip())
            elif "=" in line or line.endswith("_START") or line.endswith("_STOP"):
                raise err(ln, f"unexpected {line!r} in the data section (only data lines; "
                              "covariance and other blocks are not supported)")
            else:
                seg.data.append((ln, line.split()))
            pos += 1
        if not closed:
            raise ExportFormatError(f"{source}: data section has no DATA_STOP")
        if not seg.data:
            raise ExportFormatError(f"{source}: segment at line {lineno} has no data lines")
        segments.append(seg)
    if not segments:
        raise ExportFormatError(f"{source}: no META_START segment")
    return KvnMessage(version, header, header_comments, segments)


# ---------------------------------------------------------------------------------------
# Helpers shared by the OEM and AEM writers and readers.
# ---------------------------------------------------------------------------------------


def creation_date(value: str | None) -> str:
    """``CREATION_DATE``: ``value`` checked, or the current UTC time to milliseconds."""
    if value is None:
        now = datetime.datetime.now(datetime.timezone.utc)
        return now.strftime("%Y-%m-%dT%H:%M:%S.") + f"{now.microsecond // 1000:03d}"
    try:
        parse_utc(value, "creation_date")
    except ExportFormatError as exc:
        raise ModelParameterError(str(exc)) from exc
    return value.rstrip("Z")


def parse_data(
    seg: KvnSegment, ncols: int, source: str
) -> tuple[list[str], list[Fraction], NDArray[np.float64]]:
    """Epochs, their exact UTC seconds and the ``(N, ncols)`` numbers of a segment's data.

    Checks the field count, the time format, strictly increasing epochs, finite numbers and
    that the epochs lie within ``START_TIME`` .. ``STOP_TIME``.
    """
    epochs: list[str] = []
    secs: list[Fraction] = []
    rows: list[list[float]] = []
    for ln, fields in seg.data:
        if len(fields) != 1 + ncols:
            raise ExportFormatError(
                f"{source}:{ln}: {len(fields)} fields, expected an epoch and {ncols} numbers"
            )
        s = parse_utc(fields[0], f"{source}:{ln}: epoch")
        if secs and s <= secs[-1]:
            raise ExportFormatError(
                f"{source}:{ln}: epoch {fields[0]} does not follow {epochs[-1]}; data lines "
                "must be in strictly increasing time order"
            )
        try:
            row = [float(x) for x in fields[1:]]
        except ValueError as exc:
            raise ExportFormatError(f"{source}:{ln}: non-numeric field: {exc}") from exc
        if not all(math.isfinite(x) for x in row):
            raise ExportFormatError(f"{source}:{ln}: NaN or infinite value")
        epochs.append(fields[0])
        secs.append(s)
        rows.append(row)
    meta = seg.metadata
    start = parse_utc(meta["START_TIME"], f"{source}: START_TIME")
    stop = parse_utc(meta["STOP_TIME"], f"{source}: STOP_TIME")
    if not start <= secs[0] or not secs[-1] <= stop:
        raise ExportFormatError(
            f"{source}: data from {epochs[0]} to {epochs[-1]} lies outside START_TIME = "
            f"{meta['START_TIME']} .. STOP_TIME = {meta['STOP_TIME']}"
        )
    return epochs, secs, np.array(rows, dtype=float).reshape(-1, ncols)


def seconds_since(secs: Sequence[Fraction], epoch_utc: str) -> NDArray[np.float64]:
    """Seconds [s] of exact UTC times ``secs`` after ``epoch_utc``."""
    e = parse_utc(epoch_utc, "epoch_utc")
    return np.array([float(s - e) for s in secs], dtype=float)


def write_message(path: str | os.PathLike[str], lines: Sequence[str]) -> Path:
    """Write the lines of a KVN message atomically as ASCII, one per line; returns the path."""
    with atomic_open(path, "w", encoding="ascii") as fh:
        fh.write("\n".join(lines) + "\n")
    return Path(path)


def read_message(path: str | os.PathLike[str]) -> tuple[Path, str]:
    """``(path, text)`` of a KVN file (``ExportFormatError`` unless readable ASCII)."""
    src = Path(path)
    try:
        return src, src.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExportFormatError(f"{src}: cannot be read as ASCII text: {exc}") from exc


def single_segment(msg: KvnMessage, source: str, reader: str) -> KvnSegment:
    """The one segment of ``msg`` (``ExportFormatError`` naming ``reader`` otherwise)."""
    if len(msg.segments) != 1:
        raise ExportFormatError(
            f"{source}: {len(msg.segments)} segments; {reader} reads single-segment messages"
        )
    return msg.segments[0]


@dataclass(frozen=True)
class KvnEphemeris:
    """What a single-segment ephemeris message (OEM, AEM) read back holds besides its data."""

    header: dict[str, str]
    """Header keywords (``CREATION_DATE``, ``ORIGINATOR`` ...), without the version."""
    metadata: dict[str, str]
    """Metadata keywords of the segment (``OBJECT_NAME``, ``START_TIME`` ...)."""
    comments: tuple[str, ...]
    """Header, metadata and data comments, in order."""
    version: str
    """The version line's value (``CCSDS_OEM_VERS``, ``CCSDS_AEM_VERS``)."""
    epochs: tuple[str, ...]
    """Time tag of each data line, as written."""
    _seconds: tuple[Fraction, ...]

    def seconds_since(self, epoch_utc: str) -> NDArray[np.float64]:
        """Time of each line [s] after ``epoch_utc`` (ISO-8601 UTC), exact to 1e-12 s."""
        return seconds_since(self._seconds, epoch_utc)


def ephemeris_fields(
    msg: KvnMessage, seg: KvnSegment, epochs: Sequence[str], secs: Sequence[Fraction]
) -> dict[str, Any]:
    """The :class:`KvnEphemeris` fields of a parsed message, as keyword arguments."""
    return {
        "header": dict(msg.header),
        "metadata": dict(seg.metadata),
        "comments": tuple(msg.header_comments + seg.metadata_comments + seg.data_comments),
        "version": msg.version,
        "epochs": tuple(epochs),
        "_seconds": tuple(secs),
    }
