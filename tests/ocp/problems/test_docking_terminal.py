"""Docking terminal sets, capture envelopes, rates frames (ocp.problems.docking).

* Nested terminal sets: ``port`` ⊃ ``port_axis`` ⊃ ``port_roll`` ⊃ ``synchronised`` as
  feasible sets, so from the stricter optimum as the guess the optimal cost can only fall
  as conditions are dropped or relaxed into an envelope; the CVODES re-simulation ends
  inside each envelope.
* A body rate relative to LVLH and the same rate relative to inertial space differ by the
  frame's rotation ``R^T [0, 0, n]`` (equations.md §0; the model docstring's kinematics
  ``q' = q (x) (0, Om - R^T w_L) / 2``): both give the same NLP initial state, and the
  attitude then moves at exactly the given LVLH-relative rate.
* Without an approach cone the reported safety margin is the keep-out margin measured
  between the nodes (finite), not ``inf``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_docking import Q_TARGET, TUMBLE, make_spec

from dynamics.quaternion import quat_kinematics, quat_to_rot
from ocp.errors import OcpDefinitionError
from ocp.problems import (
    CaptureTolerances,
    ChaserInitialState,
    Discretisation,
    DockingProblem,
    KeepOutZone,
    PathConstraints,
    PortGeometry,
    PrescribedTarget,
    TargetInitialState,
    TerminalConditions,
)

#: CVODES vs the NLP's RK4 at the end (test_docking's figures): what an envelope may be
#: exceeded by after re-simulation.
SLACK_POSITION = 5e-3  # m
SLACK_ANGLE = math.radians(0.05)


def _no_cone(**changes: object) -> object:
    return make_spec(constraints=PathConstraints(KeepOutZone(8.0), None, 0.3),
                     discretisation=Discretisation(N=16, n_substeps=2), **changes)  # fmt: skip


def test_relaxed_terminal_sets_cost_less_and_end_in_their_envelopes() -> None:
    """Minimum energy, fixed 200 s, keep-out, no cone, N = 16: ``port_axis`` within 2 deg
    and 5 cm (no roll reference on the chaser's port), then ``port`` in a 5 cm ball from
    that solution. Measured: costs 8.37 (58 iterations) > 6.36 (73 iterations; the
    synchronised equalities of the same case cost 8.99); CVODES ends at 4.98 cm and
    1.96 deg, then 5.29 cm; the safety margins are the keep-out margins, 7.0 and 10.0 m."""
    envelope = CaptureTolerances(position_m=0.05, velocity_m_s=0.005,
                                 angle_rad=math.radians(2.0))  # fmt: skip
    axis_only = dataclasses.replace(
        _no_cone(terminal=TerminalConditions("port_axis", envelope)),  # type: ignore[arg-type]
        chaser_port=PortGeometry([0.8, 0.0, 0.0], [1.0, 0.0, 0.0], None, "chaser_port"),
    )
    p_a = DockingProblem(axis_only)
    r_a = p_a.solve()
    p_p = DockingProblem(_no_cone(  # type: ignore[arg-type]
        terminal=TerminalConditions("port", CaptureTolerances(position_m=0.05))))
    r_p = p_p.solve(guess=r_a)
    assert r_p.cost < 0.99 * r_a.cost  # the relaxation is used, not a no-op
    assert "docking_attitude" not in r_a.violations and "rate_sync" not in r_a.violations
    assert "docking_axis" not in r_p.violations
    va, vp = p_a.verify(r_a), p_p.verify(r_p)
    assert va.terminal_position_error_m <= 0.05 + SLACK_POSITION, va.summary()
    assert va.terminal_axis_error_rad <= math.radians(2.0) + SLACK_ANGLE, va.summary()
    assert math.isnan(va.terminal_roll_error_rad)  # no roll reference: no roll to report
    assert vp.terminal_position_error_m <= 0.05 + SLACK_POSITION, vp.summary()
    for v in (va, vp):  # no cone: the keep-out margin between the nodes
        assert math.isfinite(v.safety_margin_m)
        assert v.safety_margin_m == v.keep_out_margin_m
        assert v.safety_margin_m >= -1e-6, v.summary()


def test_rates_relative_to_lvlh_are_converted_by_the_frame_rotation() -> None:
    """``Om_inertial = Om_lvlh + R^T [0, 0, n]`` for both bodies; the state's quaternion
    rate equals ``q (x) (0, Om_lvlh) / 2``: the attitude turns at the given LVLH rate."""
    w_lvlh = np.array([0.01, -0.02, 0.03])
    q_c = np.array([math.cos(0.3), 0.0, math.sin(0.3), 0.0])
    lv = _no_cone(chaser_state=ChaserInitialState([10.0, -60.0, 5.0], q_lvlh_wxyz=q_c,
                                                  omega_body_rad_s=w_lvlh, rates_frame="lvlh"),
                  target_state=TargetInitialState(Q_TARGET, TUMBLE, "lvlh"))  # fmt: skip
    prob = DockingProblem(lv)  # type: ignore[arg-type]
    x0 = prob.initial_state()
    n = prob.model.mean_motion
    sl = prob.model.slices
    for q, w, om in ((q_c, w_lvlh, "Om_c"), (Q_TARGET, TUMBLE, "Om_t")):
        R = np.asarray(quat_to_rot(q), dtype=float)
        np.testing.assert_allclose(x0[sl[om]], w + R.T @ [0.0, 0.0, n], atol=1e-15)
    xdot = np.asarray(prob.ode(x0, np.zeros(6), []), dtype=float).reshape(-1)
    np.testing.assert_allclose(xdot[sl["q_c"]], np.asarray(quat_kinematics(q_c, w_lvlh),
                               dtype=float).reshape(-1), atol=1e-15)  # fmt: skip
    inertial = _no_cone(chaser_state=ChaserInitialState([10.0, -60.0, 5.0], q_lvlh_wxyz=q_c,
                                                        omega_body_rad_s=x0[sl["Om_c"]]),
                        target_state=TargetInitialState(Q_TARGET, x0[sl["Om_t"]]))  # fmt: skip
    np.testing.assert_allclose(DockingProblem(inertial).initial_state(), x0,  # type: ignore[arg-type]
                               atol=1e-15)  # fmt: skip


def test_terminal_sets_are_validated_naming_the_fix() -> None:
    no_roll = PortGeometry([0.0, 1.5, 0.0], [0.0, 1.0, 0.0], None, "target_port")
    with pytest.raises(OcpDefinitionError, match="target_port has no roll_reference"):
        _no_cone(target_port=no_roll)  # synchronised (default) needs the roll
    _no_cone(target_port=no_roll, terminal=TerminalConditions("port_axis"))  # only then
    with pytest.raises(OcpDefinitionError, match="needs an attitude condition"):
        TerminalConditions("port", CaptureTolerances(angle_rad=0.1))
    with pytest.raises(OcpDefinitionError, match="needs set = 'synchronised'"):
        TerminalConditions("port_roll", CaptureTolerances(rate_rad_s=0.01))
    with pytest.raises(OcpDefinitionError, match="position_m"):
        CaptureTolerances(position_m=-1.0)
    with pytest.raises(OcpDefinitionError, match="TerminalConditions.set"):
        TerminalConditions("ports")
    with pytest.raises(OcpDefinitionError, match="rates_frame"):
        TargetInitialState(Q_TARGET, TUMBLE, "body")
    target = PrescribedTarget(np.diag([600.0, 800.0, 500.0]))  # no mass: the OCP runs
    assert target.mass_kg is None
    assert DockingProblem(_no_cone(target=target)).model.nx == 20  # type: ignore[arg-type]
