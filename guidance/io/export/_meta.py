"""The non-array part of a :class:`~guidance.reference.Reference` as a JSON-able dict.

Shared by the NPZ and CSV formats, so both carry the same frame, target orbit and
metadata. Floats are stored by ``json`` with ``repr`` (shortest round-trip form), so a
read-back is exact.
"""

from __future__ import annotations

from typing import Any

from dynamics.errors import ArpoError
from dynamics.orbits import OrbitElements
from guidance.io.export.errors import ExportFormatError
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit

_ORBIT_KEYS = ("a_m", "e", "i_rad", "raan_rad", "argp_rad", "nu_rad", "t_elements_s", "mu_m3_s2")


def orbit_fields(orbit: TargetOrbit | None) -> dict[str, float] | None:
    """The target orbit as SI, unit-suffixed keys (``a_m``, ``e``, ``i_rad`` ...
    ``t_elements_s``, ``mu_m3_s2``), or ``None``."""
    if orbit is None:
        return None
    el = orbit.elements
    values = (el.a, el.e, el.i, el.raan, el.argp, el.nu, orbit.t_elements_s, orbit.mu)
    return dict(zip(_ORBIT_KEYS, values, strict=True))


def reference_header(ref: Reference, fmt: str) -> dict[str, Any]:
    """Format tag, frame, metadata, target orbit (SI, unit-suffixed keys) and tolerance."""
    orbit = orbit_fields(ref.target_orbit)
    md = ref.metadata
    return {
        "format": fmt,
        "frame": ref.frame.value,
        "epoch_utc": md.epoch_utc,
        "scenario": md.scenario,
        "chaser": md.chaser,
        "target": md.target,
        "target_orbit": orbit,
        "rotation_tol": ref.rotation_tol,
    }


def header_fields(header: dict[str, Any], fmt: str, source: str) -> dict[str, Any]:
    """Inverse of :func:`reference_header`: keyword arguments ``frame``, ``target_orbit``,
    ``metadata`` and ``rotation_tol`` of :class:`Reference`. ``ExportFormatError`` if wrong."""
    if header.get("format") != fmt:
        raise ExportFormatError(
            f"{source}: format tag {header.get('format')!r}, expected {fmt!r} "
            "(not written by guidance.io.export, or by an incompatible version)"
        )
    frames = {f.value: f for f in ReferenceFrame}
    if header.get("frame") not in frames:
        raise ExportFormatError(
            f"{source}: frame {header.get('frame')!r} is not one of {sorted(frames)}"
        )
    try:
        orbit = header.get("target_orbit")
        target_orbit = None
        if orbit is not None:
            missing = [k for k in _ORBIT_KEYS if k not in orbit]
            if missing:
                raise ExportFormatError(f"{source}: target_orbit lacks {missing}")
            el = OrbitElements(*(float(orbit[k]) for k in _ORBIT_KEYS[:6]))
            target_orbit = TargetOrbit(el, float(orbit["t_elements_s"]), float(orbit["mu_m3_s2"]))
        metadata = ReferenceMetadata(
            scenario=header.get("scenario", ""),
            epoch_utc=header.get("epoch_utc"),
            chaser=header.get("chaser", "chaser"),
            target=header.get("target", "target"),
        )
        tol = float(header.get("rotation_tol", 1e-6))
    except ExportFormatError:
        raise
    except (ArpoError, TypeError, ValueError) as exc:
        raise ExportFormatError(f"{source}: invalid header: {exc}") from exc
    return {
        "frame": frames[header["frame"]],
        "target_orbit": target_orbit,
        "metadata": metadata,
        "rotation_tol": tol,
    }
