"""Docking to a tumbling target with a VSCMG chaser (ocp.problems.docking.vscmg).

The case: the tumbling target of ``test_docking`` (2.3 deg/s, nutating), the 200 kg chaser
20.7 m away at rest, its attitude actuated by a 4-unit pyramid of small-satellite VSCMGs
(``SMALLSAT_UNIT``: I_s = 0.02 kg m^2 at 300 rad/s, h = 6 N m s per wheel) with a gimbal-rate
limit of 0.05 rad/s, so the units' torque capacity (about 0.3 N m per unit) competes with
the 0.5 N m body-torque bound; keep-out sphere 8 m, 20 deg approach cone, minimum time.

- The composed model: without thrust and with no gravity-gradient moment, the chaser's
  inertial angular momentum of hub + gimbals + wheels, ``C(t) R_c (J(alpha) Om + h)``
  (``C = R_z(n t)`` LVLH -> inertial, thesis eq. 66), is a first integral whatever the
  servo accelerations do (all motor torques are internal): checks the LVLH attitude
  kinematics with the inertial rates and the VSCMG Euler-Poincare equations together.
- Physical consistency: the body torque ``L`` the units give the vehicle is bounded by the
  ideal limit, so every VSCMG docking is an ideal-torque docking within that limit: the
  VSCMG minimum time is no shorter than the ideal one (measured: 70.2 s against 68.7 s).
- The optimum re-simulated with CVODES through the full Euler-Poincare model meets every
  constraint between the nodes: keep-out, cone, thrust, body torque, motor torques, gimbal
  rates, wheel speeds, the singularity floor and the stored-momentum bound.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dynamics.integrators import propagate
from dynamics.quaternion import quat_to_rot
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import SMALLSAT_UNIT, pyramid_array
from ocp.errors import OcpDefinitionError
from ocp.problems import (
    ChaserInitialState,
    Discretisation,
    DockingObjective,
    DockingProblem,
    Horizon,
)
from ocp.problems.docking.problem import docking_model
from ocp.problems.docking.vscmg import VscmgDockingProblem, VscmgDockingSpec
from ocp.problems.docking.vscmg_model import vscmg_docking_functions
from ocp.problems.slew.vscmg_model import vscmg_servo_model

sys.path.insert(0, str(Path(__file__).parent))
from test_docking import TOL_CONSTRAINT, make_spec  # noqa: E402

J_VEHICLE = np.diag([30.0, 35.0, 25.0])  # kg m^2, the whole chaser at alpha = 0
TOL_TERMINAL = 0.02  # m: RK4, 2 substeps of 2.9 s against CVODES (h^4 error)


def units_spacecraft() -> VscmgSpacecraft:
    """Hub + pyramid whose locked inertia at alpha = 0 is ``J_VEHICLE``."""
    units = pyramid_array(SMALLSAT_UNIT)
    probe = VscmgSpacecraft(188.0, J_VEHICLE, units, mode=VscmgMode.VSCMG)
    J_units = np.asarray(probe.mass_matrix(np.zeros(4)), dtype=float)[:3, :3] - J_VEHICLE
    return VscmgSpacecraft(188.0, J_VEHICLE - J_units, units, mode=VscmgMode.VSCMG)


def vscmg_spec(**changes: object) -> VscmgDockingSpec:
    base = make_spec(horizon=Horizon.free(5.0, 1000.0),
                     objective=DockingObjective.minimum_time(),
                     discretisation=Discretisation(N=12, n_substeps=2),
                     chaser_state=ChaserInitialState(np.array([5.0, -20.0, 2.0])))  # fmt: skip
    kw: dict[str, object] = dict(
        docking=base, spacecraft=units_spacecraft(), gimbal0_rad=0.0,
        wheel_speed0_rad_s=300.0, gimbal_rate_max_rad_s=0.05,
        wheel_speed_bounds_rad_s=(200.0, 400.0), gimbal_torque_max_Nm=1.0,
        wheel_torque_max_Nm=0.05, gimbal_accel_max_rad_s2=4.0, wheel_accel_max_rad_s2=2.0,
        singularity_floor=0.3, stored_momentum_max_Nms=12.0, limit_backoff=0.1,
    )  # fmt: skip
    kw.update(changes)
    return VscmgDockingSpec(**kw)  # type: ignore[arg-type]


def test_composed_model_conserves_inertial_angular_momentum() -> None:
    """``C(t) R_c (J(alpha) Om + h)`` constant under arbitrary servo accelerations
    (module docstring); measured drift 8e-8 N m s of |H| = 2.6 N m s over 30 s (CVODES
    rtol 1e-11); a missing frame-rotation or gyroscopic term drifts by ~1e-2 relative."""
    spec = vscmg_spec()
    model = docking_model(spec.docking)
    sc = spec.spacecraft
    f = vscmg_docking_functions(model, sc, vscmg_servo_model(sc))
    rng = np.random.default_rng(4)
    n = sc.n
    x0 = np.concatenate([[5.0, -20.0, 2.0], np.zeros(3), [1.0, 0.0, 0.0, 0.0],
                         [0.02, -0.03, 0.01], [1.0, 0.0, 0.0, 0.0], [0.01, 0.02, 0.0],
                         rng.uniform(-0.3, 0.3, n), rng.uniform(-0.05, 0.05, n),
                         np.full(n, 300.0)])  # fmt: skip
    u = np.concatenate([np.zeros(3), rng.uniform(-0.01, 0.01, n), rng.uniform(-1, 1, n)])
    t = np.linspace(0.0, 30.0, 7)
    _, X = propagate(f.ode, x0, t, u=lambda _t, _x: u, abstol=1e-11, reltol=1e-11)
    sl, nxd = model.slices, model.nx
    nmo = model.mean_motion
    H = []
    for tk, xk in zip(t, X, strict=True):
        R = np.asarray(quat_to_rot(xk[sl["q_c"]] / np.linalg.norm(xk[sl["q_c"]])), dtype=float)
        C = np.array([[math.cos(nmo * tk), -math.sin(nmo * tk), 0.0],
                      [math.sin(nmo * tk), math.cos(nmo * tk), 0.0], [0.0, 0.0, 1.0]])
        xs = np.concatenate([xk[sl["q_c"]], xk[sl["Om_c"]], xk[nxd:]])
        Pi = np.asarray(sc.momenta(xs, np.zeros(sc.np))[0], dtype=float).reshape(3)
        H.append(C @ R @ Pi)
    H = np.array(H)
    assert np.max(np.abs(X[-1, nxd + n : nxd + 2 * n] - x0[nxd + n : nxd + 2 * n])) > 0.1
    assert np.max(np.linalg.norm(H - H[0], axis=1)) <= 1e-6 * np.linalg.norm(H[0])


def test_spec_refuses_a_start_below_the_singularity_floor() -> None:
    with pytest.raises(OcpDefinitionError, match="singularity_floor"):
        vscmg_spec(singularity_floor=1.5)  # m = 32/27 = 1.19 at alpha = 0
    with pytest.raises(OcpDefinitionError, match="wheel_speed0_rad_s"):
        vscmg_spec(wheel_speed0_rad_s=500.0)


def test_minimum_time_no_shorter_than_ideal_torque_and_verified() -> None:
    spec = vscmg_spec()
    ideal = DockingProblem(spec.docking).solve()
    prob = VscmgDockingProblem(spec)
    res = prob.solve()
    assert res.success and ideal.success
    gap = res.T / ideal.T - 1.0
    print(f"minimum time: VSCMG {res.T:.4f} s, ideal torque {ideal.T:.4f} s, gap {gap:.2%}")
    assert res.T >= ideal.T * (1.0 - 1e-6)
    v = prob.verify(res, per_interval=20)
    m = prob.unit_margins(v, res)
    print(v.summary(), m.summary(), sep="\n")
    assert v.keep_out_margin_m >= -TOL_CONSTRAINT, v.summary()
    assert v.cone_margin_m >= -TOL_TERMINAL, v.summary()
    assert v.thrust_margin_N >= -TOL_CONSTRAINT and v.torque_margin_Nm >= -TOL_CONSTRAINT
    assert v.terminal_position_error_m <= TOL_TERMINAL, v.summary()
    assert v.terminal_rate_error_rad_s <= 1e-3, v.summary()
    assert m.gimbal_rate_margin_rad_s >= -TOL_CONSTRAINT
    assert m.wheel_speed_margin_rad_s >= -TOL_CONSTRAINT
    assert m.gimbal_torque_margin_Nm >= -TOL_CONSTRAINT
    assert m.wheel_torque_margin_Nm >= -TOL_CONSTRAINT
    assert m.singularity_margin >= 0.0 and m.stored_momentum_margin_Nms >= 0.0
    # the units did the work: the gimbals moved and the body torque reached its bound
    assert np.max(np.abs(res.X[:, prob.model.nx : prob.model.nx + 4])) > 0.05
    L = prob.body_torque(res.X[:-1], res.U)
    assert np.max(np.abs(L)) > 0.9 * 0.5
