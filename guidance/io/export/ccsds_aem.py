"""CCSDS Attitude Ephemeris Message (AEM) of the chaser's reference attitude (quaternions).

Writes ADM v2.0 (CCSDS 504.0-B-2); reads v2.0 and v1.0 (CCSDS 504.0-B-1).

**Quaternion convention (the only place the project's convention is converted).** Inside
the toolkit ``q = (w, x, y, z)`` is scalar first, Hamilton, and ``R(q)`` maps body to
inertial components (equations.md §0): the body axes are the inertial axes turned by the
angle ``phi`` about the unit axis ``e``, ``q = (cos(phi/2), e sin(phi/2))``. The AEM
quaternion with ``REF_FRAME_A = EME2000`` (inertial) and ``REF_FRAME_B = SC_BODY_1`` (the
chaser's body) is the rotation *from frame A to frame B*: the same rotation, with the
scalar ``QC`` placed last, ``(Q1, Q2, Q3, QC) = (x, y, z, w)``; its direction-cosine matrix
maps A (inertial) components to B (body) components, i.e. ``R(q)^T``. So

``ATTITUDE_TYPE = QUATERNION``, data lines ``epoch Q1 Q2 Q3 QC`` (ADM v2 has no
``QUATERNION_TYPE`` nor ``ATTITUDE_DIR``: the rotation is always A -> B, scalar last; in
v1.0 the same data would carry ``ATTITUDE_DIR = A2B`` and ``QUATERNION_TYPE = LAST``).

Metadata ``COMMENT`` lines restate this. Quaternions are written sign-continuous
(:attr:`Reference.q_wxyz`), numbers in shortest round-trip form (exact). Epochs are
``metadata.epoch_utc + t`` with 12 decimals; a reference without an epoch is refused
(``ModelParameterError``); a ``TARGET_LVLH`` reference is converted to inertial first.

:func:`read_aem` reads quaternion AEMs back strictly (either version, either direction and,
in v1.0, either scalar placement), returning quaternions in the project's convention; the
tests also parse every written file with the independent ``ccsds-ndm-py`` library.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction  # noqa: F401  (the inherited field KvnEphemeris._seconds names it)
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError
from guidance.io.export._kvn import (
    KvnEphemeris,
    comment_lines,
    ephemeris_fields,
    header_lines,
    kvn_line,
    kvn_value,
    parse_data,
    parse_kvn,
    read_message,
    single_segment,
    write_message,
)
from guidance.io.export._time import offset_utc
from guidance.io.export.ccsds_oem import OEM_FRAMES, require_epoch, source_comments
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import Reference, ReferenceFrame

__all__ = ["AEM_VERSION", "AEM_VERSIONS", "AemEphemeris", "read_aem", "write_aem"]

#: Version written.
AEM_VERSION = "2.0"
#: Versions read.
AEM_VERSIONS = ("2.0", "1.0")

_HEADER_KEYS = {
    "2.0": ("CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION"),
    "1.0": ("CREATION_DATE", "ORIGINATOR"),
}
_META_KEYS = {
    "2.0": (
        "OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "REF_FRAME_A", "REF_FRAME_B", "TIME_SYSTEM",
        "START_TIME", "USEABLE_START_TIME", "USEABLE_STOP_TIME", "STOP_TIME", "ATTITUDE_TYPE",
        "EULER_ROT_SEQ", "ANGVEL_FRAME", "INTERPOLATION_METHOD", "INTERPOLATION_DEGREE",
    ),
    "1.0": (
        "OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "REF_FRAME_A", "REF_FRAME_B",
        "ATTITUDE_DIR", "TIME_SYSTEM", "START_TIME", "USEABLE_START_TIME",
        "USEABLE_STOP_TIME", "STOP_TIME", "ATTITUDE_TYPE", "QUATERNION_TYPE", "EULER_ROT_SEQ",
        "RATE_FRAME", "INTERPOLATION_METHOD", "INTERPOLATION_DEGREE",
    ),
}
_REQUIRED_META = {
    "2.0": ("OBJECT_NAME", "OBJECT_ID", "REF_FRAME_A", "REF_FRAME_B", "TIME_SYSTEM",
            "START_TIME", "STOP_TIME", "ATTITUDE_TYPE"),
    "1.0": ("OBJECT_NAME", "OBJECT_ID", "REF_FRAME_A", "REF_FRAME_B", "ATTITUDE_DIR",
            "TIME_SYSTEM", "START_TIME", "STOP_TIME", "ATTITUDE_TYPE"),
}

#: Tolerance on ``| |Q| - 1 |`` when reading.
UNIT_QUATERNION_TOL = 1e-9


def _convention_comments(frame_a: str, frame_b: str) -> list[str]:
    return [
        f"Quaternion Q1 Q2 Q3 QC (scalar QC last): rotation from REF_FRAME_A = {frame_a} to",
        f"REF_FRAME_B = {frame_b}; the {frame_b} axes are the {frame_a} axes turned by phi",
        "about the unit axis e, (Q1, Q2, Q3, QC) = (e sin(phi/2), cos(phi/2)); the matrix",
        "of Q maps A components of a vector to its B components.",
    ]


def write_aem(
    path: str | os.PathLike[str],
    ref: Reference,
    *,
    ref_frame_a: str = "EME2000",
    ref_frame_b: str = "SC_BODY_1",
    object_id: str | None = None,
    originator: str = "ARPO-TOOLKIT",
    creation: str | None = None,
    message_id: str | None = None,
    comments: Sequence[str] = (),
) -> Path:
    """Write the chaser's attitude (body w.r.t. inertial) as a KVN AEM (module docstring).

    ``ref_frame_a`` is the inertial frame (one of ``EME2000``, ``GCRF``, ``ICRF``),
    ``ref_frame_b`` the body frame's name (SANA ``SC_BODY_1`` by default). ``object_id``
    defaults to the chaser's name, ``creation`` to now (UTC). Atomic; returns the path.
    """
    epoch = require_epoch(ref, "write_aem")
    if ref_frame_a not in OEM_FRAMES:
        raise ModelParameterError(
            f"write_aem: ref_frame_a = {ref_frame_a!r} must be an inertial frame, one of "
            f"{list(OEM_FRAMES)}"
        )
    frame_b = kvn_value(ref_frame_b, "ref_frame_b")
    if frame_b == ref_frame_a:
        raise ModelParameterError("write_aem: ref_frame_b must differ from ref_frame_a")
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    name = kvn_value(ref.metadata.chaser, "metadata.chaser (OBJECT_NAME)")
    oid = kvn_value(object_id if object_id is not None else name, "object_id")
    stamps = [offset_utc(epoch, t) for t in inertial.t]
    q = inertial.q_wxyz
    lines = header_lines(
        "CCSDS_AEM_VERS", AEM_VERSION, [*source_comments(ref), *comments],
        creation=creation, originator=originator, message_id=message_id,
    )
    lines += ["", "META_START"]
    lines += comment_lines(_convention_comments(ref_frame_a, frame_b))
    lines += [
        kvn_line("OBJECT_NAME", name),
        kvn_line("OBJECT_ID", oid),
        kvn_line("CENTER_NAME", "EARTH"),
        kvn_line("REF_FRAME_A", ref_frame_a),
        kvn_line("REF_FRAME_B", frame_b),
    ]
    lines += [
        kvn_line("TIME_SYSTEM", "UTC"),
        kvn_line("START_TIME", stamps[0]),
        kvn_line("STOP_TIME", stamps[-1]),
        kvn_line("ATTITUDE_TYPE", "QUATERNION"),
    ]
    lines += ["META_STOP", "", "DATA_START"]
    for stamp, qk in zip(stamps, q, strict=True):
        w, x, y, z = (repr(float(c)) for c in qk)
        lines.append(f"{stamp} {x} {y} {z} {w}")
    lines += ["DATA_STOP"]
    return write_message(path, lines)


@dataclass(frozen=True)
class AemEphemeris(KvnEphemeris):
    """The content of a single-segment quaternion AEM, in the project's convention (header,
    metadata with ``REF_FRAME_A``, ``REF_FRAME_B``, ``START_TIME`` ..., comments,
    ``CCSDS_AEM_VERS``, epochs: :class:`~guidance.io.export._kvn.KvnEphemeris`)."""

    q_wxyz: NDArray[np.float64]
    """``(N, 4)`` scalar-first Hamilton unit quaternions whose ``R(q)`` maps
    ``REF_FRAME_B`` components to ``REF_FRAME_A`` components (body -> inertial for
    ``A = EME2000``, ``B = SC_BODY_1``), whatever direction and scalar placement the file used."""
    q_file: NDArray[np.float64]
    """``(N, 4)`` the four numbers of each data line, as written."""


def read_aem(path: str | os.PathLike[str]) -> AemEphemeris:
    """Read a single-segment KVN AEM with ``ATTITUDE_TYPE = QUATERNION`` strictly.

    ``ExportFormatError`` on unknown or missing keywords (per version), another attitude
    type, non-unit quaternions (``| |Q| - 1 | > 1e-9``), non-increasing epochs or data
    outside ``START_TIME`` .. ``STOP_TIME``.
    """
    src, text = read_message(path)
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), "")
    version = first.partition("=")[2].strip()
    if version not in AEM_VERSIONS:
        version = "2.0"  # parse_kvn reports the bad version line
    msg = parse_kvn(
        text, source=str(src), version_key="CCSDS_AEM_VERS", versions=AEM_VERSIONS,
        header_keys=_HEADER_KEYS[version], required_header=("CREATION_DATE", "ORIGINATOR"),
        meta_keys=_META_KEYS[version], required_meta=_REQUIRED_META[version], data_block=True,
    )
    seg = single_segment(msg, str(src), "read_aem")
    meta = seg.metadata
    if meta["ATTITUDE_TYPE"] != "QUATERNION":
        raise ExportFormatError(
            f"{src}: ATTITUDE_TYPE = {meta['ATTITUDE_TYPE']}; read_aem reads QUATERNION only"
        )
    scalar_first = False
    inverse = False
    if version == "1.0":
        qtype = meta.get("QUATERNION_TYPE")
        if qtype not in ("FIRST", "LAST"):
            raise ExportFormatError(
                f"{src}: QUATERNION_TYPE = {qtype!r}; must be FIRST or LAST for quaternions"
            )
        scalar_first = qtype == "FIRST"
        if meta["ATTITUDE_DIR"] not in ("A2B", "B2A"):
            raise ExportFormatError(
                f"{src}: ATTITUDE_DIR = {meta['ATTITUDE_DIR']!r}; must be A2B or B2A"
            )
        inverse = meta["ATTITUDE_DIR"] == "B2A"
    epochs, secs, values = parse_data(seg, 4, str(src))
    norms = np.linalg.norm(values, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_QUATERNION_TOL)
    if bad.size:
        k = int(bad[0])
        raise ExportFormatError(
            f"{src}:{seg.data[k][0]}: quaternion norm {norms[k]:.12g}; unit quaternions are "
            f"required (tolerance {UNIT_QUATERNION_TOL:g})"
        )
    q = values[:, [0, 1, 2, 3]] if scalar_first else values[:, [3, 0, 1, 2]]
    if inverse:
        q = q * np.array([1.0, -1.0, -1.0, -1.0])
    return AemEphemeris(**ephemeris_fields(msg, seg, epochs, secs), q_wxyz=q, q_file=values)
