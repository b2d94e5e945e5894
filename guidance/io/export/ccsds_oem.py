"""CCSDS Orbit Ephemeris Message (OEM, CCSDS 502.0-B-3, ODM v3.0) of the chaser's reference.

:func:`write_oem` writes one KVN segment with the chaser's Earth-centred inertial position
and velocity at every knot of a :class:`~guidance.reference.Reference`:

* header ``CCSDS_OEM_VERS = 3.0``, ``CREATION_DATE``, ``ORIGINATOR`` (and ``MESSAGE_ID`` if
  given); ``COMMENT`` lines name the scenario and the source frame;
* metadata ``OBJECT_NAME`` (the chaser), ``OBJECT_ID``, ``CENTER_NAME = EARTH``,
  ``REF_FRAME`` (``EME2000`` default, or ``GCRF`` / ``ICRF``: the toolkit's inertial frame is
  whatever frame the orbit elements were given in; name it here), ``TIME_SYSTEM = UTC``,
  ``START_TIME``/``STOP_TIME`` (first/last knot), ``INTERPOLATION = HERMITE``,
  ``INTERPOLATION_DEGREE = 1``: a consumer interpolates over ``degree + 1 = 2`` data
  lines (CCSDS 502.0-B-3 §5.2.3; Orekit reads it so), with their positions and
  velocities the cubic Hermite polynomial, which is :meth:`Reference.sample`'s position
  interpolant (metadata ``COMMENT`` lines say so). Degree 3 would be read as a
  polynomial over 4 lines, which differs from the reference between them. No
  accelerations are written: with them a consumer (Orekit) switches to the quintic
  Hermite through positions, velocities and accelerations, while the project's cubic has
  a second derivative that jumps at every knot, so they would not help it reproduce the
  reference (the two-point cubic already does, to rounding, on the written grid);
* header ``COMMENT`` lines with the GM and the target's Keplerian elements (with a target
  orbit) and, with ``tolerance``, the export tolerance the sampling meets
  (:mod:`guidance.io.export.density`);
* data lines ``epoch X Y Z X_DOT Y_DOT Z_DOT`` in km and km/s (the standard's units),
  epochs ``metadata.epoch_utc + t`` with 12 decimals of a second, numbers in shortest
  round-trip form (no loss beyond the m -> km scaling, ~1e-9 m).

A ``TARGET_LVLH`` reference is first converted to inertial (:meth:`Reference.to_frame`,
Kepler propagation of its target orbit). A reference without ``metadata.epoch_utc`` is
refused (``ModelParameterError``): CCSDS time tags are absolute.

:func:`read_oem` reads such a file back strictly (single segment, no covariance); the tests
also parse every written file with the independent ``ccsds-ndm-py`` library.
"""

from __future__ import annotations

import math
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
from guidance.io.export.density import ExportGrid, ExportTolerance, export_grid
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import Reference, ReferenceFrame

__all__ = ["OEM_VERSION", "OEM_FRAMES", "OemEphemeris", "read_oem", "write_oem"]

#: Version written.
OEM_VERSION = "3.0"
#: Inertial REF_FRAME values accepted for an Earth-centred reference.
OEM_FRAMES = ("EME2000", "GCRF", "ICRF")

_HEADER_KEYS = ("CREATION_DATE", "ORIGINATOR", "MESSAGE_ID", "CLASSIFICATION")
_META_KEYS = (
    "OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "REF_FRAME", "REF_FRAME_EPOCH", "TIME_SYSTEM",
    "START_TIME", "USEABLE_START_TIME", "USEABLE_STOP_TIME", "STOP_TIME", "INTERPOLATION",
    "INTERPOLATION_DEGREE",
)
_REQUIRED_META = (
    "OBJECT_NAME", "OBJECT_ID", "CENTER_NAME", "REF_FRAME", "TIME_SYSTEM", "START_TIME",
    "STOP_TIME",
)


#: Metadata comments: what INTERPOLATION = HERMITE, INTERPOLATION_DEGREE = 1 means here.
INTERPOLATION_COMMENTS = (
    "Interpolate between two consecutive data lines (INTERPOLATION_DEGREE + 1 = 2) with",
    "the Hermite polynomial through both positions and both velocities (cubic in time;",
    "the velocity is its derivative). A polynomial over more lines does not reproduce",
    "the reference between them.",
)


def require_epoch(ref: Reference, what: str) -> str:
    """``ref.metadata.epoch_utc``, or ``ModelParameterError`` explaining why it is needed."""
    if ref.metadata.epoch_utc is None:
        raise ModelParameterError(
            f"{what}: the reference has no epoch (metadata.epoch_utc is None); CCSDS time "
            "tags are absolute UTC times: set ReferenceMetadata(epoch_utc='YYYY-MM-DDThh:mm:ssZ')"
        )
    return ref.metadata.epoch_utc


def source_comments(ref: Reference) -> list[str]:
    """Comment lines describing where the data come from, and the target orbit and GM.

    With a target orbit: its osculating Keplerian elements (two-body, the GM stated) at
    ``epoch_utc + t_elements_s``, which place the target's LVLH frame, and the GM the
    trajectory was computed with (a consumer must use the same GM to propagate it).
    """
    out = ["Generated by arpo-toolkit from a guidance.reference.Reference"]
    if ref.metadata.scenario:
        out.append(f"Scenario: {ref.metadata.scenario}")
    if ref.frame is ReferenceFrame.TARGET_LVLH:
        out.append(
            f"Converted from the LVLH frame of target {ref.metadata.target} "
            "(Keplerian target orbit)"
        )
    orbit = ref.target_orbit
    if orbit is not None:
        el = orbit.elements
        out += [
            f"GM = {orbit.mu!r} m**3/s**2 (central body EARTH): the trajectory and the target "
            "orbit were computed with it",
            f"Target {ref.metadata.target} osculating Keplerian elements (two-body, this GM), "
            f"inertial frame of this file, at START_TIME + {orbit.t_elements_s!r} s:",
            f"a = {el.a!r} m, e = {el.e!r}, i = {math.degrees(el.i)!r} deg,",
            f"RAAN = {math.degrees(el.raan)!r} deg, argp = {math.degrees(el.argp)!r} deg, "
            f"true anomaly = {math.degrees(el.nu)!r} deg",
        ]
    return out


def export_samples(
    ref: Reference, tolerance: ExportTolerance | None, grid: ExportGrid | None, what: str,
    writer: str,
) -> tuple[Reference, list[str]]:
    """The inertial samples a writer puts in its file and the comments that describe them.

    ``grid`` (from :func:`export_grid` on ``ref``) is used as it is; else ``tolerance``
    chooses one; with neither the knots are written as they are (no tolerance stated).
    """
    if grid is not None and tolerance is not None:
        raise ModelParameterError(
            f"{writer}: give tolerance or grid, not both (a grid already meets its tolerance)"
        )
    if grid is None and tolerance is not None:
        grid = export_grid(ref, tolerance)
    if grid is None:
        return ref.to_frame(ReferenceFrame.INERTIAL), []
    if grid.reference.t[0] != ref.t[0] or grid.reference.t[-1] != ref.t[-1]:
        raise ModelParameterError(
            f"{writer}: the grid spans {grid.reference.t_span} s, the reference "
            f"{ref.t_span} s; build it with export_grid(ref, tolerance)"
        )
    return grid.reference, density_comments(grid, what)


def density_comments(grid: ExportGrid, what: str) -> list[str]:
    """Comment lines stating the export tolerance and the sampling that meets it."""
    return [
        f"Sampled from the reference's own interpolant ({grid.subdivision} samples per knot",
        f"interval, {len(grid.reference)} lines) so that the stated two-point Hermite "
        f"interpolation of the {what}",
        f"reproduces it within the export tolerance: {grid.tolerance.comment()}",
        f"(estimated worst mid-sample errors {grid.position_m:.2g} m, "
        f"{grid.velocity_m_s:.2g} m/s, {grid.attitude_rad:.2g} rad)",
    ]


def write_oem(
    path: str | os.PathLike[str],
    ref: Reference,
    *,
    ref_frame: str = "EME2000",
    object_id: str | None = None,
    originator: str = "ARPO-TOOLKIT",
    creation: str | None = None,
    message_id: str | None = None,
    comments: Sequence[str] = (),
    tolerance: ExportTolerance | None = None,
    grid: ExportGrid | None = None,
) -> Path:
    """Write the chaser's inertial position and velocity as a KVN OEM (module docstring).

    ``tolerance``: resample the reference (:func:`~guidance.io.export.density.export_grid`)
    so that the stated two-point Hermite interpolation reproduces the project's interpolant
    within it; the tolerance and the estimated errors are written as ``COMMENT`` lines.
    ``grid``: an :func:`~guidance.io.export.density.export_grid` of ``ref`` computed once
    for several files. With neither the knots are written as they are (no tolerance
    stated). ``object_id`` defaults to the chaser's name;
    ``creation`` (``CREATION_DATE``, UTC) defaults to now. Atomic write; returns the path.
    """
    epoch = require_epoch(ref, "write_oem")
    if ref_frame not in OEM_FRAMES:
        raise ModelParameterError(
            f"write_oem: ref_frame = {ref_frame!r}; an Earth-centred inertial frame is "
            f"required, one of {list(OEM_FRAMES)}"
        )
    inertial, extra = export_samples(ref, tolerance, grid, "positions and velocities",
                                     "write_oem")  # fmt: skip
    name = kvn_value(ref.metadata.chaser, "metadata.chaser (OBJECT_NAME)")
    oid = kvn_value(object_id if object_id is not None else name, "object_id")
    stamps = [offset_utc(epoch, t) for t in inertial.t]
    pos_km = inertial.b / 1000.0
    vel_km_s = inertial.velocity / 1000.0
    lines = header_lines(
        "CCSDS_OEM_VERS", OEM_VERSION, [*source_comments(ref), *extra, *comments],
        creation=creation, originator=originator, message_id=message_id,
    )
    lines += [
        "",
        "META_START",
        *comment_lines(INTERPOLATION_COMMENTS),
        kvn_line("OBJECT_NAME", name),
        kvn_line("OBJECT_ID", oid),
        kvn_line("CENTER_NAME", "EARTH"),
        kvn_line("REF_FRAME", ref_frame),
        kvn_line("TIME_SYSTEM", "UTC"),
        kvn_line("START_TIME", stamps[0]),
        kvn_line("STOP_TIME", stamps[-1]),
        kvn_line("INTERPOLATION", "HERMITE"),
        kvn_line("INTERPOLATION_DEGREE", "1"),
        "META_STOP",
        "",
    ]
    for stamp, p, v in zip(stamps, pos_km, vel_km_s, strict=True):
        lines.append(" ".join([stamp, *(repr(float(x)) for x in (*p, *v))]))
    return write_message(path, lines)


@dataclass(frozen=True)
class OemEphemeris(KvnEphemeris):
    """The content of a single-segment OEM, in SI units (header, metadata with
    ``OBJECT_NAME``, ``REF_FRAME``, ``START_TIME`` ..., comments, ``CCSDS_OEM_VERS``, epochs:
    :class:`~guidance.io.export._kvn.KvnEphemeris`)."""

    position_m: NDArray[np.float64]
    """Position [m], ``(N, 3)``, in ``metadata['REF_FRAME']`` centred on ``CENTER_NAME``."""
    velocity_m_s: NDArray[np.float64]
    """Velocity [m/s], ``(N, 3)``."""


def read_oem(path: str | os.PathLike[str]) -> OemEphemeris:
    """Read a KVN OEM (versions 1.0-3.0, one segment, no covariance) strictly.

    ``ExportFormatError`` on any deviation: unknown or missing keywords, data outside
    ``START_TIME`` .. ``STOP_TIME``, non-increasing epochs, wrong field counts. Data lines
    with accelerations (9 numbers) are accepted and the accelerations ignored.
    """
    src, text = read_message(path)
    msg = parse_kvn(
        text, source=str(src), version_key="CCSDS_OEM_VERS", versions=("1.0", "2.0", "3.0"),
        header_keys=_HEADER_KEYS, required_header=("CREATION_DATE", "ORIGINATOR"),
        meta_keys=_META_KEYS, required_meta=_REQUIRED_META, data_block=False,
    )
    seg = single_segment(msg, str(src), "read_oem")
    ncols = len(seg.data[0][1]) - 1
    if ncols not in (6, 9):
        raise ExportFormatError(
            f"{src}:{seg.data[0][0]}: a state line has an epoch and 6 (or 9) numbers, "
            f"got {ncols}"
        )
    epochs, secs, values = parse_data(seg, ncols, str(src))
    return OemEphemeris(
        **ephemeris_fields(msg, seg, epochs, secs),
        position_m=values[:, 0:3] * 1000.0,
        velocity_m_s=values[:, 3:6] * 1000.0,
    )
