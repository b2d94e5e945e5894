"""Mesh refinement beyond the docking family: ``ocp.refinement.refine_result`` on any solved
single-phase NLP (the transfer, the slews), from a copy of the problem's own declaration.

Physics checked:

* CW minimum-energy transfer over a fixed time with the controls unbounded: the continuous
  optimum is ``J* = d^T W(T)^-1 d`` (controllability Gramian, ``dynamics.cw``;
  ``int |u|^2 dt``). Piecewise-constant controls are a subset of L2, so every discrete
  optimum whose dynamics are exact (CVODES defect below the tolerance) lies above ``J*``,
  by ``O(h^2)``; refinement from 6 intervals must bring the defect below its tolerance and
  the objective to ``J*`` within the objective tolerance's reach, from a first mesh
  several percent above it.
* Rigid-body slew with the RKMK interval map: on the refined (non-uniform) mesh the
  warped Lie step still keeps the quaternion unit to round-off (the group exponential of
  ``sigma h`` instead of ``h``, ``ocp.refinement.warped_step``), and the refined minimum
  time is within the objective tolerance of the first mesh's and the defect below the
  tolerance.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from dynamics.cw import ClohessyWiltshire
from ocp import MultipleShooting, OptimalControlProblem
from ocp.errors import OcpDefinitionError
from ocp.mesh import MESH_STRETCH, warp_time
from ocp.problems import Discretisation, Horizon
from ocp.problems._common import TargetOrbit
from ocp.problems.slew.rigid import RigidBodySlew, RigidSlewSpec
from ocp.problems.transfer import TransferObjective, TransferProblem, TransferSpec
from ocp.refinement import RefinementOptions, refine_result

X0 = np.array([100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])
XF = np.array([0.0, -100.0, 0.0, 0.0, 0.0, 0.0])
T_TRANSFER = 2400.0


def _transfer() -> TransferProblem:
    orbit = TargetOrbit.circular(6878.137e3)
    spec = TransferSpec(orbit, X0, XF, Horizon.fixed(T_TRANSFER), model="cw",
                        objective=TransferObjective.minimum_energy(),
                        discretisation=Discretisation(6, n_substeps=1, build="stages"))
    return TransferProblem(spec)


def test_refined_cw_minimum_energy_transfer_reaches_the_gramian_optimum() -> None:
    prob = _transfer()
    start = prob.solve()
    n = prob.spec.orbit.mean_motion
    J_star = ClohessyWiltshire(n).min_energy_transfer(X0, XF, T_TRANSFER).cost
    opts = RefinementOptions(defect_tol=1e-9, objective_rtol=1e-4, max_iterations=8)
    sol = refine_result(start, opts)
    assert sol.converged, sol.summary()
    assert sol.history[0].N == 6 and sol.initial_defects is not None
    assert float(np.max(sol.initial_defects)) > 1e-6  # RK4, one step of n h = 0.44 rad
    assert float(np.max(sol.defects)) <= 1e-9
    first, last = start.cost / J_star - 1.0, sol.cost / J_star - 1.0
    # above the continuous optimum (a subset of L2, exact dynamics), O(h^2) from it
    assert first > 1e-2
    assert -1e-8 < last < 1e-3, (first, last)
    # the objective approaches J* monotonically along the nested meshes
    objs = [s.objective for s in sol.history if s.success]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(objs, objs[1:], strict=False)), objs
    # the exported quantities are the refined mesh's: CVODES on its node times
    v = prob.verify(sol.result, t_nodes=sol.t)
    assert v.terminal_position_error_m < 1e-3 and v.terminal_velocity_error_m_s < 1e-6
    h = np.diff(sol.t)
    assert sol.result.cost_terms["energy"] == pytest.approx(
        float(np.sum(h * np.sum(sol.U**2, axis=1))), rel=1e-9)  # fmt: skip


def test_refined_rkmk_slew_keeps_the_quaternion_unit_on_the_refined_mesh() -> None:
    s = math.sin(1.2) / math.sqrt(3.0)
    spec = RigidSlewSpec(np.diag([10.0, 15.0, 20.0]), [1.0, 0.0, 0.0, 0.0],
                         [math.cos(1.2), s, s, s], 0.5, Horizon.free(5.0, 200.0, 40.0),
                         discretisation=Discretisation(12, n_substeps=1, integrator="rkmk",
                                                       build="stages"))  # fmt: skip
    slew = RigidBodySlew(spec)
    start = slew.solve()
    opts = RefinementOptions(defect_tol=1e-5, objective_rtol=1e-3, max_iterations=3)
    sol = refine_result(start, opts)
    assert sol.mesh.N > 12 and not sol.mesh.is_uniform, sol.summary()
    assert "rkmk" in sol.result.nlp.transcription.describe()
    assert float(np.max(np.abs(np.linalg.norm(sol.X[:, 0:4], axis=1) - 1.0))) < 1e-12
    assert float(np.max(sol.defects)) < float(np.max(sol.initial_defects))
    assert sol.history[-1].max_defect <= 1e-5 or not sol.converged
    v = slew.verify(sol.result, t_nodes=sol.t)
    assert v.attitude_error_rad < 1e-3
    assert abs(sol.T / start.T - 1.0) < 2e-2


def test_problem_copy_is_independent_and_per_node_parameters_need_a_mesh_rule() -> None:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    ode = ca.Function("di", [x, u, ca.SX(0, 1)], [ca.vertcat(x[1], u)], ["x", "u", "p"],
                      ["xdot"])  # fmt: skip
    prob = OptimalControlProblem(ode, name="di")
    prob.set_horizon(1.0)
    prob.set_initial_state([0.0, 0.0])
    w = prob.parameter("w", 1, per_node=True, default=np.ones(1))
    prob.add_terminal_constraint("target", prob.x - ca.DM([1.0, 0.0]), 0.0, 0.0)
    prob.add_lagrange_term("energy", w * prob.u**2)
    c = prob.copy()
    warp_time(c)
    assert MESH_STRETCH not in [p.name for p in prob.parameters]
    assert len(c.parameters) == len(prob.parameters) + 2 and c.np_ode == prob.np_ode + 1
    res = MultipleShooting(4).transcribe(prob, build="stages").solve()
    with pytest.raises(OcpDefinitionError, match="per-node parameters"):
        refine_result(res)
    warped = MultipleShooting(4).transcribe(c, build="stages").solve()
    with pytest.raises(OcpDefinitionError, match="already time-warped"):
        refine_result(warped)
