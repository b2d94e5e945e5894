"""CCSDS AEM (504.0-B-2): every file we write is parsed and validated by ccsds-ndm-py.

The quaternion convention is checked physically: the attitude matrix of the file's
scalar-last quaternion, built with the standard's passive formula (Shuster 1993, eq. 161;
CCSDS 504.0-B-2 annex), must map inertial components to body components, i.e. equal R^T.
"""

from __future__ import annotations

import math
from pathlib import Path

import ccsds_ndm
import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.orbits import OrbitElements
from dynamics.so3 import exp_so3
from guidance.io.export import ExportFormatError, read_aem, write_aem
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit

EPOCH = "2025-03-01T12:00:00Z"
ELEMENTS = OrbitElements(6_878_137.0, 0.01, math.radians(51.6), 0.3, 0.2, 1.0)


def _spinner(frame: ReferenceFrame = ReferenceFrame.TARGET_LVLH) -> Reference:
    """R = R0 exp(t Om0) (turning through several pi, so q changes sign branches), b fixed."""
    t = np.linspace(0.0, 300.0, 151)
    n = len(t)
    Om0 = np.array([0.01, -0.02, 0.05])
    R = np.array([exp_so3(np.array([0.4, 0.1, -0.7])) @ exp_so3(tk * Om0) for tk in t])
    z = np.zeros((n, 3))
    return Reference.from_arrays(
        t, np.tile([10.0, -40.0, 3.0], (n, 1)), np.tile(Om0, (n, 1)), z, R=R, Om_dot=z,
        nu_dot=z, frame=frame,
        target_orbit=TargetOrbit(ELEMENTS) if frame is ReferenceFrame.TARGET_LVLH else None,
        metadata=ReferenceMetadata("aem-test", EPOCH, "CHASER-1"),
    )


def _attitude_matrix_scalar_last(q: np.ndarray) -> np.ndarray:
    """Passive attitude matrix A(q) of q = (q1, q2, q3, q4), q4 scalar: components in frame A
    -> components in frame B (Shuster 1993 eq. 161)."""
    v, s = q[:3], q[3]
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (s * s - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) - 2.0 * s * vx


def test_aem_parsed_by_ccsds_library_with_physical_convention(tmp_path: Path) -> None:
    """ccsds-ndm-py parses and strictly validates the AEM (EME2000 -> SC_BODY_1,
    QUATERNION/ANGVEL in SC_BODY_1, HERMITE degree 1, UTC); its quaternions are unit, equal
    ours reordered scalar-last to 1e-12, their attitude matrix maps inertial to body
    components (= R_inertial^T) to 1e-12, and the rates are the body rate in deg/s: the
    spinner's constant Om0 plus the LVLH frame's rate (the mean motion about the orbit
    normal) seen in body axes."""
    ref = _spinner()
    path = write_aem(tmp_path / "chaser.aem", ref)
    assert [p.name for p in tmp_path.iterdir()] == ["chaser.aem"]
    msg = ccsds_ndm.from_file(str(path))
    assert isinstance(msg, ccsds_ndm.Aem)
    assert msg.validate(strict=True) is None
    assert msg.version == "2.0"
    (seg,) = msg.segments
    meta = seg.metadata
    assert (meta.ref_frame_a, meta.ref_frame_b) == ("EME2000", "SC_BODY_1")
    assert (meta.attitude_type, meta.time_system, meta.object_name) == (
        "QUATERNION/ANGVEL", "UTC", "CHASER-1")
    assert (meta.angvel_frame, meta.interpolation_method, meta.interpolation_degree) == (
        "SC_BODY_1", "HERMITE", 1)
    assert any("scalar QC last" in c for c in meta.comment)
    states = np.asarray(seg.data.attitude_states_numpy)
    assert states.shape == (len(ref), 7)
    q_file, rate_deg_s = states[:, :4], states[:, 4:]
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    n = ELEMENTS.a ** -1.5 * math.sqrt(TargetOrbit(ELEMENTS).mu)  # circular-ish mean motion
    w_body = np.einsum("kji,j->ki", ref.R, [0.0, 0.0, 1.0])  # orbit normal in body axes
    # e = 0.01: the LVLH rate |h|/r^2 differs from n by < 2.1 e n.
    np.testing.assert_allclose(np.radians(rate_deg_s), ref.Om + n * w_body, rtol=0,
                               atol=2.1 * ELEMENTS.e * n + 1e-12)
    np.testing.assert_allclose(np.radians(rate_deg_s), inertial.Om, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(q_file, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(q_file, inertial.q_wxyz[:, [1, 2, 3, 0]], rtol=0, atol=1e-12)
    for k in range(0, len(ref), 10):
        np.testing.assert_allclose(_attitude_matrix_scalar_last(q_file[k]), inertial.R[k].T,
                                   rtol=0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", q_file[1:], q_file[:-1]) > 0)  # sign-continuous
    assert len(seg.data.attitude_states_epochs) == len(ref)
    last = "2025-03-01T12:05:00.000000000000"
    assert seg.data.attitude_states_epochs[-1] == meta.stop_time == last


def test_known_attitude_yaw_90(tmp_path: Path) -> None:
    """Body turned +90 deg about inertial z (body x along inertial y): the AEM quaternion
    from EME2000 to the body is (0, 0, sin 45, cos 45) (axis z, angle +90 deg)."""
    t = np.array([0.0, 10.0])
    R = np.tile(exp_so3(np.array([0.0, 0.0, math.pi / 2])), (2, 1, 1))
    z = np.zeros((2, 3))
    ref = Reference.from_arrays(t, np.tile([7e6, 0, 0], (2, 1)), z, z, R=R,
                                metadata=ReferenceMetadata("", EPOCH, "YAW"))
    q_file = np.asarray(ccsds_ndm.from_file(str(write_aem(tmp_path / "y.aem", ref)))
                        .segments[0].data.attitude_states_numpy)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(q_file, [[0, 0, s, s, 0, 0, 0], [0, 0, s, s, 0, 0, 0]],
                               atol=1e-15)


def test_read_aem_round_trip_and_v1_conventions(tmp_path: Path) -> None:
    """read_aem returns our scalar-first body -> inertial quaternion for our v2 files and for
    v1.0 files in any direction (A2B/B2A) and scalar placement (FIRST/LAST)."""
    ref = _spinner()
    eph = read_aem(write_aem(tmp_path / "c.aem", ref))
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    np.testing.assert_allclose(eph.q_wxyz, inertial.q_wxyz, rtol=0, atol=1e-15)
    np.testing.assert_allclose(eph.seconds_since(EPOCH), ref.t, rtol=0, atol=1e-12)
    assert eph.metadata["REF_FRAME_B"] == "SC_BODY_1"
    s = math.sqrt(0.5)
    yaw90 = np.array([s, 0.0, 0.0, s])  # scalar first, body -> inertial
    lines = {
        ("A2B", "LAST"): f"0 0 {s!r} {s!r}",
        ("A2B", "FIRST"): f"{s!r} 0 0 {s!r}",
        ("B2A", "LAST"): f"0 0 {-s!r} {s!r}",
        ("B2A", "FIRST"): f"{s!r} 0 0 {-s!r}",
    }
    for (direction, qtype), data in lines.items():
        text = "\n".join([
            "CCSDS_AEM_VERS = 1.0", "CREATION_DATE = 2025-01-01T00:00:00", "ORIGINATOR = TEST",
            "META_START", "OBJECT_NAME = SAT", "OBJECT_ID = 2025-001A", "CENTER_NAME = EARTH",
            "REF_FRAME_A = EME2000", "REF_FRAME_B = SC_BODY_1", f"ATTITUDE_DIR = {direction}",
            "TIME_SYSTEM = UTC", "START_TIME = 2025-03-01T00:00:00",
            "STOP_TIME = 2025-03-01T00:00:10", "ATTITUDE_TYPE = QUATERNION",
            f"QUATERNION_TYPE = {qtype}", "META_STOP", "DATA_START",
            f"2025-03-01T00:00:00 {data}", f"2025-03-01T00:00:10 {data}", "DATA_STOP", ""])
        path = tmp_path / "v1.aem"
        path.write_text(text)
        v1 = read_aem(path)
        assert v1.version == "1.0"
        q = v1.q_wxyz * np.sign(v1.q_wxyz[:, :1])
        np.testing.assert_allclose(q, [yaw90, yaw90], atol=1e-15, err_msg=f"{direction} {qtype}")


def test_aem_errors(tmp_path: Path) -> None:
    """No epoch -> ModelParameterError; a non-inertial REF_FRAME_A is refused; the strict
    reader rejects non-unit quaternions (the library checks each component is in [-1, 1]
    only), missing REF_FRAME_B
    (as does the library), v1 keywords in a v2 file and a missing DATA_STOP."""
    ref = _spinner(ReferenceFrame.INERTIAL)
    with pytest.raises(ModelParameterError, match="no epoch"):
        write_aem(tmp_path / "a.aem", ref.replace(metadata=ReferenceMetadata()))
    with pytest.raises(ModelParameterError, match="inertial frame"):
        write_aem(tmp_path / "a.aem", ref, ref_frame_a="LVLH")
    text = write_aem(tmp_path / "c.aem", ref).read_text()
    lines = text.splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.startswith("2025-"))
    fields = lines[first].split()
    big = " ".join([fields[0], *(repr(2 * float(x)) for x in fields[1:])])
    cases = {
        "quaternion norm": text.replace(lines[first], big),
        "REF_FRAME_B": text.replace(next(ln for ln in lines if ln.startswith("REF_FRAME_B")),
                                    ""),
        "ATTITUDE_DIR is not allowed": text.replace("ATTITUDE_TYPE", "ATTITUDE_DIR = A2B\n"
                                                    "ATTITUDE_TYPE"),
        "DATA_STOP": text.replace("DATA_STOP", ""),
    }
    for message, body in cases.items():
        bad = tmp_path / "bad.aem"
        bad.write_text(body)
        with pytest.raises(ExportFormatError, match=message):
            read_aem(bad)
    bad.write_text(cases["REF_FRAME_B"])
    with pytest.raises(ccsds_ndm.NdmError, match="REF_FRAME_B"):
        ccsds_ndm.from_file(str(bad))
