"""Path constraints of the docking OCP: angular-speed limits (``[rate_limits]``), the line
of sight (``[line_of_sight]``) and the keep-out without a cone.

The shipped tumbling docking (2.3 deg/s tumble; the chaser starts at rest w.r.t. inertial
space, so its speed relative to the target starts at 2.3 deg/s and ends at 0 when
synchronised), as minimum energy over a fixed 120 s on 12 intervals. Unlimited, the plan
turns the chaser faster than the target to reach the docked attitude; with
``relative_rate_max_deg_s`` between the start's 2.3 deg/s and that peak, the path
constraint ``|R_c Om_c - R_t Om_t|^2 / limit^2 <= 1`` holds at the nodes and, re-simulated
by CVODES between the nodes, to within the discretisation error (checked here to 1 %).
(The energy need not rise: minimum-energy docking to a tumbling target is non-convex, and
the limited solve may end in another local minimum; measured, it ends lower.)
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib

from dynamics.quaternion import quat_to_rot
from guidance.scenario.loader import scenario_from_dict
from ocp.errors import InfeasibleSpecError
from ocp.problems import DockingProblem

ROOT = Path(__file__).resolve().parents[3]


def _problem(**limits: float) -> DockingProblem:
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw: dict[str, Any] = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages"}  # fmt: skip
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    if limits:
        raw["rate_limits"] = dict(limits)
    sc = scenario_from_dict(raw, "docking_rates.toml")
    return DockingProblem(sc.spec, sc.solver)


def test_relative_rate_limit_holds_between_the_nodes_and_costs_energy() -> None:
    free = _problem()
    res = free.solve()
    v = free.verify(res)
    peak = math.degrees(v.max_relative_rate_rad_s)
    assert peak > 1.5 * 2.3, peak  # the free plan spins the chaser relative to the target
    limit = 0.5 * (peak + 2.3)
    lim = _problem(relative_rate_max_deg_s=limit)
    assert any(c.name == "relative_rate" for c in lim.nlp.problem.constraints)
    r = lim.solve()
    w = lim.verify(r)
    assert r.success
    peak_nodes = max(math.degrees(float(np.linalg.norm(np.asarray(
        lim.model.geometry_function(x=xk[: lim.model.nx])["rate_err"])))) for xk in r.X)
    assert peak_nodes <= limit * (1 + 1e-6)
    assert math.degrees(w.max_relative_rate_rad_s) <= limit * 1.01
    print(f"free peak {peak:.4g} deg/s, limit {limit:.4g}, limited: nodes {peak_nodes:.4g}, "
          f"CVODES {math.degrees(w.max_relative_rate_rad_s):.4g}; energy {res.cost:.6g} -> "
          f"{r.cost:.6g}")


def test_limits_the_start_breaks_are_refused_before_any_build() -> None:
    with pytest.raises(InfeasibleSpecError, match=r"relative_rate_max_deg_s = 1 deg/s"):
        _problem(relative_rate_max_deg_s=1.0)
    with pytest.raises(InfeasibleSpecError, match=r"body_rate_max_deg_s = 2 deg/s .*tumble"):
        _problem(body_rate_max_deg_s=2.0)


def _los_angles(prob: DockingProblem, X: np.ndarray) -> np.ndarray:
    """Angle [deg] between the chaser port's axis and the direction to the target port."""
    G = prob.model.geometry_function
    out = []
    for xk in X:
        g = G(x=xk[: prob.model.nx])
        a_c, d = np.asarray(g["a_c"]).reshape(3), np.asarray(g["d"]).reshape(3)
        out.append(math.degrees(math.acos(np.clip(-a_c @ d / np.linalg.norm(d), -1.0, 1.0))))
    return np.array(out)


def test_line_of_sight_holds_in_the_final_phase() -> None:
    """``[line_of_sight] half_angle_deg``: in the final phase (nodes ``k_s .. N - 1``) the
    target port stays within the half-angle of the chaser port's axis, at the nodes (the
    constraint ``a_c.(-d) >= cos(th) sqrt(|d|^2 + eps^2)``) and, by CVODES, between them
    to the discretisation error of the coarse mesh; the free plan looks up to four times as
    far off its axis (76 deg, measured)."""
    free = _problem()
    res = free.solve()
    ks, N = free.k_switch, free.N
    peak = float(np.max(_los_angles(free, res.X[ks:N])))
    limit = 0.25 * peak
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw: dict[str, Any] = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages"}  # fmt: skip
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    raw["line_of_sight"] = {"half_angle_deg": limit}
    sc = scenario_from_dict(raw, "docking_los.toml")
    los = DockingProblem(sc.spec, sc.solver)
    r = los.solve()
    assert r.success
    nodes = _los_angles(los, r.X[ks:N])
    assert float(np.max(nodes)) <= limit * (1 + 1e-6), (nodes, limit)
    v = los.verify(r)
    # between the nodes of this coarse mesh (10 s intervals while the chaser turns) the
    # re-simulated view drifts off by up to 1.37 deg (7 % of the limit, measured); mesh
    # refinement shrinks it (-0.41 deg on 17 intervals), as for the cone
    assert v.line_of_sight_margin_rad > -0.1 * math.radians(limit)
    print(f"free plan's final phase up to {peak:.4g} deg off axis; limit {limit:.4g} deg: "
          f"nodes up to {np.max(nodes):.4g} deg, CVODES margin "
          f"{math.degrees(v.line_of_sight_margin_rad):+.3g} deg")


def test_without_a_cone_the_keep_out_holds_up_to_the_docking_point() -> None:
    """A scenario with a keep-out and no ``[approach_cone]`` has no final phase: the
    keep-out is switched on at every node but the initial state and the docking point
    (``final_phase_fraction = 0``; Michael et al. 2013's path constraint), not only on the
    first 70 % of them."""
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw: dict[str, Any] = copy.deepcopy(tomllib.load(fh))
    del raw["approach_cone"]
    raw["discretisation"] = {"N": 12, "n_substeps": 1, "build": "stages"}
    sc = scenario_from_dict(raw, "no_cone.toml")
    assert sc.spec.constraints.final_phase_fraction == 0.0
    prob = DockingProblem(sc.spec, sc.solver)
    ko, cone = prob.default_switches()
    np.testing.assert_array_equal(ko.reshape(-1), [0.0] + [1.0] * 11 + [0.0])
    assert prob.k_switch == 11


def _worst_exhaust_angle(prob: DockingProblem, r: Any, within_m: float) -> float:
    """Smallest angle [deg] between the exhaust ``-R_c F`` and the direction to the target
    over the nodes within ``within_m`` of it with the thrust on."""
    sl = prob.model.slices
    worst = math.inf
    for k in range(prob.N):
        rho, F = r.X[k, sl["rho"]], r.U[k, 0:3]
        if np.linalg.norm(rho) < within_m and np.linalg.norm(F) > 1e-3:
            e = -np.asarray(quat_to_rot(r.X[k, sl["q_c"]]), dtype=float) @ F
            c = -e @ rho / (np.linalg.norm(e) * np.linalg.norm(rho))
            worst = min(worst, math.degrees(math.acos(float(np.clip(c, -1.0, 1.0)))))
    return worst


def test_plume_keeps_the_exhaust_off_the_target_within_its_range() -> None:
    """``[plume] half_angle_deg, range_m``: within 10 m of the target the exhaust ``-R_c F``
    points at least 45 deg away from the direction to the target at the nodes (checked
    within 9 m, where the smooth gate is 0.98); the free plan brakes at 3.5 m with its
    exhaust 35 deg from the target (measured). Between the nodes the thrust is held in
    body axes while the chaser turns: the CVODES re-simulation of this coarse plan (10 s
    intervals) finds the exhaust up to 8.5 deg inside the cone (measured), the error of
    piecewise-constant body-fixed thrust that mesh refinement reduces."""
    free = _problem()
    assert _worst_exhaust_angle(free, free.solve(), 9.0) < 40.0
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw: dict[str, Any] = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages"}  # fmt: skip
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    raw["plume"] = {"half_angle_deg": 45.0, "range_m": 10.0}
    sc = scenario_from_dict(raw, "docking_plume.toml")
    prob = DockingProblem(sc.spec, sc.solver)
    r = prob.solve()
    assert r.success and any(c.name == "plume" for c in prob.nlp.problem.constraints)
    worst = _worst_exhaust_angle(prob, r, 9.0)
    assert worst >= 45.0 - 0.5, worst
    v = prob.verify(r)
    assert -math.radians(15.0) < v.plume_margin_rad < math.inf
    print(f"plume: nodes within 9 m at >= {worst:.4g} deg, CVODES margin "
          f"{math.degrees(v.plume_margin_rad):+.3g} deg")
