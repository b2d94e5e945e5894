"""RKMK in the docking transcription: ``[discretisation] integrator = "rkmk"``.

The docking state holds two unit quaternions, the chaser's ``q_c`` and the target's ``q_t``
(``ocp.problems.docking.model``). With RKMK on the product group SO(3) x SO(3) (Munthe-Kaas,
BIT 38 (1998); ``dynamics.lie_integrators.rkmk_integrator`` with two blocks) each interval's
end attitudes are the node's times a group exponential, so both stay unit to round-off
along the solved trajectory; RK4 (same tableau, same grid) adds a norm drift of order
``(h |w|)^6`` per step (its stability function on a skew matrix has modulus
``1 - (h w)^6 / 144 + ...``). The shipped tumbling docking, as minimum energy over a
fixed 120 s on 12 intervals of one step (``h |w_t| = 0.4 rad`` for the 2.3 deg/s tumble):
the two schemes are fourth order and find the same optimum to the discretisation error.
At the NLP's nodes the RKMK quaternions are unit up to the solver's gap residual (its
primal tolerance), the chained map itself to round-off.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from dynamics.integrators import rk_integrator
from guidance.scenario.loader import scenario_from_dict
from ocp.problems import DockingProblem
from ocp.result import OcpResult

ROOT = Path(__file__).resolve().parents[3]


def _solve(integrator: str) -> tuple[DockingProblem, OcpResult]:
    with open(ROOT / "scenarios" / "docking_tumbling.toml", "rb") as fh:
        raw: dict[str, Any] = copy.deepcopy(tomllib.load(fh))
    raw["discretisation"] = {"N": 12, "method": "multiple_shooting", "n_substeps": 1,
                             "build": "stages", "integrator": integrator}  # fmt: skip
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 120.0}
    sc = scenario_from_dict(raw, f"docking_{integrator}.toml")
    prob = DockingProblem(sc.spec, sc.solver)
    return prob, prob.solve()


def _norm_error(X: np.ndarray, prob: DockingProblem) -> float:
    sl = prob.model.slices
    return max(float(np.max(np.abs(np.linalg.norm(X[:, sl[k]], axis=1) - 1.0)))
               for k in ("q_c", "q_t"))  # fmt: skip


def test_rkmk_keeps_both_docking_quaternions_unit_along_the_solved_trajectory() -> None:
    prob, rk = _solve("rk")
    lie_prob, lie = _solve("rkmk")
    assert rk.success and lie.success
    assert "rkmk rk4 x 1 on 2 quaternion blocks" in lie.nlp.transcription.describe()
    # the NLP's nodes: RKMK's are off the unit sphere only by the solver's gap residual
    # (its primal tolerance), RK4's by the drift of its map (measured 1.5e-9 vs 3.7e-4)
    assert _norm_error(lie.X, lie_prob) <= 2.0 * lie.violations["dynamics"] + 1e-12
    assert _norm_error(rk.X, prob) > 1e-5
    # the solved controls chained through each interval map from the initial state
    p = np.asarray(rk.nlp._p_ode_fn(rk.nlp._node_params(rk.parameters, 0)), dtype=float)
    F = rk_integrator("rk", rk.nlp.problem.ode, None, 1, "rk4")
    h = 120.0 / 12
    for res, problem in ((lie, lie_prob), (rk, prob)):
        step = res.nlp.transcription.step
        x = res.X[0]
        X = [x]
        for u in res.U:
            out = F(x0=x, u=u, p=p, tf=h) if step is None else step(x0=x, u=u, p=p, dt=h)
            x = np.asarray(out["xf"], dtype=float).reshape(-1)
            X.append(x)
        err = _norm_error(np.array(X), problem)
        assert (err < 1e-13) if step is not None else (err > 1e-5), err
    # the same optimum to the discretisation error (measured 161.33 vs 161.19, 9e-4)
    assert abs(lie.cost / rk.cost - 1.0) < 1e-2
