"""Tests of the approach animation (guidance.apps.animate): scene geometry (box corners and faces
turn with R, the homogeneous-box inertia inverted, the cone's apex on the target port and its
axis turning with the target, the keep-out sphere), the loaders' frames checked against the
closed loop's own independent computations (the plant's LVLH relative state, the port errors
of guidance.plant.ports, the transport theorem), the camera keeping both bodies in view,
and the rendering itself (a valid GIF with the expected frame count that changes between
frames; MP4 with ffmpeg; one-line CLI errors)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import guidance.apps.animate.render as anim_mod
from dynamics.batched import exp_so3, quat_to_rot
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.gravity import EARTH
from dynamics.rigid_body import RigidBodyParams
from guidance.apps.animate import (
    AnimationOptions,
    ApproachFrames,
    DisplayFrame,
    animate,
    camera_path,
    ffmpeg_available,
    frame_indices,
    frames_from_reference,
    load_approach,
    load_closed_loop,
    load_solve,
    render_still,
)
from guidance.apps.animate.scene import (
    BOX_FACES,
    arrow_head,
    body_axes,
    box_corners,
    box_faces,
    box_from_inertia,
    box_from_ports,
    cone_outline,
    cone_surface,
    port_disc,
    sphere_wireframe,
)
from guidance.apps.cli import main
from guidance.control.pd import PDGains, PDRegulator, docking_hold_pose
from guidance.io.export import write_manifest, write_npz
from guidance.io.export.errors import ExportFormatError
from guidance.plant import (
    DockingPort,
    InitialConditions,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)
from guidance.reference.trajectory import Reference, ReferenceFrame, TargetOrbit
from guidance.sim.log import load_log
from guidance.sim.loop import DockingChecks, run_closed_loop
from guidance.sim.options import RecordOptions
from guidance.sim.safety import ApproachCone, SafetyMonitor
from guidance.sim.status import TerminationStatus
from guidance.sim.success import DockingSuccessCriteria

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
ALT = 500e3
N_MEAN = EARTH.mean_motion(EARTH.radius + ALT)
ORBIT = circular_orbit(ALT, math.radians(51.6))
PORT_C = DockingPort((0.8, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), "chaser port")
PORT_T = DockingPort((0.0, -1.5, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), "target port")
#: Tumble [rad/s], body axes: 0.6 deg/s about an axis off the principal ones.
TUMBLE = np.array([0.0, 0.3, 1.0]) * math.radians(0.6) / math.sqrt(1.09)
SMALL = AnimationOptions(fps=10, max_frames=6, dpi=40, size_in=(4.0, 3.0), hold_s=0.2)


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(u @ v))


def _synthetic(n: int = 40, frame: DisplayFrame = DisplayFrame.LVLH) -> ApproachFrames:
    """Target spinning about LVLH z at 2 deg/s; chaser flying straight in along -y from
    30 m to 3 m at constant speed, attitude LVLH-aligned, thrust along its +x body axis."""
    t = np.linspace(0.0, 90.0, n)
    Rt = np.stack([_rot_z(math.radians(2.0) * tk) for tk in t])
    pos = np.stack([np.zeros(n), -30.0 + 0.3 * t, np.zeros(n)], axis=1)
    Rc = np.broadcast_to(np.eye(3), (n, 3, 3))
    thrust = np.tile([1.0, 0.0, 0.0], (n, 1)) * np.linspace(2.0, 0.1, n)[:, None]
    thrust[-1] = np.nan  # the final sample has no command, as in a run log
    return ApproachFrames(t, pos, Rc, Rt, thrust, PORT_C, PORT_T, keep_out_radius_m=8.0,
                          cone_half_angle_rad=math.radians(20.0), frame=frame,
                          chaser_box_m=box_from_ports([PORT_C]),
                          target_box_m=box_from_ports([PORT_T]), title="synthetic",
                          status="docked")


@pytest.fixture(scope="module")
def docking_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real closed-loop run folder: PD docking from 12 m onto a target tumbling at
    0.6 deg/s, through an 5 m keep-out sphere inside a 45 deg cone (about 0.3 s)."""
    d = tmp_path_factory.mktemp("anim") / "run"
    stand = docking_hold_pose(PORT_C, PORT_T, 12.0)
    ic = InitialConditions(ORBIT, stand.position_m + np.array([1.0, 0.0, -0.5]), (0, 0, 0),
                           stand.q_wxyz, target_rate_body_rad_s=TUMBLE)
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET), ic)
    ctrl = PDRegulator(plant.controller_params().chaser, docking_hold_pose(PORT_C, PORT_T),
                       PDGains(0.06, 1.0, 0.3, 1.0), N_MEAN)
    crit = DockingSuccessCriteria(0.05, 0.02, math.radians(2.0), math.radians(2.0),
                                  math.radians(0.5), dwell_time_s=3.0)
    res = run_closed_loop(plant, ctrl, 400.0, 1.0,
                          checks=DockingChecks((PORT_C, PORT_T), crit, SafetyMonitor(
                              5.0, ApproachCone.from_port(PORT_T, 0.8))),
                          record=RecordOptions(d, progress=False))
    assert res.status is TerminationStatus.DOCKED
    return d


# ----------------------------------------------------------------------------- geometry


def test_box_corners_and_faces_rotate_with_R() -> None:
    """Corner (+a, +b, +c)/2 of a box turned 90 deg about z lands at (-b, a, c)/2 (R maps
    body to display, equations.md §0); every face quad is planar with its outward normal
    along the turned body axis R e_i, and the edges keep their lengths."""
    size = np.array([2.0, 1.0, 0.5])
    c = np.array([1.0, 2.0, 3.0])
    R = _rot_z(math.pi / 2)
    corners = box_corners(c, R, size)
    assert corners.shape == (8, 3)
    assert np.any(np.all(np.isclose(corners, c + np.array([-0.5, 1.0, 0.25])), axis=1))
    # a general rotation: corners minus centre are R (s * size / 2), distances preserved
    Rg = exp_so3(np.array([0.3, -0.7, 1.1]))
    cg = box_corners(c, Rg, size)
    body = (cg - c) @ Rg  # back to body axes
    assert np.allclose(np.abs(body), size / 2, atol=1e-12)
    faces = box_faces(c, Rg, size)
    assert faces.shape == (6, 4, 3)
    for i, quad in enumerate(faces):
        n = np.cross(quad[1] - quad[0], quad[3] - quad[0])
        n /= np.linalg.norm(n)
        sign = -1.0 if i % 2 == 0 else 1.0  # -x, +x, -y, +y, -z, +z
        assert np.allclose(n, sign * Rg[:, i // 2], atol=1e-12)
        assert np.allclose((quad - quad.mean(axis=0)) @ n, 0.0, atol=1e-12)
        assert np.allclose((quad.mean(axis=0) - c) @ (Rg[:, i // 2]), sign * size[i // 2] / 2)
    assert BOX_FACES.shape == (6, 4)


def test_box_from_inertia_inverts_the_homogeneous_box() -> None:
    """A solid box of edges (a, b, c) has J_x = m (b^2 + c^2)/12 and cyclic (textbook);
    box_from_inertia recovers the edges; an inertia violating J_i <= J_j + J_k is refused."""
    m, e = 120.0, np.array([2.0, 1.2, 0.7])
    J = m / 12.0 * np.array([e[1] ** 2 + e[2] ** 2, e[0] ** 2 + e[2] ** 2,
                             e[0] ** 2 + e[1] ** 2])
    assert np.allclose(box_from_inertia(m, J), e, rtol=1e-12)
    assert np.allclose(box_from_inertia(m, np.diag(J)), e, rtol=1e-12)
    with pytest.raises(ModelParameterError, match="triangle inequality"):
        box_from_inertia(m, (1.0, 1.0, 5.0))
    # the port sits on its face: half-edge along the port axis = port distance
    assert np.allclose(box_from_ports([PORT_T]), [3.0, 3.0, 3.0])
    assert np.allclose(box_from_ports([PORT_C], minimum_m=0.5), [1.6, 1.6, 1.6])


def test_axes_ports_sphere_and_arrow_geometry() -> None:
    """Body axes end at c + L R e_i; the port disc lies in the port face plane (lifted along
    the axis) at the port's radius; sphere polylines lie on the sphere and the parallels
    are normal to the chosen pole; the arrow head's tip is the given point and its base
    circle sits length behind it along the direction."""
    R = exp_so3(np.array([0.2, 0.4, -0.3]))
    c = np.array([0.5, -1.0, 2.0])
    seg = body_axes(c, R, 2.0)
    assert np.allclose(seg[:, 0], c) and np.allclose(seg[:, 1], c + 2.0 * R.T)
    disc, tri = port_disc(c, R, PORT_T, 0.4, 0.01)
    p = c + R @ np.asarray(PORT_T.position_m)
    a = R @ np.asarray(PORT_T.axis)
    assert np.allclose((disc - p) @ a, 0.01)
    assert np.allclose(np.linalg.norm((disc - p) - 0.01 * a, axis=1), 0.4)
    e = R @ np.asarray(PORT_T.roll_reference)
    assert float((tri[0] - p) @ e) == pytest.approx(0.38)  # the roll marker points along e
    for pole in ("x", "y", "z"):
        lines = sphere_wireframe(5.0, (1.0, 0.0, 0.0), n_lat=3, n_lon=4, pole=pole)
        assert len(lines) == 7
        for ln in lines:
            assert np.allclose(np.linalg.norm(ln - [1.0, 0.0, 0.0], axis=1), 5.0)
        i = "xyz".index(pole)
        assert np.ptp(lines[1][:, i]) < 1e-12  # the equator is normal to the pole
    d = np.array([1.0, 2.0, 2.0]) / 3.0
    head = arrow_head((1.0, 1.0, 1.0), 3.0 * d, 0.6)
    assert np.allclose(head[:, 0], 1.0)
    assert np.allclose((head[:, 1:] - 1.0) @ d, -0.6)


def test_cone_apex_at_target_port_and_axis_follows_target_attitude() -> None:
    """The cone is fixed in the target body (equations.md / closed_loop.safety): its apex
    in the display frame is R_t r_port and its axis R_t a_port at every sample, for a target
    spinning about z; the surface starts at the apex and every rim point makes the
    half-angle with the axis at the requested axial length."""
    fr = _synthetic()
    apex, axis = fr.cone_apex(), fr.cone_axis_display()
    for k in (0, 17, len(fr) - 1):
        Rt = _rot_z(math.radians(2.0) * fr.t[k])
        assert np.allclose(apex[k], Rt @ np.asarray(PORT_T.position_m), atol=1e-12)
        assert np.allclose(axis[k], Rt @ np.asarray(PORT_T.axis), atol=1e-12)
    # after 90 s at 2 deg/s the port axis -y has turned 180 deg about z: it is +y
    assert np.allclose(axis[-1], [0.0, 1.0, 0.0], atol=1e-12)
    alpha = math.radians(20.0)
    X, Y, Z = cone_surface(apex[5], axis[5], alpha, 7.0, n_theta=17, n_len=4)
    P = np.stack([X, Y, Z], axis=-1)
    assert np.allclose(P[0], apex[5])
    rim = P[-1] - apex[5]
    assert np.allclose(rim @ axis[5], 7.0)
    assert np.allclose([_angle(r, axis[5]) for r in rim], alpha, atol=1e-12)
    ring, gens = cone_outline(apex[5], axis[5], alpha, 7.0, n_generators=4)
    assert gens.shape == (4, 2, 3) and np.allclose(gens[:, 0], apex[5])
    assert np.allclose((ring - apex[5]) @ axis[5], 7.0)  # the rim of the same cone
    assert np.allclose([_angle(r - apex[5], axis[5]) for r in ring], alpha, atol=1e-12)


def test_approach_frames_validation() -> None:
    """Bad shapes, non-rotations, NaN positions, times out of order, a cone without an axis
    and an unknown frame are refused with the project's errors."""
    fr = _synthetic(5)
    n = len(fr)
    ok: dict[str, Any] = dict(t=fr.t, chaser_pos_m=fr.chaser_pos_m, chaser_R=fr.chaser_R,
                              target_R=fr.target_R, thrust_body_N=fr.thrust_body_N)
    with pytest.raises(DimensionError, match="chaser_pos_m"):
        ApproachFrames(**{**ok, "chaser_pos_m": np.zeros((n, 2))})
    bad_R = np.array(fr.chaser_R)
    bad_R[2] *= 1.1
    with pytest.raises(StateError, match=r"chaser_R\[2\] is not a rotation"):
        ApproachFrames(**{**ok, "chaser_R": bad_R})
    pos = np.array(fr.chaser_pos_m)
    pos[3, 1] = np.nan
    with pytest.raises(StateError, match="sample 3"):
        ApproachFrames(**{**ok, "chaser_pos_m": pos})
    with pytest.raises(StateError, match="non-decreasing"):
        ApproachFrames(**{**ok, "t": fr.t[::-1]})
    with pytest.raises(ModelParameterError, match="needs its axis"):
        ApproachFrames(**ok, cone_half_angle_rad=0.3)
    with pytest.raises(ModelParameterError, match="display frame"):
        ApproachFrames(**ok, frame="body")  # type: ignore[arg-type]
    with pytest.raises(ModelParameterError, match="max_frames"):
        AnimationOptions(max_frames=0)
    with pytest.raises(ModelParameterError, match="fps"):
        AnimationOptions(fps=2.5)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ loaders


def test_closed_loop_lvlh_frames_match_the_plant_relative_state(docking_run: Path) -> None:
    """LVLH frames computed by the loader from the inertial truth (dynamics.frames) equal
    the plant's own logged relative state (guidance.plant.state.relative_state): position
    to 1e-9 m, the target's attitude in LVLH to 1e-12, the velocity to 1e-5 m/s (the
    plant's LVLH rate includes the J2 out-of-plane term, the loader's is Keplerian:
    measured ~1e-6 m/s at 10-25 m)."""
    fr = load_closed_loop(docking_run, "lvlh")
    log = load_log(docking_run)
    rel = log["rel_truth"]
    assert len(fr) == len(log) and fr.frame is DisplayFrame.LVLH
    assert np.max(np.abs(fr.chaser_pos_m - rel[:, 0:3])) < 1e-9
    assert fr.chaser_vel_m_s is not None
    assert np.max(np.abs(fr.chaser_vel_m_s - rel[:, 3:6])) < 1e-5
    assert np.max(np.abs(fr.target_R - quat_to_rot(rel[:, 10:14]))) < 1e-12
    assert np.max(np.abs(fr.chaser_R - quat_to_rot(rel[:, 6:10]))) < 1e-12
    assert fr.keep_out_radius_m == 5.0 and fr.cone_half_angle_rad == pytest.approx(0.8)
    assert fr.status == "docked" and fr.chaser_port == PORT_C and fr.target_port == PORT_T
    assert np.allclose(fr.thrust_body_N[:-1], log["u_applied"][:-1, 0:3])


def test_closed_loop_target_frame_ports_mate_and_transport_theorem(docking_run: Path) -> None:
    """In the target body frame the target stands still (R_t = I); the port-to-port range
    and axis misalignment from the frames equal those of guidance.plant.ports at every
    sample in BOTH display frames (frame-invariant scalars); at the end the ports touch
    (< 5 cm) facing each other; and the velocity r' = R_t^T (v_c - v_t) - Om_t x r matches
    central differences of r to O(dt^2) (the -Om_t x r term alone is ~ 1e-2 m/s here)."""
    fr = load_closed_loop(docking_run, "target")
    fl = load_closed_loop(docking_run, "lvlh")
    dock = load_log(docking_run)["dock"]
    assert np.allclose(fr.target_R, np.eye(3), atol=0.0)
    assert np.allclose(fr.port_distance_m, dock[:, 17], rtol=0.0, atol=1e-9)
    assert np.allclose(fl.port_distance_m, dock[:, 17], rtol=0.0, atol=1e-9)
    a_c = np.einsum("nij,j->ni", fr.chaser_R, PORT_C.axis)
    mis = np.array([_angle(a, -np.asarray(PORT_T.axis)) for a in a_c])
    assert np.allclose(mis, dock[:, 15], atol=1e-7)
    assert fr.port_distance_m[-1] < 0.05 and fr.port_distance_m[0] > 12.0
    # transport theorem: central differences of r vs the loader's r'
    assert fr.chaser_vel_m_s is not None
    fd = (fr.chaser_pos_m[2:] - fr.chaser_pos_m[:-2]) / (fr.t[2:] - fr.t[:-2])[:, None]
    err = np.max(np.abs(fd - fr.chaser_vel_m_s[1:-1]))
    rot_term = np.max(np.linalg.norm(np.cross(TUMBLE, fr.chaser_pos_m), axis=1))
    assert rot_term > 1e-2
    assert err < 2e-3, err


def test_solve_folder_needs_the_target_attitude(tmp_path: Path) -> None:
    """A solve output holds the chaser's reference only: load_solve says so in one line;
    given the target's attitude, a chaser FIXED in the tumbling target body (b = R_t r0,
    R = R_t) stands still in the target frame at r0 with the identity attitude."""
    t = np.linspace(0.0, 60.0, 31)
    Rt = np.stack([exp_so3(TUMBLE * tk) for tk in t])
    r0 = np.array([0.3, -9.0, 0.2])
    b = np.einsum("nij,j->ni", Rt, r0)
    ref = Reference.from_arrays(t, b, np.zeros((31, 3)), np.zeros((31, 3)), R=Rt,
                                frame=ReferenceFrame.TARGET_LVLH,
                                target_orbit=TargetOrbit(ORBIT))
    d = tmp_path / "solve"
    d.mkdir()
    write_npz(d / "reference.npz", ref)
    write_manifest(d / "manifest.json", {
        "scenario": {"name": "fixed"}, "verified": True,
        "scenario_table": {
            "ports": {"chaser": {"position_m": [0.8, 0, 0], "axis": [1, 0, 0],
                                 "roll_reference": [0, 0, 1]},
                      "target": {"position_m": [0, -1.5, 0], "axis": [0, -1, 0],
                                 "roll_reference": [0, 0, 1]}},
            "keep_out": {"radius_m": 8.0}, "approach_cone": {"half_angle_deg": 20.0}},
    }, versions=False)
    with pytest.raises(ExportFormatError, match="no target attitude history"):
        load_approach(d)
    fr = load_solve(d, "target", target_R_lvlh=Rt)
    assert np.allclose(fr.chaser_pos_m, r0, atol=1e-12)
    assert np.allclose(fr.chaser_R, np.eye(3), atol=1e-12)
    assert fr.cone_half_angle_rad == pytest.approx(math.radians(20.0))
    assert fr.target_port is not None and fr.target_port.axis == (0.0, -1.0, 0.0)
    assert np.allclose(fr.speed_m_s, 0.0, atol=1e-12)
    fl = frames_from_reference(ref, Rt, "lvlh")
    assert np.allclose(fl.chaser_pos_m, b) and np.allclose(fl.target_R, Rt)
    with pytest.raises(ExportFormatError, match="one rotation per reference knot"):
        frames_from_reference(ref, Rt[:-1])


# -------------------------------------------------------------------------- camera, frames


def test_frame_indices_are_even_in_time() -> None:
    """A 10-minute run sampled at 1 s gives max_frames frames evenly spread in time
    (gaps of 3 or 4 samples), first and last included; a short run gives every sample."""
    t = np.arange(601.0)
    idx = frame_indices(t, 200)
    assert idx.size == 200 and idx[0] == 0 and idx[-1] == 600
    assert set(np.diff(idx).tolist()) <= {3, 4}
    assert np.array_equal(frame_indices(t[:50], 200), np.arange(50))


def test_camera_keeps_both_bodies_in_view_and_zooms_in() -> None:
    """Every corner of both boxes lies inside the cubic view box at every frame, and the
    view closes in with the range: from 30 m to 3 m out, the box shrinks more than 3x.
    A fixed view is the same box at every frame."""
    fr = _synthetic(60)
    idx = frame_indices(fr.t, 60)
    c, w = camera_path(fr, idx)
    for j, k in enumerate(idx):
        for corners in (box_corners(fr.chaser_pos_m[k], fr.chaser_R[k], fr.chaser_box_m),
                        box_corners(np.zeros(3), fr.target_R[k], fr.target_box_m)):
            assert np.all(np.abs(corners - c[j]) <= w[j] + 1e-12)
    assert w[0] > 3.0 * w[-1]
    cf, wf = camera_path(fr, idx, zoom=False)
    assert np.ptp(wf) == 0.0 and np.ptp(cf, axis=0).max() == 0.0
    assert wf[0] >= w.max() - 1e-9


# ------------------------------------------------------------------------------ rendering


def _n_frames(im: Image.Image) -> int:
    return int(getattr(im, "n_frames", 1))


def _frames_of(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for k in range(_n_frames(im)):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB"), dtype=float))
        return out


def test_gif_has_the_expected_frames_and_they_change(tmp_path: Path) -> None:
    """A 40-sample synthetic approach at max_frames = 6 and 0.2 s hold at 10 fps gives a
    GIF of 6 + 2 frames, 160 x 120 px, 100 ms per frame, whose first and last frames differ
    (the chaser moved, the camera zoomed). Progress lines are printed."""
    lines: list[str] = []
    res = animate(_synthetic(), tmp_path / "a.gif", SMALL, progress=lines.append)
    assert res.frames == 8 and res.motion_frames == 6 and res.writer == "pillow"
    assert res.speedup == pytest.approx(90.0 / 0.5)
    with Image.open(res.path) as im:
        assert im.format == "GIF" and _n_frames(im) == 8
        assert im.size == SMALL.pixel_size() == (160, 120)
        assert im.info["duration"] == 100
    fr = _frames_of(res.path)
    assert np.mean(np.abs(fr[0] - fr[-1])) > 5.0
    assert np.mean(np.abs(fr[5] - fr[6])) > 0.5  # hold frames: the camera swings round
    assert any("frame 8/8" in ln for ln in lines) and "wrote" in lines[-1]
    assert not list(tmp_path.glob(".a.gif*"))  # the temporary was renamed


def test_still_png_of_a_real_run(docking_run: Path, tmp_path: Path) -> None:
    """render_still writes one frame of a real run as a PNG of the expected pixel size,
    and frames at different times differ."""
    fr = load_closed_loop(docking_run, "target")
    opts = AnimationOptions(dpi=50, size_in=(6.0, 4.5))
    p0 = render_still(fr, tmp_path / "first.png", at=0.0, options=opts)
    p1 = render_still(fr, tmp_path / "last.png", options=opts)
    with Image.open(p0) as a, Image.open(p1) as b:
        assert a.format == "PNG" and a.size == opts.pixel_size() == (300, 224)
        diff = np.mean(np.abs(np.asarray(a.convert("RGB"), float)
                              - np.asarray(b.convert("RGB"), float)))
    assert diff > 3.0


@pytest.mark.skipif(not ffmpeg_available(), reason="ffmpeg is not on PATH")
def test_mp4_with_ffmpeg(tmp_path: Path) -> None:
    """With ffmpeg on PATH an .mp4 is written (an ISO media file: 'ftyp' box)."""
    res = animate(_synthetic(), tmp_path / "a.mp4", SMALL)
    assert res.writer == "ffmpeg"
    head = res.path.read_bytes()[:12]
    assert head[4:8] == b"ftyp"


def test_video_without_ffmpeg_and_unknown_suffix_are_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without ffmpeg an .mp4 is refused with the fix; an unknown suffix too; nothing is
    written."""
    monkeypatch.setattr(anim_mod, "ffmpeg_available", lambda: False)
    with pytest.raises(ModelParameterError, match="needs the ffmpeg program"):
        animate(_synthetic(5), tmp_path / "a.mp4", SMALL)
    with pytest.raises(ModelParameterError, match="unknown animation format"):
        animate(_synthetic(5), tmp_path / "a.avi", SMALL)
    assert list(tmp_path.iterdir()) == []


# -------------------------------------------------------------------------------- CLI


def test_cli_animate(docking_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
                     ) -> None:
    """`arpo animate DIR --out x.gif` writes the GIF (exit 0, progress on stdout); a
    missing folder, a folder of something else and a garbage steps.csv without a manifest
    each give one line on stderr and exit 4 (a file or folder problem)."""
    out = tmp_path / "x.gif"
    rc = main(["animate", str(docking_run), "--out", str(out), "--frames", "4", "--dpi", "30",
               "--hold", "0", "--frame", "target"])
    assert rc == 0
    with Image.open(out) as im:
        assert _n_frames(im) == 4
    assert "[animate] wrote" in capsys.readouterr().out
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("hello")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "steps.csv").write_text("this is not a log\n1,2,3\n")
    for d, msg in ((tmp_path / "missing", "no such folder"), (junk, "not an approach folder"),
                   (garbage, "incomplete folder: no manifest.json")):
        rc = main(["animate", str(d), "--out", str(tmp_path / "y.gif")])
        err = capsys.readouterr().err
        assert rc == 4 and msg in err
        assert err.count("\n") == 1 and err.startswith("arpo animate: error:")
    assert not (tmp_path / "y.gif").exists()


@pytest.mark.parametrize(("azim_deg", "see_through"), [(90.0, True), (-90.0, False)])
def test_the_target_turns_see_through_when_the_chaser_is_behind_it(
    azim_deg: float, see_through: bool
) -> None:
    """The synthetic approach ends 3 m out on -y. Seen from +y (azimuth 90 deg, z up) the
    chaser is behind the target in the last frame: the target's faces are drawn at 0.3
    opacity so the docking stays visible; seen from -y it is in front and the target
    stays opaque. Far out (the first frame) the target is opaque either way."""
    fr = _synthetic(20)
    opts = AnimationOptions(azim_deg=azim_deg, elev_deg=0.0, vertical_axis="z")
    scene = anim_mod._Scene(fr, opts, frame_indices(fr.t, 20))
    scene.update(0)
    assert scene.target_box.get_alpha() == 1.0
    scene.update(scene.n_motion - 1)
    assert scene.target_box.get_alpha() == (0.3 if see_through else 1.0)
