"""Faults from scenario files through the command line: ``arpo nmpc`` with every fault kind
(the plant never gets a NaN command, every fault and fallback is an event and a count, the
stuck thruster and the derating act on the TRUE applied force), ``arpo track``'s set-up
warnings on the console and in the log, and a tiny fault campaign."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_bad_inputs import edited, toml_text

from guidance.apps.campaign import SerialExecutor, run_campaign
from guidance.apps.campaign.docking_run import docking_campaign
from guidance.apps.campaign.store import read_rows
from guidance.apps.cli import main
from guidance.control.base import ControlStatus
from guidance.reference.trajectory import Reference, ReferenceFrame, TargetOrbit
from guidance.sim.log import COLUMNS, read_events, read_steps_csv
from guidance.sim.status import code_of

ROOT = Path(__file__).resolve().parents[3]
DOCKING = ROOT / "scenarios" / "docking_tumbling.toml"
FAULTS = ROOT / "scenarios" / "docking_faults.toml"

#: One fault of each kind in the first 30 s of the shipped docking (the chaser closes from
#: 61 m; the NMPC builds in ~3 s, a sample costs ~25 ms).
EVERY_KIND: dict[str, Any] = {
    "closed_loop.faults.dropout": [{"t_start_s": 4.0, "t_end_s": 6.0}],
    "closed_loop.faults.frozen": [{"t_start_s": 8.0, "t_end_s": 9.0}],
    "closed_loop.faults.solver_failure": [{"t_start_s": 11.0, "t_end_s": 13.0}],
    "closed_loop.faults.deadline_miss": [{"t_start_s": 15.0, "t_end_s": 15.0}],
    "closed_loop.faults.bias": [{"t_s": 17.0, "position_m": [0.02, 0.0, -0.01]}],
    "closed_loop.faults.stuck_thruster": [{"axis": "z", "t_start_s": 19.0, "force_N": 0.4}],
    "closed_loop.faults.saturation": [{"t_start_s": 21.0, "force_fraction": 0.6}],
}


def _col(rows: np.ndarray, name: str) -> np.ndarray:
    return rows[:, COLUMNS.index(name)]


def test_nmpc_with_every_fault_kind_never_commands_nan_and_logs_every_fault(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``arpo nmpc`` for 25 s with one fault of each kind: steps.csv has a finite command on
    every commanded row; the dropout, solver failure and deadline miss are flown on the
    NMPC's shifted plan (the API's chain, not the loop's zero command); from 19 s the
    TRUE applied z force is the stuck 0.4 N and from 21 s |phi_x|, |phi_y| <= 0.6 x 5 N;
    events.jsonl holds a fault event per kind, summary.json counts them, and the console
    gets the one-line fault summary."""
    scn = tmp_path / "faults.toml"
    # ideal knowledge: the measurement's NaNs reach the controller (with the EKF a dropout
    # is flown on the filter's prediction instead: tests/guidance/navigation)
    scn.write_text(toml_text(edited(DOCKING, {**EVERY_KIND, "navigation.mode": "ideal"})),
                   encoding="utf-8")  # fmt: skip
    out = tmp_path / "run"
    code = main(["nmpc", str(scn), "--out", str(out), "--duration", "25", "--no-plots",
                 "--no-progress"])  # fmt: skip
    assert code == 1  # not docked in 25 s: a normal end
    rows, _, torn = read_steps_csv(out / "steps.csv")
    assert torn == 0
    cmd = np.isfinite(_col(rows, "source"))
    commanded = rows[_col(rows, "source") >= 0]
    u = commanded[:, [COLUMNS.index(f"u_command.{c}") for c in
                      ("phi_N_x", "phi_N_y", "phi_N_z", "tau_Nm_x", "tau_Nm_y", "tau_Nm_z")]]
    assert cmd.any() and u.shape == (25, 6) and np.all(np.isfinite(u))
    t = _col(commanded, "t_s")
    status = _col(commanded, "controller_status").astype(int)
    shifted = code_of(ControlStatus.FALLBACK_SHIFTED_PLAN)
    for t0, t1 in ((4, 6), (11, 13), (15, 15)):
        assert np.all(status[(t >= t0) & (t <= t1)] == shifted)
    assert np.all(status[(t < 4) & (t > 0)] == code_of(ControlStatus.OK))
    phi = commanded[:, [COLUMNS.index(f"u_applied.phi_N_{a}") for a in "xyz"]]
    np.testing.assert_allclose(phi[t >= 19, 2], 0.4)
    assert not np.allclose(phi[t < 19, 2], 0.4)
    assert np.all(np.abs(phi[t >= 21, 0:2]) <= 3.0 + 1e-12)
    events, _ = read_events(out / "events.jsonl")
    started = {e["cause"] for e in events if e["kind"] == "fault" and e["phase"] == "start"}
    assert started == {k.rsplit(".", 1)[1] for k in EVERY_KIND}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["faults"]["faults"] == {k: 1 for k in started}
    assert summary["faults"]["fallback_samples"]["fallback_shifted_plan"] == 3 + 3 + 1
    assert summary["metrics"]["nonfinite_commands"] == 0
    assert summary["metrics"]["fault_count"] == 7
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("[faults]")]
    assert len(lines) == 1 and "dropout 1" in lines[0] and "shifted plan 7 samples" in lines[0]


def _static_reference(scenario: Any) -> Reference:
    """A reference holding the chaser's initial LVLH position and attitude for 30 s."""
    t = np.linspace(0.0, 30.0, 7)
    b = np.tile(np.asarray(scenario.spec.chaser_state.position_lvlh_m, dtype=float), (7, 1))
    return Reference.from_arrays(t, b, np.zeros((7, 3)), np.zeros((7, 3)),
                                 R=np.tile(np.eye(3), (7, 1, 1)),
                                 frame=ReferenceFrame.TARGET_LVLH,
                                 target_orbit=TargetOrbit(scenario.orbit_elements))


def test_track_setup_warnings_reach_the_console_in_one_line_and_the_log(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The reference solve of ``arpo track`` (replaced here by one that writes two CasADi
    warning lines to file descriptor 2 and raises a Python warning, then returns a static
    reference) is captured: solver.log holds both lines, the console gets ONE line per
    set-up warning (the solver-warning count, the Python warning), events.jsonl has them,
    and the lines are not echoed raw. On the way the tracker's own chain flies the faults:
    a 3-sample dropout on the reference open loop; a 12-sample solver failure 10 samples
    open loop, then the safe PD hold (the measurement is usable); never a NaN command."""
    import guidance.apps.missions.track as track

    def fake(scenario: Any, fraction: float, progress: bool, *_: Any,
             **__: Any) -> tuple[Reference, dict]:  # fmt: skip
        os.write(2, b'CasADi - 2025 WARNING("fake: Jacobian is singular")\n')
        os.write(2, b'CasADi - 2025 WARNING("fake: second")\n')
        warnings.warn("fake reference warning", UserWarning, stacklevel=1)
        info = {"build_s": 0.0, "solve_s": 0.0, "T_s": 30.0, "iterations": 0.0, "cost": 0.0,
                "plan": "the fake reference", "plan_keep_out_margin_m": 1.0}
        return _static_reference(scenario), info

    monkeypatch.setattr(track, "solve_docking_reference", fake)
    scn = tmp_path / "track.toml"
    scn.write_text(toml_text(edited(DOCKING, {
        "closed_loop.faults.dropout": [{"t_start_s": 2.0, "t_end_s": 4.0}],
        "closed_loop.faults.solver_failure": [{"t_start_s": 6.0, "t_end_s": 17.0}],
        "navigation.mode": "ideal",  # the dropout's NaNs reach the tracker (no EKF between)
    })), encoding="utf-8")  # fmt: skip
    out = tmp_path / "track"
    code = main(["track", str(scn), "--out", str(out), "--duration", "19", "--no-plots"])
    assert code == 1
    err = capfd.readouterr().err.splitlines()
    solver_lines = [ln for ln in err if "setup warning: reference solve: 2 solver warnings" in ln]
    assert len(solver_lines) == 1 and str(out / "solver.log") in solver_lines[0]
    assert sum("setup warning: UserWarning: fake reference warning" in ln for ln in err) == 1
    assert not any("Jacobian is singular" in ln for ln in err)
    assert (out / "solver.log").read_text().count("WARNING") == 2
    events, _ = read_events(out / "events.jsonl")
    notes = [e["message"] for e in events if e["kind"] == "controller_event"]
    assert sum(n.startswith("setup warning: ") for n in notes) == 2
    assert sum("flying the reference open loop" in n for n in notes) == 3 + 10
    assert sum("SAFE FALLBACK (PD hold" in n for n in notes) == 1
    rows, _, _ = read_steps_csv(out / "steps.csv")
    commanded = rows[_col(rows, "source") >= 0]
    u = commanded[:, [COLUMNS.index(c) for c in COLUMNS if c.startswith("u_command.")]]
    assert u.shape == (19, 6) and np.all(np.isfinite(u))
    status = _col(commanded, "controller_status").astype(int)
    shifted, safe = (code_of(s) for s in (ControlStatus.FALLBACK_SHIFTED_PLAN,
                                          ControlStatus.FALLBACK_SAFE))
    assert list(status[2:5]) == [shifted] * 3 and list(status[6:16]) == [shifted] * 10
    assert list(status[16:18]) == [safe] * 2 and status[18] == code_of(ControlStatus.OK)


def test_tiny_fault_campaign_counts_no_nan_command_and_no_keep_out_violation(
    tmp_path: Path,
) -> None:
    """The shipped fault campaign (docking_faults.toml: one seeded random fault per run),
    3 runs of 20 s with faults drawn in [3, 15] s: every run returns, draws its own fault
    (the kinds are recorded in the row), commands no NaN and keeps out of the keep-out
    sphere on the truth; the benchmark's classification of the runs is the same as that
    of the closed loop's termination (timed out at 20 s: safely held)."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from fault_campaign import classify

    raw = edited(FAULTS, {"closed_loop.faults.random_t_start_s": [3.0, 15.0]})
    spec, fn = docking_campaign(raw, t_final_s=20.0)
    with SerialExecutor() as ex:  # in this process: no worker start-up
        run_campaign(spec, fn, tmp_path / "c", 3, executor=ex, progress=False, plots=False)
    rows = read_rows(tmp_path / "c")
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)
    m = [r["metrics"] for r in rows]
    assert all(x["fault_count"] == 1 and ":1" in x["fault_kinds"] for x in m)
    assert len({x["seed"] for x in m}) == 3
    assert sum(x["nonfinite_commands"] for x in m) == 0
    assert sum(x["keep_out_violations"] for x in m) == 0
    assert [classify(x) for x in m] == ["held"] * 3
