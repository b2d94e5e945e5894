"""Closed-loop docking missions from the shipped scenario (guidance.apps.missions): ``arpo nmpc``
(the NMPC on the truth plant) and ``arpo track`` (OCP reference + SE(3) tracker), their
metrics against the log, the plots, the command line and the ``[closed_loop]`` checks."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.batched import quat_to_rot
from dynamics.errors import ScenarioError
from dynamics.gravity import GravityModel
from guidance.apps.cli import main
from guidance.apps.missions.plots import PLOT_NAMES, plot_mission
from guidance.apps.missions.run import (
    COUNT_METRICS,
    METRIC_KEYS,
    MissionOutcome,
    build_plant,
    run_closed_loop_scenario,
)
from guidance.apps.missions.track import (
    dead_band_force,
    reconstruct_inertial_state,
    target_hold_sample,
)
from guidance.control.base import ControlStatus
from guidance.navigation.estimator import COLUMNS
from guidance.plant import SensorModel
from guidance.reference.trajectory import TargetOrbit
from guidance.scenario import Scenario, load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config, with_closed_loop_values
from guidance.sim.log import load_log
from guidance.sim.status import TerminationStatus, code_of

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "docking_tumbling.toml"

#: Keys the Monte-Carlo campaign summary relies on.
REQUIRED_METRICS = (
    "delta_v_m_s", "time_to_dock_s", "docked", "terminal_position_error_m",
    "terminal_velocity_error_m_s", "terminal_attitude_error_deg", "terminal_rate_error_deg_s",
    "solve_time_mean_s", "solve_time_median_s", "solve_time_p95_s", "solve_time_max_s",
    "fallback_count", "min_keep_out_margin_m",
)  # fmt: skip


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def nmpc_run(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> MissionOutcome:
    out = tmp_path_factory.mktemp("nmpc_run")
    return run_closed_loop_scenario(scenario, out, "nmpc", progress=False)


def _with(scenario: Scenario, **tables: dict[str, Any]) -> Scenario:
    raw = copy.deepcopy(scenario.raw)
    for name, values in tables.items():
        node = raw.setdefault("closed_loop", {})
        if name != "closed_loop":
            node = node.setdefault(name, {})
        node.update(values)
    return scenario_from_dict(raw, "s.toml")


def _corridor_violations(x_truth: np.ndarray, scenario: Scenario, half_angle_deg: float) -> int:
    """Rows where the chaser CM is inside the keep-out sphere and outside the corridor,
    derived from the INERTIAL truth states (target body frame ``r = R_t^T (b_c - b_t)``,
    no LVLH involved), independently of the safety monitor."""
    spec: Any = scenario.spec
    radius = float(np.max(spec.constraints.keep_out.semi_axes_m))
    apex = np.asarray(spec.target_port.position_m)
    axis = np.asarray(spec.target_port.axis)
    bad = 0
    for row in x_truth:
        if not np.all(np.isfinite(row)):
            continue
        R_t = quat_to_rot(row[16:20] / np.linalg.norm(row[16:20]))
        r = R_t.T @ (row[0:3] - row[13:16])
        d = r - apex
        inside = d @ axis >= np.linalg.norm(d) * math.cos(math.radians(half_angle_deg))
        bad += int(np.linalg.norm(r) < radius and not inside)
    return bad


# ----------------------------------------------------------------------------- nmpc
def test_shipped_scenario_docks_under_arpo_nmpc(nmpc_run: MissionOutcome,
                                                scenario: Scenario) -> None:  # fmt: skip
    """The headline: the shipped scenario (200 kg chaser 61 m out, target tumbling at
    2.3 deg/s about an off-principal axis, 5 N / 0.5 N m per axis, sensor noise 1 cm /
    1 mm/s / 1 mrad / 1e-4 rad/s, 5 % mass and 5-7 % inertia mismatch of both bodies)
    docks under the RTI NMPC on the truth plant (two-body + J2 + full-body gravity,
    equations.md §2-3): every [closed_loop.success] limit holds on the TRUE port errors
    at the end, and the chaser's CM never enters the 8 m keep-out sphere outside the
    30 deg corridor (re-derived from the inertial truth). The controller flies on the
    navigation EKF's estimate ([navigation] mode = "ekf"). Measured: docked at 231 s, port
    error 2.2 cm, 6.6 mm/s, 0.74 deg, delta-v 4.47 m/s (on ideal knowledge: 228 s,
    1.5 cm, 8.1 mm/s, 0.14 deg, 4.41 m/s), RTI step median ~15-40 ms."""
    r = nmpc_run.result
    assert r.status is TerminationStatus.DOCKED, r.reason
    crit = closed_loop_config(scenario).success
    e = r.final_errors
    assert e is not None
    assert e.position_error_m <= crit.max_position_error_m
    assert e.relative_speed_m_s <= crit.max_relative_speed_m_s
    assert e.axis_misalignment_rad <= crit.max_axis_misalignment_rad
    assert abs(e.roll_error_rad) <= crit.max_roll_error_rad
    assert e.angular_rate_rad_s <= crit.max_angular_rate_rad_s
    assert _corridor_violations(r.log["x_truth"], scenario, 30.0) == 0
    assert r.t_end < 400.0
    assert 0.5 < r.delta_v_m_s < 10.0
    assert nmpc_run.exit_code == 0


def test_metrics_are_consistent_with_the_log(nmpc_run: MissionOutcome,
                                             scenario: Scenario) -> None:  # fmt: skip
    """Every metric the campaign summary uses is present and a float, and each one is
    recomputed from the logged rows: delta-v = sum |phi_applied| dt / m_true (the
    impulse actually delivered, thesis eq. 3 integrated), the docking time, the terminal
    port errors of the last row, the solve-time statistics of the controller-time column,
    the fallback count from the status column, and the keep-out margin from the TRUE
    relative positions (equations.md §0 frames)."""
    m = nmpc_run.metrics()
    for key in (*REQUIRED_METRICS, *METRIC_KEYS):
        kind = int if key in COUNT_METRICS else float
        assert key in m and type(m[key]) is kind, key  # counts are integers in the JSON
    log = nmpc_run.result.log
    rows = log.commanded_rows
    dt = nmpc_run.result.sample_time
    mass = float(scenario.spec.chaser.mass_kg)  # type: ignore[union-attr]
    dv = float(np.sum(np.linalg.norm(log["u_applied"][rows, 0:3], axis=1)) * dt / mass)
    assert m["delta_v_m_s"] == pytest.approx(dv, rel=1e-12)
    assert m["docked"] == 1.0
    assert m["time_to_dock_s"] == pytest.approx(float(log["t_s"][-1]))
    assert m["terminal_position_error_m"] == pytest.approx(log.column("dock.position_error_m")[-1])
    assert m["terminal_velocity_error_m_s"] == pytest.approx(
        log.column("dock.relative_speed_m_s")[-1])
    assert m["terminal_rate_error_deg_s"] == pytest.approx(
        math.degrees(log.column("dock.angular_rate_rad_s")[-1]))
    # the full docking-attitude error is at least the axis misalignment (a rotation moves
    # a unit vector by at most its angle)
    assert m["terminal_attitude_error_deg"] >= m["terminal_axis_misalignment_deg"] - 1e-9
    ct = log["time_controller_s"][rows]
    assert m["solve_time_median_s"] == pytest.approx(float(np.median(ct)))
    assert m["solve_time_p95_s"] == pytest.approx(float(np.percentile(ct, 95.0)))
    assert m["solve_time_max_s"] == pytest.approx(float(np.max(ct)))
    assert m["solve_time_mean_s"] == pytest.approx(float(np.mean(ct)))
    fb = np.isin(log["controller_status"][rows], [code_of(ControlStatus.FALLBACK_SAFE),
                                                  code_of(ControlStatus.FALLBACK_SHIFTED_PLAN)])
    assert m["fallback_count"] == float(np.sum(fb))
    rel = log["rel_truth"]
    cfg = closed_loop_config(scenario)
    assert cfg.safety is not None and cfg.safety.approach_cone is not None
    radius = cfg.safety.keep_out_radius_m
    assert radius == 8.0
    margins = [np.linalg.norm(row[0:3]) - radius for row in rel
               if not cfg.safety.approach_cone.contains(quat_to_rot(row[10:14]).T @ row[0:3])]
    assert m["min_keep_out_margin_m"] == pytest.approx(min(margins))
    assert m["min_keep_out_margin_m"] > 0.0


def test_run_folder_holds_the_log_summary_and_plots(nmpc_run: MissionOutcome) -> None:
    """The run folder is a closed-loop log folder (``load_log`` reads back the same rows),
    ``summary.json`` carries the same metrics, and the four plots are PNG files."""
    out = nmpc_run.out_dir
    assert out is not None
    for name in ("steps.csv", "events.jsonl", "snapshot.npz", "manifest.json", "summary.json"):
        assert (out / name).is_file(), name
    log = load_log(out)
    assert np.array_equal(log.rows, nmpc_run.result.log.rows, equal_nan=True)
    assert log.manifest is not None and log.manifest["status"] == "docked"
    assert log.manifest["metadata"]["mode"] == "nmpc"
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert doc["status"] == "docked" and doc["seed"] == 3
    for key in REQUIRED_METRICS:
        if key != "time_to_dock_s" or nmpc_run.docked:
            assert doc["metrics"][key] == pytest.approx(nmpc_run.metrics()[key]), key
    pngs = plot_mission(nmpc_run)
    assert set(pngs) == set(PLOT_NAMES) | {"navigation"}  # the shipped run flies on the EKF
    for p in pngs.values():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_seed_overrides_the_sensor_noise_and_memory_runs_write_nothing(
    scenario: Scenario, tmp_path: Path
) -> None:
    """``seed`` replaces [closed_loop.sensors] seed: with ideal knowledge
    (``[navigation] mode = "ideal"``) the first logged measurement error is exactly the
    first draws of a generator with that seed (SensorModel: position noise = sigma
    n[0:3]); ``out_dir=None`` logs in memory and writes no file."""
    raw = copy.deepcopy(scenario.raw)
    raw["navigation"]["mode"] = "ideal"
    out = run_closed_loop_scenario(scenario_from_dict(raw, "s.toml"), None, "nmpc", seed=11,
                                   progress=False, t_final_s=3.0)  # fmt: skip
    assert out.navigation is None
    assert out.out_dir is None and out.files == {}
    assert out.config.sensors.seed == 11
    log = out.result.log
    err = log["meas"][0, 0:3] - log["rel_truth"][0, 0:3]
    n = np.random.default_rng(11).standard_normal(18)
    assert np.allclose(err, 0.01 * n[0:3], atol=1e-12)
    assert out.result.status is TerminationStatus.TIMED_OUT
    assert math.isnan(out.metrics()["time_to_dock_s"]) and out.metrics()["docked"] == 0.0
    assert out.exit_code == 1


def test_shipped_run_flies_on_the_ekf_estimate(nmpc_run: MissionOutcome) -> None:
    """The shipped docking runs on the navigation estimate: what the controller was fed
    (the logged measurement) is the EKF's state, not the truth plus white noise; the filter
    stayed consistent over the approach (mean NEES within a factor 2 of its 18 dof, mean NIS
    of the accepted pose updates within 30 % of 6; Bar-Shalom et al. 2001 §5.4, with the
    5 % mass and inertia mismatch as process noise), every injected outlier and nothing
    else was gated out, and at docking the estimate is within 3 cm / 1 deg / 0.2 deg/s of
    the truth. ``navigation.csv`` has one row per logged sample and ``summary.json`` the
    same figures. Measured: NEES 10.8, NIS 5.01, 3 of 3 outliers rejected, final errors
    0.39 cm, 0.31 deg, 0.046 deg/s."""
    nav = nmpc_run.navigation
    assert nav is not None and nmpc_run.out_dir is not None
    s = nav.summary()
    assert 9.0 <= s["nees_mean"] <= 36.0 and abs(s["nis_mean"] / 6.0 - 1.0) < 0.3
    assert s["updates_rejected"] == s["sensor_outliers_injected"]
    assert s["final_position_error_m"] < 0.03
    assert s["final_target_attitude_error_deg"] < 1.0
    assert s["final_target_rate_error_deg_s"] < 0.2
    log = nmpc_run.result.log
    meas, truth = log["meas"], log["rel_truth"]
    tab = nav.table()
    k = tab[:, 0].astype(int)
    assert np.allclose(meas[k, 0:3] - truth[k, 0:3],
                       -tab[:, [COLUMNS.index(f"err_rho_{a}") for a in "xyz"]], atol=1e-9)
    csv = np.loadtxt(nmpc_run.out_dir / "navigation.csv", delimiter=",", skiprows=1)
    assert csv.shape == tab.shape and np.allclose(csv, tab, rtol=1e-8, equal_nan=True)
    doc = json.loads((nmpc_run.out_dir / "summary.json").read_text(encoding="utf-8"))
    assert doc["navigation"]["updates_rejected"] == s["updates_rejected"]
    assert doc["navigation"]["nees_mean"] == pytest.approx(s["nees_mean"])


# ----------------------------------------------------------------------------- track
def test_state_reconstruction_matches_the_truth_on_a_keplerian_target(scenario: Scenario) -> None:
    """The tracker's inertial state rebuilt from the relative measurement and the target's
    Keplerian orbit (transport theorem, b = r_t + C rho, v = v_t + C (rho' + w x rho);
    equations.md §0 LVLH) equals the plant's true chaser state when the truth target IS
    Keplerian (point-mass gravity, perfect sensor), after 60 s of free drift: position to
    1 mm (of 6.8e6 m), velocity to 1e-6 m/s, attitude exactly up to round-off; and the
    docked-hold reference is kinematically consistent, b_r' = R_r nu_r (thesis eq. 8), by
    central differences of the rigid attachment to the target."""
    sc = with_closed_loop_values(scenario, {"truth_gravity": "point_mass"})
    cfg = closed_loop_config(sc)
    cfg = dataclasses.replace(cfg, sensors=SensorModel())
    plant = build_plant(cfg, sc)
    assert plant.config.gravity is GravityModel.POINT_MASS
    for _ in range(60):
        plant.step(np.zeros(6), 1.0)
    orbit = TargetOrbit(sc.orbit_elements)  # type: ignore[arg-type]
    m = plant.measure()
    x, tgt = reconstruct_inertial_state(m, orbit)
    true = plant.state.chaser
    assert np.linalg.norm(x[0:3] - true.b) < 1e-3
    R = quat_to_rot(x[3:7])
    assert np.linalg.norm(R @ x[7:10] - true.v) < 1e-6
    assert np.allclose(R, true.R, atol=1e-9)
    assert np.allclose(x[10:13], true.Om)
    assert np.linalg.norm(tgt[0:3] - plant.state.target.b) < 1e-3
    pc, pt = cfg.ports
    target = sc.spec.target  # type: ignore[union-attr]
    h = 0.05
    s0 = target_hold_sample(m, orbit, target, pc, pt)
    plant.step(np.zeros(6), h)
    sp = target_hold_sample(plant.measure(), orbit, target, pc, pt)
    # trapezoidal differences over [t, t + h]: b_r' = R_r nu_r and
    # (R_r nu_r)' = R_r (nu_r' + Om_r x nu_r) (thesis eqs. 7-8)
    fd = (sp.b_r - s0.b_r) / h
    mid = 0.5 * (s0.R_r @ s0.nu_r + sp.R_r @ sp.nu_r)
    assert np.linalg.norm(fd - mid) < 1e-4
    acc = [s.R_r @ (s.nu_r_dot + np.cross(s.Om_r, s.nu_r)) for s in (s0, sp)]
    fd_v = (sp.R_r @ sp.nu_r - s0.R_r @ s0.nu_r) / h
    assert np.linalg.norm(fd_v - 0.5 * (acc[0] + acc[1])) < 1e-4
    fd_R = s0.R_r.T @ (sp.R_r - s0.R_r) / h  # ~ Om_r^ (R_r' = R_r Om_r^)
    Om_fd = 0.5 * np.array([fd_R[2, 1] - fd_R[1, 2], fd_R[0, 2] - fd_R[2, 0],
                            fd_R[1, 0] - fd_R[0, 1]])
    assert np.linalg.norm(Om_fd - 0.5 * (s0.Om_r + sp.Om_r)) < 1e-5


@pytest.fixture(scope="module")
def track_run(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> MissionOutcome:
    """``arpo track --compare-optimal`` on the shipped scenario (its minimum-fuel plan in
    200 s, 0.5 N dead band), the plan and the reference OCP on N = 20 intervals (not 40) to
    keep the test short."""
    out = tmp_path_factory.mktemp("track_run") / "track"
    raw = copy.deepcopy(scenario.raw)
    raw["discretisation"]["N"] = 20
    sc = with_closed_loop_values(scenario_from_dict(raw, "s.toml"), {"optimal_N": 20})
    return run_closed_loop_scenario(sc, out, "track", progress=False, compare_optimal=True)


@pytest.mark.slow
def test_shipped_scenario_docks_under_arpo_track(track_run: MissionOutcome) -> None:
    """``arpo track``: the scenario's plan (the Euclidean minimum-fuel docking in 200 s,
    on 80 % of the actuator limits), its reference tracked by the SE(3) tracker (thesis
    Table 3, rates 0.3 / 0.5 1/s) on the state rebuilt from the noisy relative
    measurement, then the docked hold on the measured target: the TRUE port errors meet
    every success criterion (dwell 3 s) with the same noise and mismatch as the NMPC, no
    keep-out violation outside the corridor. Measured (N = 40): docked at 201 s, delta-v
    1.50 m/s; the minimum-time plan (T = 114 s) docked at 117 s with 3.96 m/s."""
    out, scenario = track_run, track_run.scenario
    r = out.result
    assert r.status is TerminationStatus.DOCKED, r.reason
    crit = out.config.success
    e = r.final_errors
    assert e is not None
    assert e.position_error_m <= crit.max_position_error_m
    assert e.relative_speed_m_s <= crit.max_relative_speed_m_s
    assert e.axis_misalignment_rad <= crit.max_axis_misalignment_rad
    assert _corridor_violations(r.log["x_truth"], scenario, 30.0) == 0
    m = out.metrics()
    assert all(type(m[k]) is (int if k in COUNT_METRICS else float) for k in REQUIRED_METRICS)
    assert m["fallback_count"] == 0.0 and m["min_keep_out_margin_m"] > 0.0
    # the tracker followed the reference: its own position error stayed below 10 cm
    trk = r.log.stat("tracking_position_error_m")
    assert np.nanmax(trk[5:]) < 0.10
    # the plan docks at its fixed time; the docked hold takes over only past its end
    assert out.reference is not None
    ref_end = float(out.reference.t_span[1])
    assert ref_end == pytest.approx(200.0)
    ended = any("reference ended" in ev["message"] for ev in r.log.events)
    assert ended == (r.t_end > ref_end + 1e-9) and r.t_end < ref_end + 20.0
    assert out.out_dir is not None and (out.out_dir / "summary.json").is_file()


def test_propellant_aware_track_spends_under_half_the_nmpc_delta_v(
        nmpc_run: MissionOutcome, track_run: MissionOutcome) -> None:  # fmt: skip
    """Same start, tumble, noise (seed 3) and mismatch: the least-squares NMPC tracks a
    hold point and a glide slope and knows nothing of propellant (measured 4.41 m/s in
    228 s); the minimum-fuel plan followed by the SE(3) tracker with the dead band
    (1.50 m/s in 201 s at N = 40) docks no later and on less than half of its delta-v."""
    assert nmpc_run.docked and track_run.docked, (nmpc_run.result.reason,
                                                  track_run.result.reason)  # fmt: skip
    mn, mt = nmpc_run.metrics(), track_run.metrics()
    assert mt["delta_v_m_s"] < 0.5 * mn["delta_v_m_s"]
    assert mt["time_to_dock_s"] <= 1.1 * mn["time_to_dock_s"]


def test_optimality_gap_is_reported_in_summary_json(track_run: MissionOutcome) -> None:
    """``compare_optimal``: the open-loop minimum-fuel docking from the same start in the
    achieved docking time; its reported delta-v (the NLP's fuel slack, integrated) equals
    ``sum_k h |F_k| / m`` of its own controls, the closed loop cannot beat it by more than
    its finer (1 s) control grid allows, and summary.json carries the figure and the
    ratio. Measured: 1.50 / 1.34 m/s = 1.12 at N = 40."""
    opt = track_run.optimal
    assert opt is not None and track_run.docked
    m = track_run.metrics()
    assert opt.N == 20 and opt.docking_time_s == pytest.approx(m["time_to_dock_s"])
    U = np.asarray(opt.result.U)[:, 0:3]
    h = opt.docking_time_s / U.shape[0]
    dv_controls = float(np.sum(np.linalg.norm(U, axis=1))) * h / opt.mass_kg
    assert opt.delta_v_m_s == pytest.approx(dv_controls, rel=1e-4)
    assert opt.delta_v_controls_m_s == pytest.approx(dv_controls, rel=1e-12)
    assert opt.mass_kg == track_run.scenario.spec.chaser.mass_kg  # type: ignore[attr-defined]
    ratio = m["delta_v_m_s"] / opt.delta_v_m_s
    assert 0.95 < ratio < 1.6
    assert track_run.out_dir is not None
    doc = json.loads((track_run.out_dir / "summary.json").read_text())
    assert doc["metrics"]["optimal_delta_v_m_s"] == pytest.approx(opt.delta_v_m_s)
    assert doc["metrics"]["delta_v_ratio_to_optimal"] == pytest.approx(ratio)
    assert doc["optimal_reference"]["N"] == 20
    assert "x the open-loop minimum fuel" in track_run.summary_text()


def test_dead_band_force_shrinks_only_the_feedback() -> None:
    """``F_ff + e max(0, 1 - b/|e|)``: a feedback below the band leaves the feed-forward
    exactly, a larger one keeps its direction and loses the band from its magnitude."""
    ff = np.array([0.2, -0.1, 0.05])
    assert np.array_equal(dead_band_force(ff + [0.1, 0.1, 0.0], ff, 0.3), ff)
    e = np.array([0.0, 3.0, 4.0])
    out = dead_band_force(ff + e, ff, 1.0)
    assert np.linalg.norm(out - ff) == pytest.approx(4.0)
    assert np.allclose((out - ff) / 4.0, e / 5.0)
    assert np.array_equal(dead_band_force(ff + e, ff, 0.0), ff + e)


# ----------------------------------------------------------------------------- CLI
def test_cli_summary_and_exit_status(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``arpo nmpc`` with a 20 s limit cannot dock from 61 m: exit 1 and the summary block
    (status, errors with their limits, delta-v, solve times, fallbacks); the run folder
    holds the log and the summary, and no plot of an earlier run in the same folder."""
    out = tmp_path / "cli"
    out.mkdir()
    (out / "trajectory.png").write_bytes(b"stale plot of an earlier run")
    rc = main(["nmpc", str(SCENARIO), "--out", str(out), "--duration", "20", "--seed", "5",
               "--no-plots", "--no-progress", "--compare-optimal"])  # fmt: skip
    assert rc == 1
    text = capsys.readouterr().out
    assert "optimality gap: not docked" in text  # no docking time to compare at
    assert "[summary] docking_tumbling, mode nmpc: NOT DOCKED (timed_out)" in text
    for label in ("port error", "(limit 5 cm)", "delta-v", "solve time", "median", "p95",
                  "fallbacks", "keep-out margin"):  # fmt: skip
        assert label in text, label
    assert (out / "steps.csv").is_file() and (out / "summary.json").is_file()
    assert not (out / "trajectory.png").exists()  # removed: --no-plots writes none
    assert json.loads((out / "summary.json").read_text())["seed"] == 5


def test_cli_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bad input is one error line and exit 2: a negative duration, a bad [closed_loop]
    value (the key is named) and a slew scenario (closed loops need a docking one)."""
    assert main(["nmpc", str(SCENARIO), "--out", str(tmp_path / "a"), "--duration", "-5",
                 "--no-plots"]) == 2  # fmt: skip
    assert "--duration -5.0: expected a finite number in (0, " in capsys.readouterr().err
    text = SCENARIO.read_text(encoding="utf-8").replace("position_sigma_m = 0.01",
                                                        "position_sigma_m = -0.01")
    bad = tmp_path / "bad.toml"
    bad.write_text(text, encoding="utf-8")
    assert main(["track", str(bad), "--out", str(tmp_path / "b"), "--no-plots"]) == 2
    assert "[closed_loop.sensors] position_sigma_m[0] = -0.01" in capsys.readouterr().err
    slew = ROOT / "scenarios" / "min_time_slew.toml"
    assert main(["nmpc", str(slew), "--out", str(tmp_path / "c"), "--no-plots"]) == 2
    assert "need a docking scenario" in capsys.readouterr().err


# ----------------------------------------------------------------------------- schema
@pytest.mark.parametrize(
    ("tables", "match"),
    [
        ({"sensors": {"position_sigma_m": [0.01, -1.0, 0.0]}},
         r"\[closed_loop.sensors\] position_sigma_m\[1\] = -1.0 m is out of range"),
        ({"nmpc": {"mode": "rtj"}}, r"\[closed_loop.nmpc\] mode = 'rtj' .*did you mean 'rti'"),
        ({"nmpc": {"hold_standoff_m": 3.0}},
         r"\[closed_loop.nmpc\] hold_standoff_m = 3 m puts the hold point inside the keep-out"),
        ({"actuators": {"min_impulse_bit_Ns": 8.0}},
         r"\[closed_loop.actuators\] min_impulse_bit_Ns: dt = 1 s is shorter than the minimum"),
        ({"safety": {"max_range_m": 40.0}},
         r"\[closed_loop.safety\] max_range_m = 40 m is not beyond the initial separation"),
        ({"closed_loop": {"sample_time_s": 5.0, "duration_s": 2.0}},
         r"\[closed_loop\] sample_time_s = 5 s is longer than duration_s = 2 s"),
        ({"success": {"max_postion_error_m": 0.1}},
         r"\[closed_loop.success\]: unknown key 'max_postion_error_m'; did you mean "
         r"'max_position_error_m'"),
        ({"mismatch": {"chaser_inertia_factor": [0.1, 0.1, 5.0]}},
         r"\[closed_loop.mismatch\]: .*impossible inertia"),
        ({"track": {"ocp_limit_fraction": 1.5}},
         r"\[closed_loop.track\] ocp_limit_fraction = 1.5 is out of range: valid \(0, 1\]"),
        ({"track": {"dead_band_N": -0.1}},
         r"\[closed_loop.track\] dead_band_N = -0.1 N is out of range"),
        ({"track": {"minimum_fuel_time_s": 0.0}},
         r"\[closed_loop.track\] minimum_fuel_time_s = 0.0 s is out of range: valid \(0, "),
        ({"closed_loop": {"optimal_N": 1}}, r"\[closed_loop\] optimal_N = 1 is out of range"),
    ],
)  # fmt: skip
def test_bad_closed_loop_values_are_rejected_with_the_key(
    scenario: Scenario, tables: dict[str, dict[str, Any]], match: str
) -> None:
    """Each bad [closed_loop] value is one ScenarioError naming the file and the key
    (the schema's ranges and choices, and the cross-checks: a hold point inside the
    keep-out zone, a minimum impulse bit longer than a sample at the thrust limit
    (5 N x 1 s < 8 N s), a range limit inside the starting distance, an inertia that
    breaks the triangle inequality)."""
    with pytest.raises(ScenarioError, match=f"s.toml: {match}"):
        closed_loop_config(_with(scenario, **tables))


def test_unknown_closed_loop_table_and_defaults(scenario: Scenario) -> None:
    """A misspelt sub-table is refused with the closest name; without [closed_loop] every
    key takes its documented default (perfect sensor, no mismatch, RTI N = 40, automatic
    hold point just outside the inflated keep-out: CM at >= 1.1 x 8.24 m)."""
    raw = copy.deepcopy(scenario.raw)
    raw["closed_loop"]["sensor"] = {"position_sigma_m": 0.1}
    with pytest.raises(ScenarioError, match=r"unknown table 'sensor'; did you mean "
                                            r"\[closed_loop.sensors\]"):  # fmt: skip
        closed_loop_config(scenario_from_dict(raw, "s.toml"))
    raw = copy.deepcopy(scenario.raw)
    del raw["closed_loop"]
    cfg = closed_loop_config(scenario_from_dict(raw, "s.toml"))
    assert cfg.sensors.is_perfect and cfg.mismatch.chaser_mass_factor == 1.0
    assert cfg.nmpc.config.N == 40 and cfg.nmpc.config.mode.value == "rti"
    assert cfg.sample_time_s == 1.0 and cfg.duration_s == 600.0
    # hold CM = target port (1.5 m) + standoff + chaser port (0.8 m), along +y of the target
    cm = 1.5 + cfg.nmpc.plan.hold_standoff_m + 0.8
    assert cm >= 1.1 * 8.0 * 1.03 and cm - 0.1 < 1.1 * 8.0 * 1.03
    with pytest.raises(ScenarioError, match="mode = 'warp' is not a closed-loop mode"):
        run_closed_loop_scenario(scenario, None, "warp", progress=False)
