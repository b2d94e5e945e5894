"""Feasibility pre-checks before any NLP build (ocp.problems.bounds, docking/precheck.py,
slew/common.py check_slew_horizon, transfer.check_transfer_reach).

Each refused case asserts the NLP build is never reached (the builder is replaced by one
that fails the test); each boundary case just inside the bound must get past the check
(to the replaced builder). The bounds themselves are checked against closed forms
(rest-to-rest bang-bang ``2 sqrt(d/a)``) and against feasible manoeuvres built
independently (the CW minimum-energy transfer, the eigenaxis bang-bang slew): a bound
that refused those would be wrong.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ocp.problems.docking.problem as docking_problem
import ocp.problems.slew.rigid as slew_rigid
import ocp.problems.transfer as transfer
from dynamics.cw import ClohessyWiltshire
from guidance.scenario import load_scenario
from ocp.errors import InfeasibleSpecError, OcpDefinitionError
from ocp.problems import DockingProblem, RigidBodySlew, TransferProblem
from ocp.problems._common import Horizon
from ocp.problems.bounds import (
    ControlLimit,
    CwReach,
    binding_limits,
    cw_reach_shortfall_m,
    max_distance,
    minimum_time,
    slew_minimum_time_s,
)
from ocp.problems.docking.spec import ActuatorLimits, ChaserInitialState, PathConstraints
from ocp.problems.guesses import eigenaxis_slew

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
#: Wall-time bound of one refusal [s] (the brief: microseconds of arithmetic, < 1 s).
FAST_S = 1.0


class BuildReached(Exception):
    """The pre-check let the specification through to the NLP build."""


@pytest.fixture(autouse=True)
def no_builds(monkeypatch: pytest.MonkeyPatch) -> None:
    def reached(*_a: Any, **_k: Any) -> None:
        raise BuildReached

    monkeypatch.setattr(docking_problem.DockingProblem, "_build", reached)
    monkeypatch.setattr(transfer, "transfer_ode", reached)
    monkeypatch.setattr(slew_rigid, "rigid_attitude_ode", reached)


def _refused(make: Any, *words: str) -> InfeasibleSpecError:
    t0 = time.perf_counter()
    with pytest.raises(InfeasibleSpecError) as info:
        make()
    assert time.perf_counter() - t0 < FAST_S
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    assert isinstance(info.value, ValueError) and isinstance(info.value, OcpDefinitionError)
    return info.value


def _passes(make: Any) -> None:
    with pytest.raises(BuildReached):
        make()


def _above(msg: str, key: str) -> float:
    m = re.search(re.escape(f"raise {key} above ") + r"([0-9.e+]+) ", msg)
    assert m is not None, msg
    return float(m.group(1))


# ------------------------------------------------------------------------------ bounds
def test_rest_to_rest_distance_and_time_are_the_bang_bang_closed_form() -> None:
    """``d_max(T) = a T^2 / 4`` rest to rest, so the minimum time is ``2 sqrt(d / a)``;
    with a free end speed ``a T^2 / 2``; a start speed adds ``v0 T`` when the end is free."""
    a, d = 0.0433, 58.7
    assert max_distance(10.0, a, 0.0, 0.0) == pytest.approx(a * 100.0 / 4.0)
    assert max_distance(10.0, a, 0.5) == pytest.approx(0.5 * 10.0 + a * 50.0)
    assert minimum_time(d, a, 0.0, 0.0) == pytest.approx(2.0 * math.sqrt(d / a), rel=1e-9)
    assert minimum_time(d, a) == pytest.approx(math.sqrt(2.0 * d / a), rel=1e-9)


@pytest.mark.parametrize("T", [600.0, 1500.0, 2400.0])
def test_cw_bound_never_refutes_a_feasible_minimum_energy_transfer(T: float) -> None:
    """The CW minimum-energy transfer (dynamics.cw, an independent construction) is
    feasible with ``a = max_t |u*(t)|``: the reachability bound must not refute it at that
    acceleration, and must refute it with a tenth of the rest-to-rest need."""
    cw = ClohessyWiltshire(1.1e-3)
    x0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])
    xf = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
    tr = cw.min_energy_transfer(x0, xf, T)
    a = float(np.max(np.linalg.norm(tr.control(np.linspace(0.0, T, 2001)), axis=1)))
    assert cw_reach_shortfall_m(CwReach(cw.n, x0, xf, a), T) <= 0.0
    d = float(np.linalg.norm(xf[:3] - x0[:3]))
    weak = 0.1 * 4.0 * d / T**2
    if T < 1000.0:  # n T small: CW is close to the double integrator
        assert cw_reach_shortfall_m(CwReach(cw.n, x0, xf, weak), T) > 0.0


def test_slew_bound_is_below_the_eigenaxis_bang_bang_manoeuvre() -> None:
    """The eigenaxis bang-bang slew (ocp.problems.guesses) is feasible: its time is an
    upper bound of the minimum time, so the lower bound must not exceed it."""
    J = np.diag([30.0, 35.0, 25.0])
    axis = np.ones(3) / math.sqrt(3.0)
    qf = np.concatenate([[math.cos(math.pi / 4)], math.sin(math.pi / 4) * axis])
    eig = eigenaxis_slew(np.array([1.0, 0.0, 0.0, 0.0]), qf, J, np.full(3, 0.5))
    bound = slew_minimum_time_s(math.pi / 2, J, 0.5 * math.sqrt(3.0), np.zeros(3), np.zeros(3))
    assert 0.3 * eig.T < bound <= eig.T


# ------------------------------------------------------------------------------ docking
@pytest.fixture(scope="module")
def docking() -> Any:
    return load_scenario(SCENARIOS / "docking_tumbling.toml").spec


def test_shipped_docking_passes(docking: Any) -> None:
    _passes(lambda: DockingProblem(docking))


def test_docking_horizon_too_short_is_refused_and_the_fix_passes(docking: Any) -> None:
    """21 s for a 58.7 m port distance with 0.0433 m/s^2 (rest-to-rest 73.7 s)."""
    spec = dataclasses.replace(docking, horizon=Horizon.free(20.0, 21.0))
    err = _refused(lambda: DockingProblem(spec), "[horizon] upper_s = 21 s",
                   "[chaser] position_lvlh_m", "[actuators] thrust_max_N", "m/s^2",
                   "2 sqrt(d/a) = 73.66 s")  # fmt: skip
    t_fix = _above(str(err), "[horizon] upper_s")
    assert 40.0 < t_fix < 73.66
    ok = dataclasses.replace(docking, horizon=Horizon.free(20.0, 1.01 * t_fix))
    _passes(lambda: DockingProblem(ok))


def test_docking_start_60_km_away_is_refused(docking: Any) -> None:
    far = ChaserInitialState(position_lvlh_m=[10.0, -60000.0, 5.0])
    spec = dataclasses.replace(docking, chaser_state=far)
    err = _refused(lambda: DockingProblem(spec), "[horizon] upper_s = 1000 s", "6e+04 m")
    t_fix = _above(str(err), "[horizon] upper_s")
    ok = dataclasses.replace(spec, horizon=Horizon.free(20.0, 1.01 * t_fix))
    _passes(lambda: DockingProblem(ok))


def test_docking_thrust_cannot_follow_the_tumbling_port(docking: Any) -> None:
    """1e-4 N for 200 kg against ``|w x (w x c)|`` of the docked point 2.3 m out at
    2.3 deg/s (~ 0.04^2 x 2.3 = 3.7e-3 m/s^2 before the Euler term)."""
    weak = dataclasses.replace(docking, actuators=ActuatorLimits(1e-4, 0.5))
    err = _refused(lambda: DockingProblem(weak), "[actuators] thrust_max_N = 0.0001 N",
                   "tumbling port", "m/s^2")  # fmt: skip
    F = _above(str(err), "[actuators] thrust_max_N")
    w = math.radians(2.3)
    assert F * math.sqrt(3.0) / 200.0 >= 0.5 * w**2 * 2.0  # the centripetal order
    ok = dataclasses.replace(docking, actuators=ActuatorLimits(1.05 * F, 0.5))
    _passes(lambda: DockingProblem(ok))


def test_docking_torque_cannot_rotate_with_the_target(docking: Any) -> None:
    weak = dataclasses.replace(docking, actuators=ActuatorLimits(5.0, 1e-6))
    err = _refused(lambda: DockingProblem(weak), "[actuators] torque_max_Nm", "N m")
    tau = _above(str(err), "[actuators] torque_max_Nm")
    ok = dataclasses.replace(docking, actuators=ActuatorLimits(5.0, 1.05 * tau))
    _passes(lambda: DockingProblem(ok))


def test_docking_final_phase_too_short_for_the_keep_out(docking: Any) -> None:
    """With 5 % of the nodes in the final phase of an 80 s horizon (4 s) the chaser cannot
    cross the 5.9 m from the inflated 8 m keep-out to the docked point."""
    c = docking.constraints
    tight = PathConstraints(c.keep_out, c.approach_cone, final_phase_fraction=0.05)
    spec = dataclasses.replace(docking, constraints=tight, horizon=Horizon.free(20.0, 80.0))
    err = _refused(lambda: DockingProblem(spec), "[keep_out] radius_m",
                   "final_phase_fraction", "[horizon] upper_s = 80 s")  # fmt: skip
    t_fix = _above(str(err), "[horizon] upper_s")
    ok = dataclasses.replace(spec, horizon=Horizon.free(20.0, 1.01 * t_fix))
    _passes(lambda: DockingProblem(ok))


# ------------------------------------------------------------------------------ slew, transfer
def test_slew_horizon_below_the_bang_bang_time_is_refused() -> None:
    spec = load_scenario(SCENARIOS / "min_time_slew.toml").spec
    _passes(lambda: RigidBodySlew(spec))
    short = dataclasses.replace(spec, horizon=Horizon.free(1.0, 5.0))
    err = _refused(lambda: RigidBodySlew(short), "[horizon] upper_s = 5 s",
                   "[actuators] torque_max_Nm", "[spacecraft] inertia_kgm2", "90 deg")  # fmt: skip
    t_fix = _above(str(err), "[horizon] upper_s")
    ok = dataclasses.replace(spec, horizon=Horizon.free(1.0, t_fix))
    _passes(lambda: RigidBodySlew(ok))


def test_transfer_horizon_too_short_is_refused() -> None:
    spec = load_scenario(SCENARIOS / "cw_transfer.toml").spec
    _passes(lambda: TransferProblem(spec))
    short = dataclasses.replace(spec, horizon=Horizon.fixed(300.0))
    err = _refused(lambda: TransferProblem(short), "[horizon] fixed_s = 300 s",
                   "[final] position_lvlh_m", "m/s^2")  # fmt: skip
    t_fix = _above(str(err), "[horizon] fixed_s")
    ok = dataclasses.replace(spec, horizon=Horizon.fixed(1.01 * t_fix))
    _passes(lambda: TransferProblem(ok))


# ------------------------------------------------------------------------------ failed solves
def test_binding_limits_name_the_limit_the_iterate_presses_against() -> None:
    """Thrust at its 5 N bound on 30 of 40 intervals binds; the torque (at 40 % of its
    limit) does not; a free horizon at upper_s binds; a norm limit is checked on |F|."""
    U = np.zeros((40, 6))
    U[:30, 0] = -5.0
    U[30:, 1] = 2.0
    U[:, 3:] = 0.2
    lims = (ControlLimit("[actuators] thrust_max_N", slice(0, 3), np.full(3, 5.0)),
            ControlLimit("[actuators] torque_max_Nm", slice(3, 6), np.full(3, 0.5)))
    found = binding_limits(U, 21.0, lims, Horizon.free(20.0, 21.0))
    assert found == ["[horizon] upper_s binds (T = 21 s = upper_s)",
                     "[actuators] thrust_max_N binds (at its limit on 30 of 40 intervals)"]
    assert binding_limits(U, 20.5, lims, Horizon.free(20.0, 21.0)) == found[1:]
    assert binding_limits(U, 21.0, lims[1:], Horizon.fixed(21.0)) == []
    ball = (ControlLimit("[actuators] thrust_max_N", slice(0, 3), np.array([3.0]), norm=True),)
    V = np.zeros((10, 3))
    V[:6] = [3.0 / math.sqrt(2.0), 3.0 / math.sqrt(2.0), 0.0]  # |F| = 3 N, no axis at 3 N
    assert binding_limits(V, 1.0, ball, Horizon.fixed(1.0)) == [
        "[actuators] thrust_max_N binds (at its limit on 6 of 10 intervals)"]


def test_vscmg_slew_too_short_for_the_cluster_is_refused_before_any_build(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 30 deg rest-to-rest slew of a 4-unit pyramid (hub 10/12/8 kg m^2, rotors 0.02 kg m^2
    at 300 rad/s in [200, 400], gimbal rates <= 1 rad/s, servo accelerations <= 4 / 2
    rad/s^2) within 0.5 s: the cluster's torque is at most
    4 (0.02 (2 + 400 x 1) + 0.010 x 4) = 32.32 N m, its momentum at most
    4 x 0.02 x 300 + 4 (0.02 x 400 + 0.010 x 1) = 56.04 N m s; on the 8 kg m^2 axis the rate
    cap 7.0 rad/s is not reached in 30 deg, so the bound is the bang-bang
    2 sqrt((pi/6) / (32.32/8)) = 0.720 s (Wie 2008 sec. 7.3). Refused before the VSCMG model
    is built, with the bound; the same slew with a 60 s horizon passes (its minimum time,
    measured in test_slew, is 2.82 s, above the bound)."""
    import ocp.problems.slew.vscmg as slew_vscmg
    from dynamics.vscmg import VscmgSpacecraft
    from dynamics.vscmg_geometry import pyramid_array
    from ocp.problems import Discretisation, SlewObjective
    from ocp.problems.slew import VscmgSlew, VscmgSlewSpec

    def reached(*_a: Any, **_k: Any) -> None:
        raise BuildReached

    monkeypatch.setattr(slew_vscmg, "vscmg_servo_model", reached)
    sc = VscmgSpacecraft(hub_mass=50.0, hub_inertia=np.diag([10.0, 12.0, 8.0]),
                         units=pyramid_array())  # fmt: skip
    half = math.radians(15.0)
    axis = np.array([0.0, 0.6, 0.8])
    qf = np.concatenate([[math.cos(half)], math.sin(half) * axis])

    def spec(upper_s: float) -> VscmgSlewSpec:
        return VscmgSlewSpec(
            sc, np.array([1.0, 0.0, 0.0, 0.0]), qf, rotor_speed0_rad_s=300.0,
            gimbal_rate_max_rad_s=1.0, rotor_speed_bounds_rad_s=(200.0, 400.0),
            gimbal_torque_max_Nm=1.0, rotor_torque_max_Nm=0.05, gimbal_accel_max_rad_s2=4.0,
            rotor_accel_max_rad_s2=2.0, horizon=Horizon.free(0.1, upper_s, 0.3),
            objective=SlewObjective.minimum_time(), discretisation=Discretisation(N=20),
        )  # fmt: skip

    bound = 2.0 * math.sqrt((math.pi / 6.0) / (32.32 / 8.0))
    err = _refused(lambda: VscmgSlew(spec(0.5)), "horizon upper_s = 0.5 s",
                   f"at least {bound:.4g} s", "32.3 N m", "56 N m s", "bang-coast-bang")
    assert "horizon upper_s" in err.keys
    slew_vscmg.check_vscmg_slew(spec(60.0))  # feasible: not refused
    assert bound < 2.8217
