"""Line of sight, plume impingement and rate limits inside a phase, in a solve.

Two phases on one grid with fixed durations (minimum energy over 200 s from 61 m, the
module's docking case of test_docking: approach 12 intervals / 120 s with the keep-out,
final 8 intervals / 80 s with the 20 deg cone). The approach lists the rate limits
(``|R_c Om_c - R_t Om_t| <= 2.5 deg/s``, ``|Om_c| <= 3.5 deg/s``) and the plume (no
exhaust within 70 deg of the target inside 100 m); the final lists the line of sight (the
target port within 30 deg of the chaser port's axis). Without them (the same solve), each
would be violated in the phase that lists it (measured at the nodes: relative rate 3.54
deg/s, body rate 5.12 deg/s, exhaust 66.6 deg from the target in the approach; line of
sight 117.6 deg off in the final). With them, at the nodes of the listing phase each holds
to the solver tolerance (measured: the relative rate and the line of sight on their
bounds), while in the other phase the quantity exceeds its limit (relative rate 3.28
deg/s in the final; exhaust 34.5 deg from the target in the final; line of sight 100 deg
off in the approach): the masks put each constraint on its own phase only. The body-rate
limit stays slack in the final phase too (2.29 deg/s at docking, the tumble), so it is
shown by the first solve only.

Between the nodes (CVODES) the rate limits have no NLP margin: the relative rate overshoots
its bound by 8.5e-7 of it (measured), checked here against a stated 1e-5 of the limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_docking import make_spec

from dynamics.quaternion import quat_to_rot
from ocp.problems import ApproachCone, Discretisation, KeepOutZone, PathConstraints
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.spec import DockingPhase
from ocp.result import OcpResult

NA, NF = 12, 8  # intervals of the approach and the final approach
REL, BODY = math.radians(2.5), math.radians(3.5)  # rad/s
PLUME, PLUME_RANGE = math.radians(70.0), 100.0  # rad, m
LOS = math.radians(30.0)  # rad
NODE_TOL = 1e-6  # rad or rad/s: IPOPT's tolerance at the nodes
RATE_TOL = 1e-5  # of the limit: the rates between the nodes (no NLP margin)


def _problem(listed: bool) -> DockingProblem:
    a, f = (("rate_limits", "plume"), ("line_of_sight",)) if listed else ((), ())
    phases = (DockingPhase("approach", NA, (120.0, 120.0), ("keep_out", *a)),
              DockingPhase("final", NF, (80.0, 80.0), ("cone", *f)))  # fmt: skip
    extra = dict(body_rate_max_rad_s=BODY, relative_rate_max_rad_s=REL,
                 plume_half_angle_rad=PLUME, plume_range_m=PLUME_RANGE,
                 line_of_sight_half_angle_rad=LOS) if listed else {}  # fmt: skip
    cons = PathConstraints(KeepOutZone(8.0), ApproachCone(math.radians(20.0)), **extra)
    return DockingProblem(make_spec(discretisation=Discretisation(N=NA + NF, n_substeps=2),
                                    phases=phases, constraints=cons))  # fmt: skip


def _node_quantities(p: DockingProblem, res: OcpResult) -> dict[str, np.ndarray]:
    """Per node: |Om_c|, the relative rate [rad/s], the line-of-sight angle [rad]; per
    interval: the exhaust's angle from the target [rad] (pi with the thrust off)."""
    G, sl = p.model.geometry_function, p.model.slices
    geo = [G(x=x) for x in res.X]
    d = np.array([np.asarray(g["d"]).ravel() for g in geo])
    a_c = np.array([np.asarray(g["a_c"]).ravel() for g in geo])
    los = np.arccos(np.clip(-np.einsum("ki,ki->k", a_c, d)
                            / np.maximum(np.linalg.norm(d, axis=1), 1e-300), -1.0, 1.0))
    plume = np.full(res.U.shape[0], math.pi)
    for k, (x, u) in enumerate(zip(res.X[:-1], res.U, strict=True)):
        q = x[sl["q_c"]] / np.linalg.norm(x[sl["q_c"]])
        e = -np.asarray(quat_to_rot(q), dtype=float) @ u[0:3]  # exhaust, LVLH
        rho = x[sl["rho"]]
        if np.linalg.norm(e) > 1e-6 and np.linalg.norm(rho) <= PLUME_RANGE:
            plume[k] = math.acos(np.clip(-e @ rho / (np.linalg.norm(e)
                                                     * np.linalg.norm(rho)), -1.0, 1.0))
    return {
        "body": np.linalg.norm(res.X[:, sl["Om_c"]], axis=1),
        "rel": np.array([np.linalg.norm(np.asarray(g["rate_err"]).ravel()) for g in geo]),
        "los": los, "plume": plume,
    }  # fmt: skip


@pytest.fixture(scope="module")
def solves() -> tuple[dict[str, np.ndarray], DockingProblem, OcpResult]:
    free = _problem(False)
    base = _node_quantities(free, free.solve())
    p = _problem(True)
    return base, p, p.solve()


def test_without_them_each_constraint_would_be_violated_in_its_phase(solves) -> None:
    base, _, _ = solves
    app, fin = slice(0, NA + 1), slice(NA, NA + NF)  # nodes; the final's up to N - 1
    assert np.max(base["rel"][app]) > REL * 1.2
    assert np.max(base["body"][app]) > BODY * 1.2
    assert np.min(base["plume"][:NA]) < PLUME - math.radians(2.0)
    assert np.max(base["los"][fin]) > LOS * 2.0


def test_each_constraint_holds_in_its_phase_and_not_in_the_other(solves) -> None:
    _, p, res = solves
    assert res.success
    q = _node_quantities(p, res)
    app_nodes, fin_nodes = slice(0, NA + 1), slice(NA, NA + NF)  # junction node NA in both
    # the listing phase: within the limit at its nodes (and on it: the constraint binds)
    assert np.max(q["rel"][app_nodes]) <= REL + NODE_TOL
    assert np.max(q["rel"][app_nodes]) == pytest.approx(REL, abs=1e-4)
    assert np.max(q["body"][app_nodes]) <= BODY + NODE_TOL
    assert np.min(q["plume"][:NA]) >= PLUME - NODE_TOL
    assert np.max(q["los"][fin_nodes]) <= LOS + NODE_TOL
    assert np.max(q["los"][fin_nodes]) == pytest.approx(LOS, abs=1e-4)
    # the other phase: the same quantity beyond the limit somewhere (the mask is off there)
    assert np.max(q["rel"][NA + 1 :]) > REL * 1.1
    assert np.min(q["plume"][NA:]) < PLUME - math.radians(10.0)
    assert np.max(q["los"][1:NA]) > LOS * 2.0
    # between the nodes (CVODES), on each phase's own samples
    v = p.verify(res, per_interval=20)
    assert v.max_relative_rate_rad_s <= REL * (1.0 + RATE_TOL)
    assert v.max_body_rate_rad_s <= BODY * (1.0 + RATE_TOL)
    assert v.plume_margin_rad >= 0.0
    assert v.terminal_position_error_m < 5e-3
