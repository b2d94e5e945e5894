"""``arpo solve`` / ``arpo export`` end to end on the shipped scenarios (guidance.apps.solve).

For each family the run writes every file, the CVODES re-simulation passes every check
(margins >= 0 up to the solver tolerance, terminal errors within the scenario's bounds),
and the exported reference is the OCP solution:

- kinematics: within each control interval (constant control, smooth motion) the knots
  satisfy ``g' = g xi`` and ``xi'`` = the accelerations to second order in the knot
  spacing (residual /~4 when the knots double), so the residual is finite-difference
  truncation; a frame error (e.g. the docking reference's ``Om`` left inertial instead of
  relative to LVLH: an offset of n = 1.1e-3 rad/s) would be a floor that does not shrink;
- frames: the reference converted to inertial (``Reference.to_frame``, independent code)
  has the OCP's inertial body rates and the Kepler-placed positions in the OEM;
- files: the CCSDS OEM/AEM parse with our strict readers and the independent
  ``ccsds-ndm-py`` library.

A solve that cannot succeed (thrust far too small for the fixed horizon) exits 1 with a
one-line report naming the violated constraint groups and a hint, no traceback, a
manifest recording the failure and no reference.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import ccsds_ndm
import numpy as np
import pytest

from guidance.apps.cli import main
from guidance.apps.solve import SolveOutcome, reference_from_result, solve_scenario
from guidance.apps.solve.export_result import knot_grid
from guidance.io.export import read_aem, read_csv, read_manifest, read_npz, read_oem
from guidance.io.folders import file_records
from guidance.reference.trajectory import ARRAY_FIELDS, Reference, ReferenceFrame
from guidance.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
PHASES = ("[build]", "[solve]", "[verify]", "[export]", "[plots]", "[done]")


def _interval_consistency(ref: Reference, m: int, N: int) -> np.ndarray:
    """Worst residuals (Om, nu, Om_dot, nu_dot) over the control intervals, each taken on
    the ``m`` knots that hold that interval's control."""
    worst = np.zeros(4)
    for k in range(N):
        part = ref.replace(**{n: getattr(ref, n)[k * m:(k + 1) * m] for n in ARRAY_FIELDS})
        c = part.consistency_error()
        worst = np.maximum(worst, [c.Om_rad_s, c.nu_m_s, c.Om_dot_rad_s2, c.nu_dot_m_s2])
    return worst


def _assert_second_order(oc: SolveOutcome, floor: float) -> np.ndarray:
    """Residuals at 4 and 8 knots per interval: each shrinks >= 3x (or is below ``floor``)."""
    N = oc.result.nlp.N  # type: ignore[union-attr]
    r4 = _interval_consistency(oc.reference, 4, N)  # type: ignore[arg-type]
    ref8 = reference_from_result(oc.problem, oc.result, oc.scenario, 8)  # type: ignore[arg-type]
    r8 = _interval_consistency(ref8, 8, N)
    for a, b in zip(r4, r8, strict=True):
        assert b <= max(a / 3.0, floor), (r4, r8)
    return r8


def _knot_lines(out_dir: Path, n_knots: int, n_lines: int) -> np.ndarray:
    """Indices of the CCSDS data lines at the reference's knots: the export grid splits every
    knot interval into the manifest's ``ccsds.subdivision`` equal parts."""
    m = read_manifest(out_dir / "manifest.json")["ccsds"]["subdivision"]
    assert n_lines == (n_knots - 1) * m + 1
    return np.arange(n_knots) * m


def _checks_pass(oc: SolveOutcome) -> None:
    assert oc.success and oc.verified and oc.exit_code == 0, oc.failure
    for name, c in oc.checks.items():
        assert c.ok, (name, c)
        if c.kind == "margin":  # >= 0 up to the solver tolerance (1e-6, relative for limits)
            assert c.value >= -1e-6 * max(1.0, abs(c.bound) * 1e6), (name, c)


def _manifest(oc: SolveOutcome) -> dict[str, Any]:
    doc = read_manifest(oc.out_dir / "manifest.json")
    assert doc["success"] is True and doc["verified"] is True and doc["failure"] is None
    assert doc["scenario"]["name"] == oc.scenario.name
    assert doc["versions"]["casadi"] and doc["solver"]["plugin"] == "ipopt"
    assert doc["costs"]["total"] == pytest.approx(oc.result.cost)  # type: ignore[union-attr]
    assert doc["verification"]["passed"] is True
    assert doc["solver_stats"][-1]["status"] == "Solve_Succeeded"
    within = doc["reference"]["consistency_within_intervals"]
    worst = _interval_consistency(oc.reference, 4, oc.result.nlp.N)  # type: ignore[arg-type, union-attr]
    np.testing.assert_allclose(list(within.values()), worst, rtol=1e-12)
    return doc


# ------------------------------------------------------------------------------ transfer
@pytest.fixture(scope="module")
def transfer(tmp_path_factory: pytest.TempPathFactory) -> SolveOutcome:
    lines: list[str] = []
    oc = solve_scenario(load_scenario(SCENARIOS / "cw_transfer.toml"),
                        tmp_path_factory.mktemp("cw") / "out", progress=lines.append)
    oc.manifest["_lines"] = lines
    return oc


def test_transfer_solves_verifies_and_exports(transfer: SolveOutcome) -> None:
    """Minimum-fuel CW transfer (0.3 N per axis, 150 kg, 2400 s): one line per phase; the
    cost is the delta-v re-measured on the controls (int |u|_2 dt); CVODES reaches the hold
    point within 1 cm; files reference.npz/csv, chaser.oem (no AEM: a point mass),
    trajectory.png, thrust.png, manifest.json."""
    oc = transfer
    lines = oc.manifest["_lines"]
    assert [ln.split()[0] for ln in lines] == list(PHASES)
    _checks_pass(oc)
    _manifest(oc)
    v = oc.verification
    # cost = int s dt with u = s d, |d| = 1 (ocp.problems.fuel): the slack is the norm, so
    # the cost is the re-measured delta-v to the solver tolerance (the squared cone it
    # replaced under-reported by 2e-4 relative: 1.56609 vs 1.56641)
    assert oc.result is not None and oc.result.cost == pytest.approx(v.delta_v_l2_m_s, rel=1e-5)
    assert sorted(p.name for p in oc.out_dir.iterdir()) == sorted(
        ["chaser.oem", "manifest.json", "reference.csv", "reference.npz", "thrust.png",
         "trajectory.png"])  # fmt: skip
    ref = read_npz(oc.out_dir / "reference.npz")
    assert ref == oc.reference and ref.frame is ReferenceFrame.TARGET_LVLH
    spec = oc.scenario.spec
    np.testing.assert_allclose(ref.b[0], spec.x0[:3], atol=1e-9)  # type: ignore[union-attr]
    np.testing.assert_allclose(ref.b[-1], spec.xf[:3], atol=1e-6)  # type: ignore[union-attr]
    np.testing.assert_allclose(ref.force, 150.0 * oc.result.U[knot_grid(oc.result, 4)[1]])
    _assert_second_order(oc, floor=1e-9)


def test_transfer_oem_is_the_kepler_placed_reference(transfer: SolveOutcome) -> None:
    """chaser.oem (strict reader and ccsds-ndm-py): at the knots, the inertial positions of
    the LVLH reference (target on its Kepler orbit, i = 51.6 deg), to the file's km
    rounding; the manifest states the export tolerance, the sampling and the GM."""
    path = transfer.out_dir / "chaser.oem"
    eph = read_oem(path)
    ref = transfer.reference
    assert ref is not None
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    k = _knot_lines(transfer.out_dir, len(ref), len(eph.epochs))
    np.testing.assert_allclose(eph.position_m[k], inertial.b, rtol=0, atol=1e-6)
    np.testing.assert_allclose(eph.velocity_m_s[k], inertial.velocity, rtol=0, atol=1e-9)
    assert eph.metadata["OBJECT_NAME"] == "CHASER"
    np.testing.assert_allclose(eph.seconds_since("2025-03-01T12:00:00Z")[k], inertial.t,
                               atol=1e-9)
    ccsds = read_manifest(transfer.out_dir / "manifest.json")["ccsds"]
    assert ccsds["tolerance"] == {"position_m": 1e-6, "velocity_m_s": 1e-6,
                                  "attitude_rad": 1e-6}  # fmt: skip
    assert ccsds["estimated_error"]["position_m"] < 1e-6
    assert ccsds["gm_m3_s2"] == ref.target_orbit.mu  # type: ignore[union-attr]
    msg = ccsds_ndm.from_file(str(path))
    assert isinstance(msg, ccsds_ndm.Oem) and msg.validate(strict=True) is None
    r = np.linalg.norm(eph.position_m, axis=1)
    assert np.all(np.abs(r - (6378.137e3 + 500e3)) < 2e3)  # within ~1.5 km of the orbit


# ------------------------------------------------------------------------------ slew
@pytest.fixture(scope="module")
def slew_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("slew") / "out"


def test_slew_cli_solves_verifies_and_writes_an_aem(slew_dir: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """``arpo solve scenarios/min_time_slew.toml``: exit 0, one line per phase; the minimum
    time beats the eigenaxis bang-bang manoeuvre (Bilimoria & Wie 1993); chaser.aem holds
    the reference's quaternions (strict reader, ccsds-ndm-py); no OEM (attitude only)."""
    assert main(["solve", str(SCENARIOS / "min_time_slew.toml"), "--out", str(slew_dir)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in out] == list(PHASES)
    assert "PASS" in out[2]
    doc = read_manifest(slew_dir / "manifest.json")
    assert doc["verified"] is True and doc["scenario"]["kind"] == "slew"
    assert all(c["ok"] for c in doc["verification"]["checks"].values())
    sc = load_scenario(SCENARIOS / "min_time_slew.toml")
    from ocp.problems import eigenaxis_slew

    spec = sc.spec
    T_eig = eigenaxis_slew(spec.q0_wxyz, spec.qf_wxyz, spec.inertia_kgm2,  # type: ignore[union-attr]
                           spec.torque_max_Nm).T  # type: ignore[union-attr]
    assert doc["horizon_s"] < 0.95 * T_eig
    assert not (slew_dir / "chaser.oem").exists() and (slew_dir / "slew.png").is_file()
    ref = read_npz(slew_dir / "reference.npz")
    aem = read_aem(slew_dir / "chaser.aem")
    k = _knot_lines(slew_dir, len(ref), len(aem.epochs))
    np.testing.assert_allclose(aem.q_wxyz[k], ref.q_wxyz, rtol=0, atol=1e-15)
    assert aem.rate_rad_s is not None
    np.testing.assert_allclose(aem.rate_rad_s[k], ref.Om, rtol=0, atol=1e-15)
    msg = ccsds_ndm.from_file(str(slew_dir / "chaser.aem"))
    assert isinstance(msg, ccsds_ndm.Aem) and msg.validate(strict=True) is None
    ang = 2 * np.degrees(np.arccos(min(1.0, abs(float(ref.q_wxyz[-1] @ spec.qf_wxyz)))))  # type: ignore[union-attr]
    assert ang < 1e-4


def test_slew_reference_is_consistent(tmp_path: Path) -> None:
    """Inertial attitude reference (zero position): within each interval the residuals are
    second order; the rates equal the OCP's body rates, the moments its torques."""
    oc = solve_scenario(load_scenario(SCENARIOS / "min_time_slew.toml"), tmp_path,
                        progress=lambda m: None, plots=False)
    _checks_pass(oc)
    r8 = _assert_second_order(oc, floor=1e-9)
    assert r8[0] < 1e-5  # rad/s; the rate peaks at 0.13 rad/s
    ref, res = oc.reference, oc.result
    assert ref is not None and res is not None and ref.frame is ReferenceFrame.INERTIAL
    t, k = knot_grid(res, 4)
    np.testing.assert_allclose(ref.Om, res.sample(t).states[:, 4:7], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ref.moment, res.U[k])
    assert not np.any(ref.b) and not np.any(ref.force)


# ------------------------------------------------------------------------------ docking
@pytest.fixture(scope="module")
def docking(tmp_path_factory: pytest.TempPathFactory) -> SolveOutcome:
    return solve_scenario(load_scenario(SCENARIOS / "docking_tumbling.toml"),
                          tmp_path_factory.mktemp("dock") / "out", progress=lambda m: None)


@pytest.mark.slow
def test_docking_solves_and_every_margin_holds_between_the_nodes(docking: SolveOutcome) -> None:
    """Minimum-time docking to the 2.3 deg/s tumbling target (build ~10-20 s, solve ~5 s
    here): homotopy + minimum-time stages converge; CVODES between the nodes (20 points per
    interval): keep-out margin > 0 (the 3 % inflation: ~+0.24 m), cone margin > 0 while the
    ports are more than 5 mm apart, limits held to the solver tolerance, terminal port error
    < 5 mm, axis/roll < 0.1 deg; all four plots and both CCSDS files written."""
    oc = docking
    _checks_pass(oc)
    doc = _manifest(oc)
    assert len(doc["solver_stats"]) == 2 and doc["solver_stats"][0]["stage"].startswith("homotopy")
    assert oc.checks["keep_out_margin"].value > 0.0 and oc.checks["cone_margin"].value > 0.0
    assert oc.checks["terminal_position_error"].value < 5e-3
    assert doc["costs"]["terms"]["time"] == pytest.approx(doc["horizon_s"])
    names = sorted(p.name for p in oc.out_dir.iterdir())
    assert names == sorted(["approach.png", "chaser.aem", "chaser.oem", "controls.png",
                            "docking_errors.png", "manifest.json", "margins.png",
                            "reference.csv", "reference.npz",
                            "target_attitude.npz"])  # fmt: skip
    for name in ("chaser.oem", "chaser.aem"):
        assert ccsds_ndm.from_file(str(oc.out_dir / name)).validate(strict=True) is None


@pytest.mark.slow
def test_docking_reference_rates_are_relative_to_lvlh(docking: SolveOutcome) -> None:
    """The OCP carries inertial body rates with an LVLH-relative attitude; the reference's
    ``Om`` is relative to LVLH (Om_L = Om_I - R^T w). Converted back to inertial by
    ``Reference.to_frame`` (independent code) it equals the OCP's Om_I at every knot, and
    the position equals the NLP's rho; within each interval the kinematic residuals are
    second order (a frame slip would leave a 1.1e-3 rad/s floor)."""
    oc = docking
    ref = oc.reference
    assert ref is not None and oc.result is not None
    t, _ = knot_grid(oc.result, 4)
    X = oc.result.sample(t).states
    sl = oc.problem.model.slices  # type: ignore[union-attr]
    inertial = ref.to_frame(ReferenceFrame.INERTIAL)
    np.testing.assert_allclose(inertial.Om, X[:, sl["Om_c"]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.b, X[:, sl["rho"]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.moment, oc.result.U[knot_grid(oc.result, 4)[1], 3:6])
    r8 = _assert_second_order(oc, floor=1e-9)
    assert r8[0] < 0.25 * 1.1e-3  # below the orbit rate a frame slip would add (measured 1.4e-4)
    aem = read_aem(oc.out_dir / "chaser.aem")
    k = _knot_lines(oc.out_dir, len(ref), len(aem.epochs))
    np.testing.assert_allclose(aem.q_wxyz[k], inertial.q_wxyz, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_docking_target_attitude_and_animation(docking: SolveOutcome, tmp_path: Path) -> None:
    """target_attitude.npz holds the OCP's target tumble at the reference knots (unit
    quaternions, the grid of reference.npz); with it `arpo animate` draws the solve output,
    and at T the chaser port sits on the (tumbling) target port: port distance < 5 mm."""
    from guidance.apps.animate import load_solve

    with np.load(docking.out_dir / "target_attitude.npz") as d:
        q, t = d["q_lvlh_wxyz"], d["t_s"]
    assert docking.reference is not None
    np.testing.assert_allclose(t, docking.reference.t, rtol=0, atol=0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    frames = load_solve(docking.out_dir)
    assert frames.port_distance_m[-1] < 5e-3 < frames.port_distance_m[0]
    out = tmp_path / "a.gif"
    assert main(["animate", str(docking.out_dir), "--out", str(out), "--frames", "4",
                 "--dpi", "30", "--hold", "0"]) == 0
    assert out.stat().st_size > 0


# ------------------------------------------------------------------------------ export
def test_export_round_trips(transfer: SolveOutcome, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    """``arpo export DIR --to csv|npz|oem``: the CSV reads back to the same reference (its
    decimal text is shortest round-trip), the NPZ is equal, the OEM equals the solve's."""
    src = str(transfer.out_dir)
    ref = read_npz(transfer.out_dir / "reference.npz")
    assert main(["export", src, "--to", "csv", "--out", str(tmp_path / "r.csv")]) == 0
    assert read_csv(tmp_path / "r.csv").allclose(ref, rtol=0, atol=0)
    assert main(["export", src, "--to", "npz", "--out", str(tmp_path / "r.npz")]) == 0
    assert read_npz(tmp_path / "r.npz") == ref
    assert main(["export", src, "--to", "oem", "--out", str(tmp_path / "r.oem")]) == 0
    np.testing.assert_array_equal(read_oem(tmp_path / "r.oem").position_m,
                                  read_oem(transfer.out_dir / "chaser.oem").position_m)
    out = capsys.readouterr().out
    assert out.count("[export] wrote") == 3


def test_export_refuses_what_the_reference_does_not_hold(
    transfer: SolveOutcome, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An AEM of a transfer (no attitude of its own) is a one-line bad request (exit 2); a
    folder that no solve wrote is a one-line folder error (exit 4)."""
    assert main(["export", str(transfer.out_dir), "--to", "aem", "--out",
                 str(tmp_path / "x.aem")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("arpo export: error:") and "no attitude" in err and "\n" not in err
    assert main(["export", str(tmp_path), "--to", "csv", "--out", str(tmp_path / "x.csv")]) == 4
    assert "not a folder written by arpo solve" in capsys.readouterr().err


def test_manifest_records_the_kind_and_every_written_file(
    transfer: SolveOutcome, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The solve manifest says its kind and holds the size and SHA-256 of every file it
    lists; the folder is refused as the output folder of a closed-loop run (exit 4) and
    left as it was."""
    doc = read_manifest(transfer.out_dir / "manifest.json")
    assert doc["kind"] == "solve"
    listed = sorted(doc["files"].values())
    assert sorted(doc["checksums"]) == sorted(n for n in listed if n != "manifest.json")
    assert doc["checksums"] == file_records(transfer.out_dir, doc["checksums"])
    before = {p.name: p.stat().st_mtime_ns for p in transfer.out_dir.iterdir()}
    assert main(["nmpc", str(SCENARIOS / "docking_tumbling.toml"), "--out",
                 str(transfer.out_dir)]) == 4
    assert "holds the output of arpo solve" in capsys.readouterr().err
    assert {p.name: p.stat().st_mtime_ns for p in transfer.out_dir.iterdir()} == before


# ------------------------------------------------------------------------------ failures
def test_infeasible_thrust_fails_cleanly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """0.05 N per axis for 150 kg over 2400 s cannot deliver the ~1.6 m/s the transfer
    needs (at most 0.05 sqrt(3) / 150 x 2400 = 1.39 m/s), yet passes the cheap CW
    reachability pre-check (which bounds the position reach, not the delta-v): exit 3
    (solver failure), ONE report line naming the solver status, the violated constraint
    groups and a hint, on stderr as the error line too; no traceback; manifest.json records
    the failure; no reference (an old one in the folder is removed first)."""
    text = (SCENARIOS / "cw_transfer.toml").read_text()
    text = text.replace("thrust_max_N = 0.3 ", "thrust_max_N = 0.05")
    assert "thrust_max_N = 0.05" in text
    bad = tmp_path / "weak.toml"
    bad.write_text(text)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "reference.npz").write_bytes(b"stale")
    assert main(["solve", str(bad), "--out", str(out_dir), "--no-plots"]) == 3
    cap = capsys.readouterr()
    assert "Traceback" not in cap.out + cap.err
    err = cap.err.splitlines()
    assert len(err) == 1 and err[0].startswith("arpo solve: error: the solve failed: ")
    assert "manifest.json" in err[0]
    failed = [ln for ln in cap.out.splitlines() if ln.startswith("[solve] FAILED")]
    assert len(failed) == 1
    line = failed[0]
    assert "Infeasible_Problem_Detected" in line or "Maximum_Iterations" in line
    assert "constraint group '" in line and "rendezvous" in line
    assert "raise the actuator limits" in line.lower() or "iteration limit" in line.lower()
    # the user-changeable limit the last iterate presses against is named
    assert "at the last iterate [actuators] thrust_max_N binds (at its limit on " in line
    assert sorted(p.name for p in out_dir.iterdir()) in (["manifest.json"],
                                                         ["manifest.json", "solver.log"])
    doc = json.loads((out_dir / "manifest.json").read_text())
    assert type(doc["solver_output"]["warnings"]) is int
    assert doc["success"] is False and doc["failure"] == line.split(": ", 1)[1]
    assert doc["solver_stats"][0]["success"] is False


def test_bad_scenario_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Load-time errors reach the command line as one line naming the key (exit 2); the
    ``--N`` override is refused naming the option, with the file's range."""
    text = (SCENARIOS / "docking_tumbling.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("half_angle_deg = 20.0", "half_angle_deg = 95.0"))
    assert main(["solve", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[approach_cone] half_angle_deg = 95.0 deg" in err
    assert main(["solve", str(SCENARIOS / "docking_tumbling.toml"), "--N", "0"]) == 2
    assert "--N 0: expected an integer in [1, 10000]" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_one_line_per_phase_reports_figures(transfer: SolveOutcome) -> None:
    """The progress lines carry the timings, iterations, cost and the worst margins."""
    lines = transfer.manifest["_lines"]
    assert " s" in lines[0] and "iterations" in lines[1] and "cost" in lines[1]
    assert "thrust" in lines[2] and "terminal position" in lines[2] and "PASS" in lines[2]
    assert "knots" in lines[3]
    assert math.isfinite(float(lines[1].split("cost ")[1].split()[0]))
