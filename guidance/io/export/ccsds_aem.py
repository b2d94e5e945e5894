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

from dynamics.batched import mat_t_vec, quat_to_rot
from dynamics.errors import ModelParameterError, StateError
from dynamics.euler import b_321, check_euler_margin, euler321_rates, rot_to_euler321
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
from guidance.io.export.ccsds_oem import (
    OEM_FRAMES,
    export_samples,
    require_epoch,
    source_comments,
)
from guidance.io.export.density import ExportGrid, ExportTolerance
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import Reference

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
        "of Q maps A components of a vector to its B components. The three numbers after",
        f"QC are the angular velocity of {frame_b} w.r.t. {frame_a} in {frame_b} components",
        "[deg/s]. Interpolate between two consecutive lines with a cubic Hermite through",
        "both attitudes and rates (INTERPOLATION_DEGREE + 1 = 2 lines).",
    ]


def _metadata_lines(version: str, frame_a: str, frame_b: str) -> list[str]:
    """The attitude-type, direction, rate-frame and interpolation keywords (after the times).

    ADM v2 (504.0-B-2 §4.2.3, Table 4-3): ``ATTITUDE_TYPE = QUATERNION/ANGVEL`` with
    ``ANGVEL_FRAME`` naming the frame of the rate components; the direction is always
    A -> B and the scalar last. ADM v1 (504.0-B-1 §4.2.3): ``ATTITUDE_TYPE = QUATERNION/RATE``
    with ``QUATERNION_TYPE = LAST``, ``ATTITUDE_DIR = A2B`` (placed before ``TIME_SYSTEM``
    by the caller) and ``RATE_FRAME = REF_FRAME_B``. Both state a two-point Hermite
    interpolation (``INTERPOLATION_DEGREE + 1`` = 2 data lines, values and rates).
    """
    if version == "2.0":
        lines = [kvn_line("ATTITUDE_TYPE", "QUATERNION/ANGVEL"),
                 kvn_line("ANGVEL_FRAME", frame_b)]  # fmt: skip
    else:
        lines = [kvn_line("ATTITUDE_TYPE", "QUATERNION/RATE"),
                 kvn_line("QUATERNION_TYPE", "LAST"),
                 kvn_line("EULER_ROT_SEQ", "321"),
                 kvn_line("RATE_FRAME", "REF_FRAME_B")]  # fmt: skip
    return lines + [kvn_line("INTERPOLATION_METHOD", "HERMITE"),
                    kvn_line("INTERPOLATION_DEGREE", "1")]  # fmt: skip


def _euler_rates(ref: Reference) -> NDArray[np.float64]:
    """ADM v1 ``QUATERNION/RATE`` rates [rad/s]: the rates of the ``EULER_ROT_SEQ = 321``
    angles of the A -> B rotation, in sequence order (z, y, x).

    The A -> B frame rotation by ``psi`` about z, then ``theta`` about y, then ``phi`` about
    x has the matrix ``(Rz(psi) Ry(theta) Rx(phi))^T = R^T``: the project's 3-2-1 angles of
    ``R`` (:mod:`dynamics.euler`), whose rates are ``Binv(Theta) Om`` (lecture eq. 18).
    Within 1 deg of gimbal lock the rates are refused (``ModelParameterError``).
    """
    out = np.empty((len(ref), 3))
    for k, (Rk, Om) in enumerate(zip(ref.R, ref.Om, strict=True)):
        theta = np.asarray(rot_to_euler321(Rk), dtype=float).reshape(3)
        try:
            check_euler_margin(theta, name=f"3-2-1 angles at t = {ref.t[k]:.6g} s")
        except StateError as exc:
            raise ModelParameterError(
                f"write_aem(version='1.0'): {exc}; ADM v1 QUATERNION/RATE carries Euler-angle "
                "rates, which are singular there: write version '2.0' (angular velocity)"
            ) from exc
        out[k] = np.asarray(euler321_rates(theta, Om), dtype=float).reshape(3)[::-1]
    return out


def write_aem(
    path: str | os.PathLike[str],
    ref: Reference,
    *,
    ref_frame_a: str = "EME2000",
    ref_frame_b: str = "SC_BODY_1",
    version: str = AEM_VERSION,
    tolerance: ExportTolerance | None = None,
    grid: ExportGrid | None = None,
    object_id: str | None = None,
    originator: str = "ARPO-TOOLKIT",
    creation: str | None = None,
    message_id: str | None = None,
    comments: Sequence[str] = (),
) -> Path:
    """Write the chaser's attitude (body w.r.t. inertial) and body rates as a KVN AEM.

    ``ref_frame_a`` is the inertial frame (one of ``EME2000``, ``GCRF``, ``ICRF``),
    ``ref_frame_b`` the body frame's name (SANA ``SC_BODY_1`` by default). ``version`` is
    ``"2.0"`` (ADM v2, ``QUATERNION/ANGVEL``) or ``"1.0"`` (ADM v1, ``QUATERNION/RATE``,
    for older readers; no ``MESSAGE_ID``). Rates are the body angular velocity w.r.t.
    ``ref_frame_a`` in ``ref_frame_b`` components, in deg/s (the standard's unit).

    ``tolerance``: resample the reference (:func:`~guidance.io.export.density.export_grid`)
    so that the stated two-point Hermite interpolation reproduces the project's interpolant
    within it; the tolerance and the estimated errors are written as ``COMMENT`` lines.
    ``grid``: an :func:`~guidance.io.export.density.export_grid` of ``ref`` computed once
    for several files. With neither the knots are written as they are (no tolerance
    stated). ``object_id`` defaults to the chaser's name,
    ``creation`` to now (UTC). Atomic; returns the path.
    """
    epoch = require_epoch(ref, "write_aem")
    if version not in AEM_VERSIONS:
        raise ModelParameterError(
            f"write_aem: version = {version!r}; one of {list(AEM_VERSIONS)} is written "
            "(2.0 by default, 1.0 for readers of ADM v1)"
        )
    if version == "1.0" and message_id is not None:
        raise ModelParameterError(
            "write_aem: ADM v1 (version '1.0') has no MESSAGE_ID; drop message_id or write 2.0"
        )
    if ref_frame_a not in OEM_FRAMES:
        raise ModelParameterError(
            f"write_aem: ref_frame_a = {ref_frame_a!r} must be an inertial frame, one of "
            f"{list(OEM_FRAMES)}"
        )
    frame_b = kvn_value(ref_frame_b, "ref_frame_b")
    if frame_b == ref_frame_a:
        raise ModelParameterError("write_aem: ref_frame_b must differ from ref_frame_a")
    inertial, extra = export_samples(ref, tolerance, grid, "attitude and rates", "write_aem")
    name = kvn_value(ref.metadata.chaser, "metadata.chaser (OBJECT_NAME)")
    oid = kvn_value(object_id if object_id is not None else name, "object_id")
    stamps = [offset_utc(epoch, t) for t in inertial.t]
    q = inertial.q_wxyz
    rate_deg_s = np.degrees(inertial.Om if version == "2.0" else _euler_rates(inertial))
    lines = header_lines(
        "CCSDS_AEM_VERS", version, [*source_comments(ref), *extra, *comments],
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
    if version == "1.0":
        lines.append(kvn_line("ATTITUDE_DIR", "A2B"))
    lines += [
        kvn_line("TIME_SYSTEM", "UTC"),
        kvn_line("START_TIME", stamps[0]),
        kvn_line("STOP_TIME", stamps[-1]),
    ]
    lines += _metadata_lines(version, ref_frame_a, frame_b)
    lines += ["META_STOP", "", "DATA_START"]
    for stamp, qk, wk in zip(stamps, q, rate_deg_s, strict=True):
        w, x, y, z = (repr(float(c)) for c in qk)
        rates = " ".join(repr(float(c)) for c in wk)
        lines.append(f"{stamp} {x} {y} {z} {w} {rates}")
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
    """``(N, 4)`` the four quaternion numbers of each data line, as written."""
    rate_rad_s: NDArray[np.float64] | None = None
    """``(N, 3)`` angular velocity of ``REF_FRAME_B`` w.r.t. ``REF_FRAME_A`` [rad/s] in
    ``REF_FRAME_B`` components (converted from the file's deg/s and rate frame), or
    ``None`` for ``ATTITUDE_TYPE = QUATERNION``."""


#: Attitude types read, per version: the number of rate columns after the quaternion.
_TYPES = {"2.0": {"QUATERNION": 0, "QUATERNION/ANGVEL": 3},
          "1.0": {"QUATERNION": 0, "QUATERNION/RATE": 3}}  # fmt: skip


def _rates_from_file(meta: dict[str, str], version: str, q: NDArray[np.float64],
                     values: NDArray[np.float64], src: Path) -> NDArray[np.float64]:
    """Body rates [rad/s] (B w.r.t. A, B components) from a data block's rate columns.

    v2.0 ``QUATERNION/ANGVEL``: angular velocity [deg/s] in ``ANGVEL_FRAME`` (A or B).
    v1.0 ``QUATERNION/RATE``: rates [deg/s] of the ``EULER_ROT_SEQ`` angles, in sequence
    order (only ``321`` is read), turned into the body rate ``Om = B(Theta) Theta'``.
    """
    R = quat_to_rot(q)
    rates = np.radians(values)
    if version == "2.0":
        frame = meta.get("ANGVEL_FRAME")
        if frame == meta["REF_FRAME_B"]:
            return rates
        if frame == meta["REF_FRAME_A"]:
            return mat_t_vec(R, rates)
        raise ExportFormatError(
            f"{src}: ANGVEL_FRAME = {frame!r}; the rate frame must be REF_FRAME_A = "
            f"{meta['REF_FRAME_A']} or REF_FRAME_B = {meta['REF_FRAME_B']}"
        )
    seq = meta.get("EULER_ROT_SEQ")
    if seq != "321":
        raise ExportFormatError(
            f"{src}: QUATERNION/RATE with EULER_ROT_SEQ = {seq!r}; read_aem reads the rates "
            "of the 321 sequence only"
        )
    out = np.empty_like(rates)
    for k in range(len(rates)):
        theta = np.asarray(rot_to_euler321(R[k]), dtype=float).reshape(3)
        out[k] = np.asarray(b_321(theta), dtype=float) @ rates[k, ::-1]
    return out


def read_aem(path: str | os.PathLike[str]) -> AemEphemeris:
    """Read a single-segment KVN AEM of quaternions (with or without rates) strictly.

    ``ATTITUDE_TYPE`` ``QUATERNION``, ``QUATERNION/ANGVEL`` (v2.0) or ``QUATERNION/RATE``
    (v1.0). ``ExportFormatError`` on unknown or missing keywords (per version), another
    attitude type, a rate frame that is neither frame, non-unit quaternions
    (``| |Q| - 1 | > 1e-9``), non-increasing epochs or data outside
    ``START_TIME`` .. ``STOP_TIME``.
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
    n_rates = _TYPES[version].get(meta["ATTITUDE_TYPE"])
    if n_rates is None:
        raise ExportFormatError(
            f"{src}: ATTITUDE_TYPE = {meta['ATTITUDE_TYPE']}; read_aem reads "
            f"{' or '.join(_TYPES[version])} in AEM {version}"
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
    epochs, secs, values = parse_data(seg, 4 + n_rates, str(src))
    qv = values[:, :4]
    norms = np.linalg.norm(qv, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_QUATERNION_TOL)
    if bad.size:
        k = int(bad[0])
        raise ExportFormatError(
            f"{src}:{seg.data[k][0]}: quaternion norm {norms[k]:.12g}; unit quaternions are "
            f"required (tolerance {UNIT_QUATERNION_TOL:g})"
        )
    q = qv[:, [0, 1, 2, 3]] if scalar_first else qv[:, [3, 0, 1, 2]]
    if inverse:
        q = q * np.array([1.0, -1.0, -1.0, -1.0])
    rate = _rates_from_file(meta, version, q, values[:, 4:7], src) if n_rates else None
    return AemEphemeris(**ephemeris_fields(msg, seg, epochs, secs), q_wxyz=q, q_file=qv,
                        rate_rad_s=rate)  # fmt: skip
