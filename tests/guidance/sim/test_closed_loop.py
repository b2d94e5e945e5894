"""Tests of the sampled closed loop (guidance.sim): PD regulation against the truth
plant (convergence, the designed second-order response, delta-v and trajectory re-derived
from the log), the guard (NaN, exceptions, dropouts never reach the plant), the
incremental log surviving SIGKILL and KeyboardInterrupt, termination statuses, and bad
input."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.batched import quat_mul, quat_to_rot, rot_to_quat
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.gravity import EARTH
from dynamics.rigid_body import RigidBodyParams
from guidance.control.base import (
    ControlDecision,
    ControlStatus,
    ZeroController,
    measurement_from_vector,
    measurement_vector,
)
from guidance.control.pd import HoldFrame, HoldPose, PDGains, PDRegulator, docking_hold_pose
from guidance.io.export.manifest import read_manifest
from guidance.plant import (
    ActuatorModel,
    DockingErrors,
    DockingPort,
    InitialConditions,
    ModelMismatch,
    RelativeState,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)
from guidance.sim.log import COLUMNS, load_log, read_events, read_snapshot, read_steps_csv
from guidance.sim.loop import DockingChecks, PlantInputs, TruthPlantAdapter, run_closed_loop
from guidance.sim.options import GuardOptions, GuardPolicy, RecordOptions
from guidance.sim.progress import LineProgress, ProgressInfo
from guidance.sim.runner import ClosedLoopRun
from guidance.sim.safety import ApproachCone, SafetyMonitor
from guidance.sim.schedule import Schedule
from guidance.sim.status import CommandSource, GuardCause, TerminationStatus, code_of
from guidance.sim.success import DockingSuccessCriteria, SuccessMonitor

REPO = Path(__file__).resolve().parents[3]
CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
ALT = 500e3
N_MEAN = EARTH.mean_motion(EARTH.radius + ALT)
ORBIT = circular_orbit(ALT, math.radians(51.6))
#: Target holding LVLH (body = LVLH axes, rotating at the orbit rate: a gravity-gradient
#: equilibrium for principal axes along LVLH).
LVLH_RATE = (0.0, 0.0, N_MEAN)
PORT_C = DockingPort((0.8, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), "chaser port")
PORT_T = DockingPort((0.0, -1.5, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), "target port")
GAINS = PDGains(0.1, 1.0, 0.3, 1.0)
HOLD = np.array([0.0, -30.0, 0.0])


def _hold_ic() -> InitialConditions:
    return InitialConditions(ORBIT, (10.0, -50.0, 5.0), (0.05, 0.02, -0.01),
                             target_rate_body_rad_s=LVLH_RATE)


def _plant(ic: InitialConditions, **cfg: Any) -> TruthPlant:
    return TruthPlant(TruthPlantConfig(CHASER, TARGET, **cfg), ic)


def _hold_pd(plant: TruthPlant, sample_time: float | None = None) -> PDRegulator:
    return PDRegulator(plant.controller_params().chaser, HoldPose(HOLD), GAINS, N_MEAN,
                       sample_time)


def _docking_ic() -> InitialConditions:
    """3 m out on the target port axis, 0.36 m off it, 0.1 rad attitude error."""
    stand = docking_hold_pose(PORT_C, PORT_T, 3.0)
    q0 = quat_mul(stand.q_wxyz, np.array([math.cos(0.05), 0.0, math.sin(0.05), 0.0]))
    return InitialConditions(ORBIT, stand.position_m + np.array([0.3, 0.0, -0.2]),
                             (0.0, 0.0, 0.0), q0, target_rate_body_rad_s=LVLH_RATE)


CRITERIA = DockingSuccessCriteria(0.02, 0.01, math.radians(1.0), math.radians(1.0),
                                  math.radians(0.1), dwell_time_s=5.0)
SAFETY = SafetyMonitor(10.0, ApproachCone.from_port(PORT_T, math.radians(30.0)))
QUIET = RecordOptions(progress=False)


# --------------------------------------------------------------------------- regulation


def test_pd_hold_converges_and_log_reproduces_delta_v_and_trajectory(tmp_path: Path) -> None:
    """PD + Clohessy-Wiltshire compensation (equations.md §4) with a 5 % mass / inertia
    mismatch and 3 N per-axis saturation drives the chaser from (10, -50, 5) m to the V-bar
    hold point (0, -30, 0) m. From the log read back from disk: delta-v recomputed as
    sum |phi_applied| dt / m equals the loop's; re-propagating a fresh plant (ideal
    actuators) with the logged applied commands reproduces the logged truth exactly."""
    ic = _hold_ic()
    plant = _plant(ic, actuators=ActuatorModel(force_max_N=3.0),
                   mismatch=ModelMismatch(1.05, 0.95))
    res = run_closed_loop(plant, _hold_pd(plant), 500.0, 1.0,
                          record=RecordOptions(tmp_path / "run", progress=False))
    assert res.status is TerminationStatus.TIMED_OUT
    assert res.steps == 500 and res.t_end == pytest.approx(500.0)
    rel = plant.relative_state()
    # residual ~1e-5 m: the differential J2 acceleration (~2e-7 m/s^2 over 30 m) / K_p
    assert np.linalg.norm(rel.rho - HOLD) < 1e-4
    assert np.linalg.norm(rel.rho_dot) < 1e-6
    q_ref = np.array([1.0, 0.0, 0.0, 0.0])
    assert np.linalg.norm(rot_to_quat(quat_to_rot(rel.q_chaser_to_lvlh)) - q_ref) < 1e-5

    log = load_log(tmp_path / "run")
    assert log.torn_lines == 0 and len(log) == 501
    assert np.array_equal(log.rows, res.log.rows, equal_nan=True)
    cmd = log.commanded_rows
    assert np.nansum(log["saturated"]) > 0  # the limit was active
    dv = float(np.sum(np.linalg.norm(log["u_applied"][cmd, 0:3], axis=1)) * 1.0
               / CHASER.mass_kg)
    dv_cmd = float(np.sum(np.linalg.norm(log["u_command"][cmd, 0:3], axis=1)) / CHASER.mass_kg)
    assert res.delta_v_m_s == pytest.approx(dv, rel=1e-12)
    assert log.manifest is not None
    assert log.manifest["delta_v_m_s"] == pytest.approx(dv, rel=1e-12)
    assert log.manifest["status"] == "timed_out"
    assert dv < dv_cmd  # saturation: less was applied than commanded

    twin = _plant(ic)
    X = log["x_truth"]
    assert np.array_equal(X[0], twin.state.x)
    worst = 0.0
    for k in np.flatnonzero(cmd):
        x = twin.step(log["u_applied"][k], 1.0).x
        worst = max(worst, float(np.max(np.abs(x - X[k + 1]))))
    assert worst == 0.0
    snap = read_snapshot(tmp_path / "run" / "snapshot.npz")
    assert np.array_equal(snap.rows, log.rows, equal_nan=True)


def test_pd_response_matches_critically_damped_design_first_order_in_dt() -> None:
    """With the true mass and the CW terms cancelled, the position error obeys
    e'' + 2 w e' + w^2 e = 0 (zeta = 1), i.e. e(t) = (e0 + (e0' + w e0) t) exp(-w t). The
    zero-order hold adds an O(dt) deviation: measured max|e - e_analytic| / |e0| is 1.7e-2
    at dt = 1 s and 4.1e-3 at dt = 0.25 s (ratio ~4: first order)."""
    w = GAINS.position_natural_frequency_rad_s
    dev = []
    for dt in (1.0, 0.25):
        plant = _plant(_hold_ic())
        res = run_closed_loop(plant, _hold_pd(plant), 120.0, dt, record=QUIET)
        t = res.log["t_s"][:, None]
        e = res.log["rel_truth"][:, 0:3] - HOLD
        e0, v0 = e[0], res.log["rel_truth"][0, 3:6]
        e_an = (e0 + (v0 + w * e0) * t) * np.exp(-w * t)
        dev.append(float(np.max(np.abs(e - e_an)) / np.linalg.norm(e0)))
    assert dev[1] < 6e-3
    assert 3.0 < dev[0] / dev[1] < 5.0


def test_docking_hold_pose_mates_the_ports_on_a_tumbling_target() -> None:
    """A chaser placed at docking_hold_pose (ports mated: p_c = p_t, a_c = -a_t, e_c = e_t)
    relative to a tumbling target has zero port errors by guidance.plant.ports (an
    independent computation), and the standoff pose puts the port 2 m out on the axis."""
    q_tl = np.array([0.8, 0.2, -0.4, 0.4])
    q_tl /= np.linalg.norm(q_tl)
    for standoff, expect in ((0.0, 0.0), (2.0, 2.0)):
        pose = docking_hold_pose(PORT_C, PORT_T, standoff)
        assert pose.frame is HoldFrame.TARGET_BODY
        ic = InitialConditions(ORBIT, quat_to_rot(q_tl) @ pose.position_m, (0.0, 0.0, 0.0),
                               quat_mul(q_tl, pose.q_wxyz), (0.0, 0.0, 0.0), q_tl,
                               (0.01, -0.02, 0.03))
        e = _plant(ic).docking_errors(PORT_C, PORT_T)
        assert e.position_error_m == pytest.approx(expect, abs=1e-9)
        if standoff:
            assert e.position_target_m == pytest.approx([0.0, -2.0, 0.0], abs=1e-9)
        assert e.axis_misalignment_rad < 1e-9 and abs(e.roll_error_rad) < 1e-9


# --------------------------------------------------------------------------- guard


class _FlakyController:
    """PD hold that returns NaN, raises, or returns garbage at scheduled samples
    (``k = t / 1 s``: it is not called during a dropout, so it cannot count calls)."""

    def __init__(self, inner: PDRegulator, nan_at: set[int], raise_at: set[int],
                 garbage_at: set[int]) -> None:
        self.inner = inner
        self.nan_at, self.raise_at, self.garbage_at = nan_at, raise_at, garbage_at
        self.sample_time: float | None = None

    def reset(self, t0: float, measurement: RelativeState) -> None:
        pass

    def step(self, t: float, measurement: RelativeState) -> Any:
        k = round(t)
        if k in self.raise_at:
            raise RuntimeError(f"solver blew up at k={k}")
        if k in self.garbage_at:
            return None
        d = self.inner.step(t, measurement)
        if k in self.nan_at:
            return ControlDecision(np.full(6, np.nan), ControlStatus.FALLBACK_SAFE,
                                   {"solve_time_s": 1e-3}, ("nan command",))
        return ControlDecision(d.u_body, d.status, {**d.stats, "solve_time_s": 2e-4})


class _SpyPlant(TruthPlant):
    """Records every command the plant receives."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.received: list[np.ndarray] = []

    def step(self, u_body: Any, dt: float, disturbance: Any = None) -> Any:
        self.received.append(np.array(u_body, dtype=float))
        return super().step(u_body, dt, disturbance)


@pytest.mark.parametrize("with_fallback", [True, False])
def test_guard_never_passes_nan_or_exceptions_to_the_plant(tmp_path: Path,
                                                           with_fallback: bool) -> None:
    """NaN commands, exceptions, non-decisions and NaN measurements (sensor dropout via the
    hook) never reach the plant: each is replaced by the fallback hold law (or zero command
    when there is none, or when the dropout also blinds the fallback), logged with its
    cause, counted in the manifest; the run completes."""
    nan_at, raise_at, garbage_at, dropout_at = {3, 10, 17}, {5, 12}, {8}, {14, 15}
    plant = _SpyPlant(TruthPlantConfig(CHASER, TARGET), _hold_ic())
    ctrl = _FlakyController(_hold_pd(plant), nan_at, raise_at, garbage_at)

    def hook(k: int, m: RelativeState) -> RelativeState:
        if k in dropout_at:
            v = measurement_vector(m)
            v[0:3] = np.nan
            return measurement_from_vector(m.t, v)
        return m

    fb = _hold_pd(plant) if with_fallback else None
    res = run_closed_loop(plant, ctrl, 25.0, 1.0,
                          record=RecordOptions(tmp_path / "g", progress=False),
                          guard=GuardOptions(fallback=fb),
                          inputs=PlantInputs(measurement_hook=hook))
    assert res.status is TerminationStatus.TIMED_OUT and res.steps == 25
    assert len(plant.received) == 25
    assert all(np.all(np.isfinite(u)) for u in plant.received)
    log = load_log(tmp_path / "g")
    guard = log["guard"][:-1].astype(int)
    source = log["source"][:-1].astype(int)
    expected = {**{k: GuardCause.COMMAND_NONFINITE for k in nan_at},
                **{k: GuardCause.CONTROLLER_EXCEPTION for k in raise_at},
                **{k: GuardCause.INVALID_DECISION for k in garbage_at},
                **{k: GuardCause.MEASUREMENT_NONFINITE for k in dropout_at}}
    for k in range(25):
        assert guard[k] == code_of(expected.get(k, GuardCause.NONE)), k
        if k not in expected:
            want = CommandSource.CONTROLLER
        elif with_fallback and k not in dropout_at:
            want = CommandSource.FALLBACK_CONTROLLER
        else:
            want = CommandSource.ZERO
        assert source[k] == code_of(want), k
        if want is CommandSource.ZERO:
            assert np.all(log["u_command"][k] == 0.0)
        if want is CommandSource.FALLBACK_CONTROLLER:  # fallback = the same PD law
            assert np.all(np.isfinite(log["u_command"][k]))
            assert np.linalg.norm(log["u_command"][k]) > 0.0
    assert np.all(np.isnan(log["u_controller"][sorted(raise_at | dropout_at)]))
    guard_events = [e for e in log.events if e["kind"] == "guard"]
    assert [e["k"] for e in guard_events] == sorted(expected)
    by_k = {e["k"]: e for e in guard_events}
    assert "RuntimeError: solver blew up at k=5" in by_k[5]["message"]
    assert "in step" in by_k[5]["traceback"]
    assert by_k[8]["cause"] == "invalid_decision"
    assert "['rho']" in by_k[14]["message"]
    assert any(e["kind"] == "controller_event" and e["message"] == "nan command"
               for e in log.events)
    man = read_manifest(tmp_path / "g" / "manifest.json")
    assert man["fallbacks"]["guard"] == {"command_nonfinite": 3, "controller_exception": 2,
                                         "invalid_decision": 1, "measurement_nonfinite": 2}
    n_fb = 6 if with_fallback else 0
    assert man["fallbacks"]["source"].get("fallback_controller", 0) == n_fb
    assert man["fallbacks"]["source"]["zero"] == 8 - n_fb
    # decisions returned (each reports solve_time_s): 25 - 2 raised - 1 garbage - 2 dropouts
    assert man["timing_s"]["controller_reported"]["count"] == 20


def test_forwarded_dropout_reaches_controller_but_not_plant() -> None:
    """With forward_nonfinite_measurements the controller sees the NaN measurement; its NaN
    command is then caught (COMMAND_NONFINITE) and zero is applied."""
    plant = _SpyPlant(TruthPlantConfig(CHASER, TARGET), _hold_ic())

    def hook(k: int, m: RelativeState) -> RelativeState:
        return m._replace(rho_dot=np.full(3, np.nan)) if k == 2 else m

    res = run_closed_loop(plant, _hold_pd(plant), 4.0, 1.0, record=QUIET,
                          inputs=PlantInputs(measurement_hook=hook),
                          guard=GuardOptions(forward_nonfinite_measurements=True))
    assert res.log["guard"][2] == code_of(GuardCause.COMMAND_NONFINITE)
    assert np.all(plant.received[2] == 0.0)
    assert all(np.all(np.isfinite(u)) for u in plant.received)


# --------------------------------------------------------------------------- interrupts

_KILL_SCRIPT = """
import math, sys, time
import numpy as np
from dynamics.gravity import EARTH
from dynamics.rigid_body import RigidBodyParams
from guidance.control.pd import HoldPose, PDGains, PDRegulator
from guidance.sim import LogOptions, RecordOptions, run_closed_loop
from guidance.plant import InitialConditions, TruthPlant, TruthPlantConfig, circular_orbit

n = EARTH.mean_motion(EARTH.radius + 500e3)
plant = TruthPlant(TruthPlantConfig(RigidBodyParams(150.0, (12.0, 15.0, 18.0)),
                                    RigidBodyParams(800.0, (300.0, 450.0, 600.0))),
                   InitialConditions(circular_orbit(500e3, 0.9), (10.0, -50.0, 5.0)))
pd = PDRegulator(plant.controller_params().chaser, HoldPose((0.0, -30.0, 0.0)),
                 PDGains(0.1, 1.0, 0.3, 1.0), n)

class Slow:
    sample_time = None
    def reset(self, t0, m):
        pass
    def step(self, t, m):
        time.sleep(0.002)
        d = pd.step(t, m)
        return type(d)(d.u_body, d.status, d.stats, (), np.arange(6.0) + t)

run_closed_loop(plant, Slow(), 1e6, 1.0, record=RecordOptions(
    sys.argv[1], LogOptions(snapshot_every_steps=7, snapshot_min_interval_s=0.0),
    progress=False))
"""


def test_sigkill_mid_run_leaves_a_readable_log(tmp_path: Path) -> None:
    """A run killed with SIGKILL keeps its log: the CSV and JSONL read back (a torn last
    line, simulated too, is dropped and counted), the rows are the consecutive samples
    0..N-1, the last NPZ snapshot loads and is a prefix of the CSV, and the manifest says
    'running' (the process had no chance to finish it)."""
    run = tmp_path / "killed"
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(_KILL_SCRIPT))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO),
                                                       os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, str(script), str(run)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            csv_file = run / "steps.csv"
            if (run / "snapshot.npz").exists() and csv_file.exists() and (
                    csv_file.read_text().count("\n") > 60):
                break
            if proc.poll() is not None:
                _, err = proc.communicate()
                raise AssertionError(f"run ended early: {err.decode()}")
            time.sleep(0.05)
        else:
            raise AssertionError("the run did not log 60 rows within 60 s")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    log = load_log(run)
    assert log.torn_lines <= 1
    n = len(log)
    assert n >= 58
    assert np.array_equal(log["k"], np.arange(n))
    assert np.array_equal(log["t_s"], np.arange(n, dtype=float))
    assert np.all(np.isfinite(log["u_applied"]))
    assert log.manifest is not None and log.manifest["status"] == "running"
    assert log.events[0]["kind"] == "start"
    snap = read_snapshot(run / "snapshot.npz")
    m = len(snap)
    assert 7 <= m <= n
    assert np.array_equal(snap.rows, log.rows[:m], equal_nan=True)
    assert sorted(snap.predictions) == list(range(m))
    assert np.array_equal(snap.predictions[m - 1], (np.arange(6.0) + (m - 1))[None, :])

    # a torn last line (the kill landed inside a write) is tolerated by both loaders
    text = (run / "steps.csv").read_text()
    torn = tmp_path / "torn.csv"
    torn.write_text(text + text.splitlines()[-1][: len(text.splitlines()[-1]) // 2])
    rows, _, n_torn = read_steps_csv(torn)
    assert n_torn == 1 and rows.shape[0] == n
    ev = tmp_path / "torn.jsonl"
    ev.write_text((run / "events.jsonl").read_text() + '{"k": 99, "t_s"')
    events, n_torn = read_events(ev)
    assert n_torn == 1 and len(events) == len(log.events)


class _Interrupting:
    sample_time = None

    def __init__(self, inner: PDRegulator, at: int) -> None:
        self.inner, self.at, self.k = inner, at, 0

    def reset(self, t0: float, m: RelativeState) -> None:
        self.k = 0

    def step(self, t: float, m: RelativeState) -> ControlDecision:
        self.k += 1
        if self.k > self.at:
            raise KeyboardInterrupt
        return self.inner.step(t, m)


def test_keyboard_interrupt_writes_manifest_and_snapshot(tmp_path: Path) -> None:
    """Ctrl-C (KeyboardInterrupt, not caught by the guard) propagates, after the manifest
    (status 'interrupted', delta-v so far) and the final snapshot are written."""
    plant = _plant(_hold_ic())
    with pytest.raises(KeyboardInterrupt):
        run_closed_loop(plant, _Interrupting(_hold_pd(plant), 7), 100.0, 1.0,
                        record=RecordOptions(tmp_path / "i", progress=False))
    log = load_log(tmp_path / "i")
    assert len(log) == 7
    assert log.manifest is not None and log.manifest["status"] == "interrupted"
    assert "KeyboardInterrupt" in log.manifest["reason"]
    dv = np.sum(np.linalg.norm(log["u_applied"][:, 0:3], axis=1)) / CHASER.mass_kg
    assert log.manifest["delta_v_m_s"] == pytest.approx(dv, rel=1e-12)
    assert len(read_snapshot(tmp_path / "i" / "snapshot.npz")) == 7
    assert log.events[-1]["kind"] == "interrupted"


def test_error_outside_the_controller_is_logged_and_raised(tmp_path: Path) -> None:
    """An exception outside the guard (here the disturbance model) stops the run with
    status 'error' in the manifest, the rows so far kept, and propagates."""

    def disturbance(t: float) -> np.ndarray:
        if t >= 3.0:
            raise ValueError("disturbance table exhausted")
        return np.zeros(12)

    plant = _plant(_hold_ic())
    with pytest.raises(ValueError, match="exhausted"):
        run_closed_loop(plant, _hold_pd(plant), 10.0, 1.0,
                        record=RecordOptions(tmp_path / "e", progress=False),
                        inputs=PlantInputs(disturbance=disturbance))
    log = load_log(tmp_path / "e")
    assert len(log) == 3
    assert log.manifest is not None and log.manifest["status"] == "error"
    assert "disturbance table exhausted" in log.manifest["reason"]


# --------------------------------------------------------------------------- termination


def test_docking_pd_meets_criteria_and_docks(tmp_path: Path) -> None:
    """PD towards the mated pose (docking_hold_pose) from 3 m out with a 0.36 m lateral and
    0.1 rad attitude error, through the keep-out sphere inside the approach cone: every
    criterion (2 cm, 1 cm/s, 1 deg, 1 deg, 0.1 deg/s) holds on the truth for the 5 s dwell,
    status DOCKED (measured: criteria met at t = 74 s, docked at 79 s, 1.3 cm)."""
    plant = _plant(_docking_ic(), mismatch=ModelMismatch(1.05, 0.95))
    ctrl = PDRegulator(plant.controller_params().chaser, docking_hold_pose(PORT_C, PORT_T),
                       GAINS, N_MEAN)
    res = run_closed_loop(plant, ctrl, 300.0, 1.0,
                          checks=DockingChecks((PORT_C, PORT_T), CRITERIA, SAFETY),
                          record=RecordOptions(tmp_path / "d", progress=False))
    assert res.status is TerminationStatus.DOCKED and res.success
    assert res.final_errors is not None and CRITERIA.is_met(res.final_errors)
    assert res.log["dock"][0, 17] > 3.0  # started 3 m out
    assert np.min(np.linalg.norm(res.log["rel_truth"][:, 0:3], axis=1)) < 10.0  # in keep-out
    met = [e["t_s"] for e in res.log.events if e["kind"] == "criteria_met"]
    assert len(met) == 1 and res.t_end - met[0] == pytest.approx(5.0)
    flags = res.log["criteria_met"]
    assert np.all(flags[res.log["t_s"] >= met[0]] == 1.0)
    assert np.all(flags[res.log["t_s"] < met[0]] == 0.0)
    man = read_manifest(tmp_path / "d" / "manifest.json")
    assert man["status"] == "docked"
    assert man["final_errors"]["position_error_m"] <= 0.02


def test_too_short_t_final_times_out() -> None:
    """The same docking case with t_final = 20 s ends TIMED_OUT at t = 20 s, not docked."""
    plant = _plant(_docking_ic())
    ctrl = PDRegulator(plant.controller_params().chaser, docking_hold_pose(PORT_C, PORT_T),
                       GAINS, N_MEAN)
    res = run_closed_loop(plant, ctrl, 20.0, 1.0,
                          checks=DockingChecks((PORT_C, PORT_T), CRITERIA, SAFETY), record=QUIET)
    assert res.status is TerminationStatus.TIMED_OUT and not res.success
    assert res.t_end == pytest.approx(20.0) and res.steps == 20
    assert res.final_evaluation is not None and not res.final_evaluation.all_met


def test_keep_out_violation_outside_cone_aborts() -> None:
    """A radial approach (hold point 3 m above the target, outside the -V-bar approach cone)
    enters the 10 m keep-out sphere: SAFETY_ABORT at the first sample inside it."""
    plant = _plant(InitialConditions(ORBIT, (14.0, 0.0, 0.0), target_rate_body_rad_s=LVLH_RATE))
    ctrl = PDRegulator(plant.controller_params().chaser, HoldPose((3.0, 0.0, 0.0)), GAINS,
                       N_MEAN)
    res = run_closed_loop(plant, ctrl, 300.0, 1.0, checks=DockingChecks(safety=SAFETY),
                          record=QUIET)
    assert res.status is TerminationStatus.SAFETY_ABORT
    assert "keep_out" in res.reason
    r = np.linalg.norm(res.log["rel_truth"][:, 0:3], axis=1)
    assert r[-1] < 10.0 and np.all(r[:-1] >= 10.0)


def test_controller_abort_stops_before_applying() -> None:
    """A decision with ControlStatus.ABORT ends the run (CONTROLLER_ABORT) unapplied."""

    class Aborter:
        sample_time = 2.0

        def reset(self, t0: float, m: RelativeState) -> None:
            self.k = 0

        def step(self, t: float, m: RelativeState) -> ControlDecision:
            self.k += 1
            if self.k == 5:
                return ControlDecision(np.full(6, np.nan), ControlStatus.ABORT,
                                       events=("corridor lost",))
            return ControlDecision(np.zeros(6))

    plant = _SpyPlant(TruthPlantConfig(CHASER, TARGET), _hold_ic())
    res = run_closed_loop(plant, Aborter(), 100.0, record=QUIET)
    assert res.status is TerminationStatus.CONTROLLER_ABORT
    assert "corridor lost" in res.reason
    assert res.steps == 4 and len(plant.received) == 4 and res.t_end == pytest.approx(8.0)


# --------------------------------------------------------------------------- bad input


def test_bad_input_raises_named_errors_before_the_run(tmp_path: Path) -> None:
    """Non-positive or non-finite t_final / sample_time, t_final before the plant's time,
    disagreeing sample times, a measurement-size mismatch, criteria without ports and a
    non-controller are refused before any step (no log directory is created)."""
    plant = _plant(_hold_ic())
    pd = _hold_pd(plant)
    cases: tuple[tuple[dict[str, Any], str], ...] = (
        ({"t_final": 0.0, "sample_time": 1.0}, "t_final"),
        ({"t_final": -5.0, "sample_time": 1.0}, "t_final"),
        ({"t_final": math.nan, "sample_time": 1.0}, "t_final"),
        ({"t_final": 10.0, "sample_time": 0.0}, "sample_time"),
        ({"t_final": 10.0, "sample_time": -1.0}, "sample_time"),
        ({"t_final": 10.0}, "give run_closed_loop"),
    )
    for kwargs, match in cases:
        with pytest.raises(ModelParameterError, match=match):
            run_closed_loop(plant, pd, record=RecordOptions(tmp_path / "x", progress=False),
                            **kwargs)
    with pytest.raises(ModelParameterError, match="differs from"):
        run_closed_loop(plant, _hold_pd(plant, 0.5), 10.0, 1.0, record=QUIET)

    class Wrong(ZeroController):
        measurement_size = 13

    with pytest.raises(DimensionError, match="size 13"):
        run_closed_loop(plant, Wrong(), 10.0, 1.0, record=QUIET)
    with pytest.raises(ModelParameterError, match="ports"):
        run_closed_loop(plant, pd, 10.0, 1.0, checks=DockingChecks(success_criteria=CRITERIA),
                        record=QUIET)
    with pytest.raises(ModelParameterError, match="not a Controller"):
        run_closed_loop(plant, object(), 10.0, 1.0, record=QUIET)  # type: ignore[arg-type]
    plant.step(np.zeros(6), 1.0)
    with pytest.raises(ModelParameterError, match="not after"):
        run_closed_loop(plant, pd, 0.5, 1.0, record=QUIET)
    assert not (tmp_path / "x").exists()
    with pytest.raises(DimensionError, match="6 entries"):
        ControlDecision(np.zeros(5))


def test_success_criteria_validation_and_dwell() -> None:
    """Limits must be positive (angles <= pi); each criterion compares the right error;
    the dwell counts from the first sample that meets all of them and resets on a miss."""
    with pytest.raises(ModelParameterError, match="max_position_error_m"):
        DockingSuccessCriteria(0.0, 0.1, 0.1, 0.1, 0.1)
    with pytest.raises(ModelParameterError, match="radians"):
        DockingSuccessCriteria(0.1, 0.1, 10.0, 0.1, 0.1)
    with pytest.raises(ModelParameterError, match="dwell_time_s"):
        DockingSuccessCriteria(0.1, 0.1, 0.1, 0.1, 0.1, -1.0)
    crit = DockingSuccessCriteria(0.05, 0.01, 0.02, 0.03, 0.004, dwell_time_s=2.0)

    def errs(d: float, roll: float = 0.0) -> DockingErrors:
        z = np.zeros(3)
        return DockingErrors(z, np.array([d, 0.0, 0.0]), z, np.array([0.0, 0.005, 0.0]),
                             np.array([0.0, 0.0, 0.003]), 0.01, roll)

    ev = crit.evaluate(errs(0.04, -0.029))
    assert ev.all_met
    assert ev.failing == ()
    assert crit.evaluate(errs(0.04, -0.031)).failing == ("roll_error_rad",)
    assert crit.evaluate(errs(0.06)).failing == ("position_error_m",)
    mon = SuccessMonitor(crit)
    seq = [(0.0, 0.06), (1.0, 0.04), (2.0, 0.04), (3.0, 0.06), (4.0, 0.04), (5.0, 0.04),
           (6.0, 0.04)]
    docked = [mon.update(t, errs(d))[1] for t, d in seq]
    assert docked == [False, False, False, False, False, False, True]


def test_safety_monitor_cone_and_range() -> None:
    """Keep-out applies outside the approach cone only; the range limit applies anywhere;
    the cone is evaluated in the target body frame (target rotated 90 deg about LVLH z)."""
    mon = SafetyMonitor(5.0, ApproachCone((0.0, -1.0, 0.0), (0.0, -1.0, 0.0),
                                          math.radians(20.0)), max_range_m=100.0)
    q90 = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])  # body y -> -x

    def rel(rho: Any, q_tl: Any = (1.0, 0.0, 0.0, 0.0)) -> RelativeState:
        z = np.zeros(3)
        return RelativeState(0.0, np.asarray(rho, float), z, np.array([1.0, 0, 0, 0]),
                             np.asarray(q_tl, float), z, z)

    assert mon.check(rel((0.0, -4.0, 0.0))) is None  # in the cone
    assert mon.check(rel((0.0, -4.0, 2.0))).kind == "keep_out"  # type: ignore[union-attr]
    assert mon.check(rel((4.0, 0.0, 0.0), q90)) is None  # body -y is LVLH +x
    assert mon.check(rel((0.0, -4.0, 0.0), q90)).kind == "keep_out"  # type: ignore[union-attr]
    assert mon.check(rel((0.0, 101.0, 0.0))).kind == "range"  # type: ignore[union-attr]
    assert mon.check(rel((0.0, 50.0, 0.0))) is None
    with pytest.raises(ModelParameterError, match="exceed"):
        SafetyMonitor(10.0, max_range_m=5.0)


# --------------------------------------------------------------------------- progress


def test_progress_is_throttled_and_pluggable() -> None:
    """The loop calls update at most every reporter.min_interval_s of wall time and close
    once with the termination status; LineProgress prints one line per call."""

    class Rec:
        def __init__(self, interval: float) -> None:
            self.min_interval_s = interval
            self.updates: list[ProgressInfo] = []
            self.closed: list[ProgressInfo] = []

        def update(self, info: ProgressInfo) -> None:
            self.updates.append(info)

        def close(self, info: ProgressInfo) -> None:
            self.closed.append(info)

    every, never = Rec(0.0), Rec(1e9)
    for rec in (every, never):
        plant = _plant(_hold_ic())
        run_closed_loop(plant, _hold_pd(plant), 10.0, 1.0, record=RecordOptions(progress=rec))
    assert len(every.updates) == 10 and len(never.updates) == 1
    assert every.closed[0].status == "timed_out" and every.closed[0].fraction == 1.0
    assert every.updates[-1].range_m == pytest.approx(float(np.linalg.norm(
        plant.relative_state().rho)), rel=0.2)
    buf = io.StringIO()
    LineProgress(buf).update(every.updates[3])
    line = buf.getvalue()
    assert line.count("\n") == 1 and "t = 4.0 / 10.0 s" in line and "status = ok" in line
    # a run that ends before any controller call has no solve time to report, not "nan ms"
    buf = io.StringIO()
    LineProgress(buf).close(ProgressInfo(0.0, 0.0, 10.0, 0, 12.0, "error", math.nan, 0.1))
    assert "solve median = none yet" in buf.getvalue() and "nan" not in buf.getvalue()


def test_manifest_reports_timing_and_overhead(tmp_path: Path) -> None:
    """The manifest's timing block has controller / plant / loop-overhead / log-write
    statistics per step (counts = steps; no wall-clock assertion), and the run's JSON
    files are standard JSON."""
    plant = _plant(_hold_ic())
    res = run_closed_loop(plant, _hold_pd(plant), 30.0, 1.0,
                          record=RecordOptions(tmp_path / "t", progress=False))
    man = json.loads((tmp_path / "t" / "manifest.json").read_text())
    for name in ("controller", "plant", "loop_overhead"):
        assert man["timing_s"][name]["count"] == 30
        assert 0.0 < man["timing_s"][name]["median"] <= man["timing_s"][name]["max"]
    assert man["timing_s"]["log_write"]["count"] == 31
    assert res.timing["loop_overhead"]["median"] > 0.0
    assert man["files"] == {"steps": "steps.csv", "events": "events.jsonl",
                            "snapshot": "snapshot.npz"}


# --------------------------------------------------------------------------- the runner


def test_runner_driven_step_by_step_equals_run_closed_loop() -> None:
    """ClosedLoopRun driven with step() / finalise() on the truth-plant adapter gives the
    same log, row for row, as run_closed_loop (noise-free plant: deterministic); finalise()
    before the end is refused, and step() after the end is a no-op returning False."""
    plant_a = _plant(_hold_ic())
    ref = run_closed_loop(plant_a, _hold_pd(plant_a), 12.0, 1.0, record=QUIET)
    plant_b = _plant(_hold_ic())
    adapter = TruthPlantAdapter(plant_b)
    run = ClosedLoopRun(adapter, _hold_pd(plant_b), Schedule.uniform(0.0, 12.0, 1.0),
                        record=QUIET)
    with pytest.raises(ModelParameterError, match="has not ended"):
        run.finalise()
    n = 0
    while run.step():
        n += 1
    assert n == 12 and not run.step()
    out = run.finalise()
    assert out.status is ref.status is TerminationStatus.TIMED_OUT
    assert out.steps == ref.steps == 12
    cols = [i for i, c in enumerate(COLUMNS) if not c.startswith("time_")]
    assert np.array_equal(out.log.rows[:, cols], ref.log.rows[:, cols], equal_nan=True)


def test_guard_policy_raise_stops_on_a_nan_command() -> None:
    """With GuardPolicy.RAISE a NaN command raises StateError before the plant moves (the
    plant time stays at the sample); a controller exception propagates as itself."""

    class NanAt2:
        sample_time = None

        def reset(self, t0: float, m: RelativeState) -> None:
            pass

        def step(self, t: float, m: RelativeState) -> ControlDecision:
            if t >= 2.0:
                return ControlDecision(np.full(6, np.nan))
            return ControlDecision(np.zeros(6))

    plant = _SpyPlant(TruthPlantConfig(CHASER, TARGET), _hold_ic())
    raising = GuardOptions(policy=GuardPolicy.RAISE)
    with pytest.raises(StateError, match="NaN/inf"):
        run_closed_loop(plant, NanAt2(), 10.0, 1.0, guard=raising, record=QUIET)
    assert len(plant.received) == 2 and plant.t == pytest.approx(2.0)
    plant = _plant(_hold_ic())
    flaky = _FlakyController(_hold_pd(plant), set(), {1}, set())
    with pytest.raises(RuntimeError, match="solver blew up at k=1"):
        run_closed_loop(plant, flaky, 10.0, 1.0, guard=raising, record=QUIET)
    with pytest.raises(ModelParameterError, match="never used"):
        GuardOptions(fallback=_hold_pd(plant), policy=GuardPolicy.RAISE)
