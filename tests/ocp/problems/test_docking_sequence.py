"""Docking as a sequence of phases (ocp.problems.docking.sequence, .schedule): appendage
keep-out ellipsoids, the attitude-error limit, a hold at a station fixed in the target's
port frame, and approach / hold / final approach as three phases of free durations.

Physics checked: a transfer whose straight line crosses an appendage ellipsoid goes around
it (nodes and CVODES samples outside) while the same transfer without it passes through;
during a hold on the port axis of a target spinning about a principal axis the thrust
supplies the centripetal acceleration ``(w - n)^2 r`` plus the Clohessy-Wiltshire terms
(equations.md §3: ``x'' = 3 n^2 x + 2 n y' + a_x``, ``y'' = -2 n x' + a_y``,
``z'' = -n^2 z + a_z``); a hold only adds constraints, so approach / hold / final is no
faster than approach / final.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_docking import make_spec

from dynamics.quaternion import quat_to_rot
from ocp.errors import OcpDefinitionError
from ocp.problems import (
    ActuatorLimits,
    ApproachCone,
    ChaserInitialState,
    Discretisation,
    DockingObjective,
    Horizon,
    KeepOutZone,
    PathConstraints,
    PortGeometry,
    TargetInitialState,
    TargetOrbit,
    TerminalConditions,
    resimulate,
)
from ocp.problems.docking.phased import PhasedDocking
from ocp.problems.docking.problem import DockingProblem, cone_distance, keep_out_margins
from ocp.problems.docking.schedule import node_masks, sample_masks
from ocp.problems.docking.sequence import PhaseSequenceDocking
from ocp.problems.docking.spec import DockingPhase, HoldStation

#: The chaser already turned to its docked attitude (body x, its port axis, along LVLH -y).
Q_DOCKED = [math.cos(-math.pi / 4), 0.0, 0.0, math.sin(-math.pi / 4)]
#: A solar array: a slab along the target's body x, offset 7 m from its CM.
ARRAY = KeepOutZone([5.0, 2.0, 2.0], "target_body", 0.1, centre_m=[7.0, 0.0, 0.0],
                    name="solar_array")  # fmt: skip


def _array_margins(p: DockingProblem, X: np.ndarray) -> np.ndarray:
    G = p.model.geometry_function
    rho_t = np.array([np.asarray(G(x=x)["rho_t"]).ravel() for x in X])
    return keep_out_margins(ARRAY, X[:, 0:3], rho_t)


@pytest.mark.parametrize("with_array", [False, True])
def test_a_transfer_goes_around_an_appendage_ellipsoid(with_array: bool) -> None:
    """From behind the array (15, -10, 1.5) m to the +y port of a still target, minimum
    energy over 80 s, N = 16: without the array the path crosses it (CVODES margin
    -0.51 m measured); with it every node is outside the inflated zone and every CVODES
    sample outside the true one (+0.136 m measured; 31 iterations, 3 s). The start sits
    1.5 m above the array's plane: in the plane the two ways round are symmetric (a
    saddle on which IPOPT crawls)."""
    cons = PathConstraints(None, None, 0.0, keep_out_ellipsoids=(ARRAY,) if with_array else ())
    spec = make_spec(target_state=TargetInitialState([1, 0, 0, 0], [0, 0, 0]),
                     chaser_state=ChaserInitialState([15.0, -10.0, 1.5], q_lvlh_wxyz=Q_DOCKED),
                     discretisation=Discretisation(N=16, n_substeps=2),
                     horizon=Horizon.fixed(80.0), constraints=cons)  # fmt: skip
    p = DockingProblem(spec)
    res = p.solve()
    v = p.verify(res, per_interval=20)
    between = float(np.min(_array_margins(p, v.X)))
    if not with_array:
        assert between < -0.1  # the straight-ish path cuts through the array
        return
    nodes = _array_margins(p, res.X)
    inflated = ARRAY.margin_fraction * float(np.min(ARRAY.semi_axes_m))
    assert np.min(nodes[1:-1]) >= inflated - 1e-6  # the NLP's inflated zone, at the nodes
    assert between >= 0.0
    assert v.keep_out_margins_m["solar_array"] == pytest.approx(between, abs=1e-9)
    assert v.keep_out_margin_m == v.keep_out_margins_m["solar_array"]
    assert v.terminal_position_error_m < 5e-3


def test_hold_thrust_is_the_centripetal_requirement() -> None:
    """Hold 35 s at h = 10 m out on the port axis of a target spinning at w = 2 deg/s about
    its principal axis along the orbit normal (LVLH z), then 40 s to dock (CW model, the
    chaser port at its CM so the station is the CM's). In LVLH the station turns at
    ``W = w - n`` on a circle of radius r = 11.5 m: ``rho'' = -W^2 rho``, so the thrust
    acceleration is ``-W^2 rho - f_CW(rho, v)`` (|.| ~ W^2 r = 0.0131 m/s^2). Measured,
    per hold interval, with tolerances 1 mm / 0.1 mm/s: relative error 2.9 % on the first
    interval (from the given start), 0.45 % on the others; between the nodes the hold is
    kept to 1.2 mm and 0.58 mm/s."""
    w = math.radians(2.0)
    orbit = TargetOrbit.circular(6778e3)
    n = math.sqrt(orbit.mu_m3_s2 / orbit.semi_major_axis_m**3)
    W, h, r_t = w - n, 10.0, np.array([1.5, 0.0, 0.0])
    rho0 = r_t + [h, 0.0, 0.0]
    hold = HoldStation([h, 0.0, 0.0], 1e-3, 1e-4)
    Nh, Nf = 6, 6
    phases = (DockingPhase("hold", Nh, (35.0, 35.0), (), hold),
              DockingPhase("final", Nf, (35.0, 35.0), ("cone",)))  # fmt: skip
    spec = make_spec(
        orbit=orbit, target_state=TargetInitialState([1, 0, 0, 0], [0, 0, w]),
        chaser_state=ChaserInitialState(rho0, np.cross([0.0, 0.0, W], rho0)),
        chaser_port=PortGeometry([0, 0, 0], [1, 0, 0], [0, 0, 1], "chaser_port"),
        target_port=PortGeometry(r_t, [1, 0, 0], [0, 0, 1], "target_port"),
        terminal=TerminalConditions("port"), model="cw",
        actuators=ActuatorLimits(thrust_max_N=10.0, torque_max_Nm=0.5),
        constraints=PathConstraints(None, ApproachCone(math.radians(30.0))),
        horizon=Horizon.fixed(70.0), discretisation=Discretisation(N=Nh + Nf, n_substeps=2),
        phases=phases,
    )  # fmt: skip
    # fixed durations in the ratio of the nodes: the single grid with the phases' masks is
    # the two-phase problem itself (one NLP, no homotopy: minimum energy, fixed horizon)
    p = DockingProblem(spec)
    res = p.solve()
    held = res
    mass = spec.chaser.mass_kg
    errors = []
    for k in range(Nh):
        x = 0.5 * (held.X[k] + held.X[k + 1])
        Rc = np.asarray(quat_to_rot(x[6:10]), dtype=float)
        a_thrust = Rc @ held.U[k, 0:3] / mass
        rho, v = x[0:3], x[3:6]
        f_cw = np.array([3 * n**2 * rho[0] + 2 * n * v[1], -2 * n * v[0], -(n**2) * rho[2]])
        need = -(W**2) * np.array([rho[0], rho[1], 0.0]) - f_cw
        errors.append(np.linalg.norm(a_thrust - need) / (W**2 * np.linalg.norm(rho[:2])))
    assert max(errors) < 0.05 and float(np.median(errors)) < 0.01
    v = p.verify(res, per_interval=20)  # the hold between the nodes (CVODES)
    assert v.hold_position_error_m < 5e-3 and v.hold_velocity_error_m_s < 1e-3
    assert v.terminal_position_error_m < 5e-3


def test_approach_hold_final_is_no_faster_than_approach_final() -> None:
    """Minimum time from (3, -18, 1.5) m, keep-out sphere 8 m, cone 20 deg; the hold
    10 ... 60 s at 10 m out on the tumbling port's axis. Measured (N = 6 + 2 + 4, RK4 x 3):
    two phases T = 67.3 s (43.7 + 23.6 s); three phases T = 89.0 s (48.0 + 10.0 + 31.0 s:
    the hold at its lower bound). CVODES, phase by phase: keep-out > 0 in the approach and
    the hold, the cone holds in the final approach up to its last interval, the terminal
    port error below 1 cm; 33 s in all on the loaded shared machine."""
    hz = Horizon.free(20.0, 1000.0)
    start = ChaserInitialState([3.0, -18.0, 1.5])
    Na, Nh, Nf = 6, 2, 4
    d = dict(method="multiple_shooting", n_substeps=3)
    cone = ApproachCone(math.radians(20.0))
    two = make_spec(chaser_state=start, horizon=hz, objective=DockingObjective.minimum_time(),
                    discretisation=Discretisation(N=Na + Nf, **d),
                    constraints=PathConstraints(KeepOutZone(8.0), cone, Nf / (Na + Nf)))
    T2 = PhasedDocking(two).solve().result.T
    phases = (DockingPhase("approach", Na, (5.0, 600.0), ("keep_out",)),
              DockingPhase("hold", Nh, (10.0, 60.0), ("keep_out",),
                           HoldStation([0.0, 10.0, 0.0], 0.05, 0.005)),
              DockingPhase("final", Nf, (5.0, 300.0), ("cone",)))  # fmt: skip
    three = make_spec(chaser_state=start, horizon=hz, objective=DockingObjective.minimum_time(),
                      discretisation=Discretisation(N=Na + Nh + Nf, **d), phases=phases,
                      constraints=PathConstraints(KeepOutZone(8.0), cone))  # fmt: skip
    seq = PhaseSequenceDocking(three)
    sol = seq.solve(one_grid=False)
    res = sol.phased
    assert res.success and max(res.violations.values()) < 1e-5  # IPOPT's bound relaxation
    assert res.T >= T2 - 1e-6
    assert sol.durations_s["hold"] >= 10.0 - 1e-5
    p = seq.single
    G = p.model.geometry_function
    x = res.phase(0).X[0]
    for name in ("approach", "hold", "final"):
        ph = res.phase(name)
        _, X, _ = resimulate(p.ode, x, ph.T, ph.U, per_interval=20)
        x = X[-1]
        if name == "hold":  # the station between the nodes: within twice its tolerance
            d_t = np.array([np.asarray(G(x=xk)["d_t"]).ravel() for xk in X])
            assert np.max(np.linalg.norm(d_t - [0.0, 10.0, 0.0], axis=1)) < 2 * 0.05
        if name != "final":
            assert np.min(np.linalg.norm(X[:, 0:3], axis=1)) > 8.0
            continue
        geo = [G(x=xk) for xk in X[:-20]]  # the last interval ends at the apex
        a_t = np.array([np.asarray(g["a_t"]).ravel() for g in geo])
        dd = np.array([np.asarray(g["d"]).ravel() for g in geo])
        assert np.min(cone_distance(cone.half_angle_rad, a_t, dd)) > -5e-3
        assert float(np.linalg.norm(np.asarray(G(x=x)["d"]))) < 1e-2


def test_masks_put_each_constraint_on_its_phases_nodes() -> None:
    """Junction nodes belong to both phases; the keep-out skips node 0, the cone node N."""
    phases = (DockingPhase("a", 3, (1.0, 2.0), ("keep_out",)),
              DockingPhase("h", 2, (1.0, 2.0), ("keep_out", "rate_limits"),
                           HoldStation([0.0, 5.0, 0.0])),
              DockingPhase("f", 2, (1.0, 2.0), ("cone", "attitude_error")))  # fmt: skip
    m = node_masks(phases)
    assert m["keep_out_active"].ravel().tolist() == [0, 1, 1, 1, 1, 1, 0, 0]
    assert m["rate_limits_active"].ravel().tolist() == [0, 0, 0, 1, 1, 1, 0, 0]
    assert m["hold_active"].ravel().tolist() == [0, 0, 0, 1, 1, 1, 0, 0]
    assert m["cone_active"].ravel().tolist() == [0, 0, 0, 0, 0, 1, 1, 0]
    assert m["attitude_error_active"].ravel().tolist() == [0, 0, 0, 0, 0, 1, 1, 0]
    assert m["hold_station"][4].tolist() == [0.0, 5.0, 0.0]
    t_nodes = np.arange(8.0)
    s = sample_masks(phases, np.array([0.5, 3.5, 5.5, 6.5]), t_nodes)
    assert s["keep_out"].tolist() == [True, True, False, False]
    assert s["cone"].tolist() == [False, False, True, False]  # after node N - 1: the apex


def test_attitude_error_limit_binds_in_the_final_phase() -> None:
    """The port axis within 10 deg of the docked direction -a_t on the final phase (minimum
    energy, 200 s, N = 20). Measured: without the limit the final phase's nodes turn the
    port axis up to 88.6 deg away; with it the largest node angle sits on the tightened
    limit (10 - 1 deg margin: the constraint binds) and the CVODES samples stay within
    10 deg."""
    limit, margin = math.radians(10.0), math.radians(1.0)
    spec = make_spec(discretisation=Discretisation(N=20, n_substeps=2),
                     constraints=PathConstraints(KeepOutZone(8.0), ApproachCone(math.radians(20.0)),
                                                 attitude_error_max_rad=limit,
                                                 attitude_error_margin_rad=margin))  # fmt: skip
    p = DockingProblem(spec)
    res = p.solve()
    G = p.model.geometry_function
    dots = [-float(np.dot(np.asarray(G(x=x)["a_c"]).ravel(), np.asarray(G(x=x)["a_t"]).ravel()))
            for x in res.X[p.k_switch : -1]]  # fmt: skip
    worst = math.acos(min(1.0, min(dots)))
    assert worst == pytest.approx(limit - margin, abs=1e-5)
    v = p.verify(res, per_interval=20)
    assert 0.0 <= v.attitude_error_margin_rad <= margin + 1e-6


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (dict(phases=(DockingPhase("a", 40, (200.0, 200.0), ("plume",)),)),
         "no such constraint"),
        (dict(phases=(DockingPhase("a", 30, (200.0, 200.0)),)), "sum of the phases"),
        (dict(phases=(DockingPhase("a", 40, (1.0, 400.0)),)), "within the horizon"),
    ],
)
def test_phase_specs_are_checked(changes: dict, match: str) -> None:
    with pytest.raises(OcpDefinitionError, match=match):
        make_spec(**changes)


def test_appendage_names_and_start_inside_are_refused() -> None:
    with pytest.raises(OcpDefinitionError, match="repeated"):
        PathConstraints(keep_out_ellipsoids=(ARRAY, ARRAY))
    with pytest.raises(OcpDefinitionError, match="reserved"):
        PathConstraints(keep_out_ellipsoids=(KeepOutZone(2.0),))
    inside = KeepOutZone([5.0, 5.0, 5.0], "lvlh", centre_m=[10.0, -60.0, 5.0], name="boom")
    with pytest.raises(OcpDefinitionError, match="boom"):
        make_spec(constraints=PathConstraints(KeepOutZone(8.0), keep_out_ellipsoids=(inside,)))
