"""CCSDS OEM (502.0-B-3): every file we write is parsed and validated by ccsds-ndm-py.

The values the library reads are compared with the reference converted to inertial
(positions to 1e-6 m, times to 1e-9 s), and the physics of the conversion is checked
against Kepler propagation of the target orbit (dynamics.orbits), not against our writer.
"""

from __future__ import annotations

import datetime
import math
from decimal import Decimal
from pathlib import Path

import ccsds_ndm
import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.orbits import OrbitElements, elements_to_cartesian, kepler_propagate
from dynamics.so3 import exp_so3
from guidance.io.export import ExportFormatError, read_oem, write_oem
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit

MU = 3.986004418e14
EPOCH = "2025-03-01T12:00:00.25Z"
ELEMENTS = OrbitElements(6_878_137.0, 0.01, math.radians(51.6), 0.3, 0.2, 1.0)


def _lvlh_reference(at_rest: bool = False) -> Reference:
    """Closed-form consistent LVLH reference (R0 exp(t Om0), b0 + v0 t); at_rest: the body
    sits at the LVLH origin, aligned with LVLH (it *is* the target's centre of mass)."""
    t = np.linspace(0.0, 600.0, 61) + 0.1
    n = len(t)
    Om0 = np.zeros(3) if at_rest else np.array([0.01, -0.02, 0.05])
    v0 = np.zeros(3) if at_rest else np.array([0.05, -0.1, 0.02])
    b0 = np.zeros(3) if at_rest else np.array([-50.0, 20.0, 5.0])
    R0 = np.eye(3) if at_rest else exp_so3(np.array([0.4, 0.1, -0.7]))
    R = np.array([R0 @ exp_so3(tk * Om0) for tk in t])
    nu = np.einsum("kji,j->ki", R, v0)
    return Reference.from_arrays(
        t, b0 + np.outer(t, v0), np.tile(Om0, (n, 1)), nu, R=R, Om_dot=np.zeros((n, 3)),
        nu_dot=-np.cross(Om0, nu), frame=ReferenceFrame.TARGET_LVLH,
        target_orbit=TargetOrbit(ELEMENTS, t_elements_s=-20.0, mu=MU),
        metadata=ReferenceMetadata("oem-test", EPOCH, "CHASER-1", "TARGET-1"),
    )


def _utc_seconds(stamp: str, epoch: str = EPOCH) -> float:
    """Seconds from ``epoch`` to a CCSDS time tag, with datetime + Decimal (independent)."""

    def split(s: str) -> tuple[datetime.datetime, Decimal]:
        s = s.rstrip("Z")
        return datetime.datetime.fromisoformat(s[:19]), Decimal("0" + s[19:]) if s[19:] else 0

    (d1, f1), (d0, f0) = split(stamp), split(epoch)
    return float(Decimal((d1 - d0).total_seconds()) + Decimal(f1) - Decimal(f0))


def test_oem_parsed_by_ccsds_library_matches_reference(tmp_path: Path) -> None:
    """ccsds-ndm-py parses and strictly validates the OEM; its metadata say EARTH / EME2000
    / UTC; its states equal the inertial reference (1e-6 m, 1e-9 m/s) at the right times."""
    ref = _lvlh_reference()
    path = write_oem(tmp_path / "chaser.oem", ref, message_id="RUN-7")
    assert [p.name for p in tmp_path.iterdir()] == ["chaser.oem"]
    msg = ccsds_ndm.from_file(str(path))
    assert isinstance(msg, ccsds_ndm.Oem)
    assert msg.validate(strict=True) is None
    assert msg.version == "3.0" and msg.header.originator == "ARPO-TOOLKIT"
    assert msg.header.message_id == "RUN-7"
    (seg,) = msg.segments
    meta = seg.metadata
    assert (meta.object_name, meta.object_id, meta.center_name) == ("CHASER-1", "CHASER-1",
                                                                     "EARTH")
    assert (meta.ref_frame, meta.time_system) == ("EME2000", "UTC")
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    states = np.asarray(seg.data.state_vector_numpy) * 1000.0
    np.testing.assert_allclose(states[:, :3], inertial.b, rtol=0, atol=1e-6)
    np.testing.assert_allclose(states[:, 3:], inertial.velocity, rtol=0, atol=1e-9)
    times = np.array([_utc_seconds(s) for s in seg.data.state_vector_epochs])
    np.testing.assert_allclose(times, ref.t, rtol=0, atol=1e-9)
    assert _utc_seconds(meta.start_time) == pytest.approx(ref.t[0], abs=1e-9)
    assert _utc_seconds(meta.stop_time) == pytest.approx(ref.t[-1], abs=1e-9)


def test_oem_of_target_centre_is_the_kepler_orbit(tmp_path: Path) -> None:
    """A body at rest at the LVLH origin is the target: the OEM states (read by the library)
    are the Kepler-propagated target orbit (dynamics.orbits), to 1e-6 m and 1e-9 m/s."""
    ref = _lvlh_reference(at_rest=True)
    msg = ccsds_ndm.from_file(str(write_oem(tmp_path / "target.oem", ref, ref_frame="GCRF")))
    assert msg.segments[0].metadata.ref_frame == "GCRF"
    states = np.asarray(msg.segments[0].data.state_vector_numpy) * 1000.0
    for k, tk in enumerate(ref.t):
        r, v = elements_to_cartesian(kepler_propagate(ELEMENTS, tk + 20.0, MU), MU)
        np.testing.assert_allclose(states[k, :3], r, rtol=0, atol=1e-6)
        np.testing.assert_allclose(states[k, 3:], v, rtol=0, atol=1e-9)


def test_read_oem_agrees_with_library(tmp_path: Path) -> None:
    """Our strict reader returns the library's numbers and times (SI units)."""
    ref = _lvlh_reference()
    path = write_oem(tmp_path / "c.oem", ref, comments=["extra note"])
    eph = read_oem(path)
    lib = ccsds_ndm.from_file(str(path)).segments[0].data
    np.testing.assert_array_equal(eph.position_m, np.asarray(lib.state_vector_numpy)[:, :3]
                                  * 1000.0)
    assert eph.epochs == tuple(lib.state_vector_epochs)
    np.testing.assert_allclose(eph.seconds_since(EPOCH), ref.t, rtol=0, atol=1e-12)
    assert eph.metadata["REF_FRAME"] == "EME2000" and "extra note" in eph.comments
    assert eph.version == "3.0"


def test_oem_needs_epoch_and_inertial_frame(tmp_path: Path) -> None:
    """No epoch -> ModelParameterError naming it; a non-inertial REF_FRAME is refused; an
    inertial reference needs no target orbit."""
    ref = _lvlh_reference()
    no_epoch = ref.replace(metadata=ReferenceMetadata("x", None, "CHASER-1"))
    with pytest.raises(ModelParameterError, match="no epoch"):
        write_oem(tmp_path / "a.oem", no_epoch)
    with pytest.raises(ModelParameterError, match="Earth-centred inertial"):
        write_oem(tmp_path / "a.oem", ref, ref_frame="ITRF")
    assert not list(tmp_path.iterdir())
    inertial = ref.to_frame(ReferenceFrame.INERTIAL).replace(target_orbit=None)
    assert ccsds_ndm.from_file(str(write_oem(tmp_path / "i.oem", inertial))).validate() is None


def test_strict_reader_rejects_what_the_standard_forbids(tmp_path: Path) -> None:
    """Missing OBJECT_ID (also refused by the library), unknown keywords, a wrong version,
    data outside STOP_TIME and non-increasing epochs are ExportFormatError."""
    text = write_oem(tmp_path / "c.oem", _lvlh_reference()).read_text()
    lines = text.splitlines()
    data0 = next(i for i, ln in enumerate(lines) if ln.startswith("2025-"))
    stop = next(ln for ln in lines if ln.startswith("STOP_TIME"))
    cases = {
        "OBJECT_ID": text.replace(next(ln for ln in lines if ln.startswith("OBJECT_ID")), ""),
        "not allowed": text.replace("META_STOP", "FAVOURITE_COLOUR = BLUE\nMETA_STOP"),
        "supports": text.replace("CCSDS_OEM_VERS       = 3.0", "CCSDS_OEM_VERS = 9.0"),
        "outside START_TIME": text.replace(stop, "STOP_TIME = 2025-03-01T12:05:00"),
        "strictly increasing": "\n".join(
            lines[:data0] + [lines[data0 + 1], lines[data0]] + lines[data0 + 2:]),
    }
    for message, body in cases.items():
        bad = tmp_path / "bad.oem"
        bad.write_text(body)
        with pytest.raises(ExportFormatError, match=message):
            read_oem(bad)
    bad.write_text(cases["OBJECT_ID"])
    with pytest.raises(ccsds_ndm.NdmError, match="OBJECT_ID"):
        ccsds_ndm.from_file(str(bad))
