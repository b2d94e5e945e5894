"""Lie-group interval maps in an NLP: the rigid-body slew with RKMK multiple shooting.

The slew's state is ``[q_wxyz, Om]``. With ``integrator = 'rkmk'`` each interval's end
attitude is ``q_k (x) quat_exp(theta)`` (Munthe-Kaas 1998), a unit quaternion to round-off
for a unit ``q_k``; RK4 (same tableau, same grid) adds a norm drift of order ``h^5`` per
step. Both are fourth order, so they find the same minimum time.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.integrators import rk_integrator
from ocp.problems import Discretisation, Horizon
from ocp.problems.slew.rigid import RigidBodySlew, RigidSlewSpec


def _solve(integrator: str) -> tuple[RigidBodySlew, object]:
    s = math.sin(1.2) / math.sqrt(3.0)
    spec = RigidSlewSpec(np.diag([10.0, 15.0, 20.0]), [1.0, 0.0, 0.0, 0.0],
                         [math.cos(1.2), s, s, s], 0.5, Horizon.free(5.0, 200.0, 40.0),
                         discretisation=Discretisation(30, n_substeps=1, integrator=integrator,
                                                       build="stages"))  # fmt: skip
    slew = RigidBodySlew(spec)
    return slew, slew.solve()


def _norm_error(Q: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.norm(Q, axis=1) - 1.0)))


def test_rkmk_keeps_the_quaternion_unit_along_the_solved_slew_while_rk4_drifts() -> None:
    _, rk = _solve("rk")
    slew, lie = _solve("rkmk")
    assert rk.success and lie.success  # type: ignore[attr-defined]
    assert "rkmk" in lie.nlp.transcription.describe()  # type: ignore[attr-defined]
    # the NLP's nodes
    assert _norm_error(lie.X[:, 0:4]) < 1e-12  # type: ignore[attr-defined]
    assert _norm_error(rk.X[:, 0:4]) > 1e-9  # type: ignore[attr-defined]
    # the solved controls chained through each step map from the initial state
    F = rk_integrator("rk", slew.ode, None, 1, "rk4")  # the engine's RK4 map
    for res in (lie, rk):
        step = res.nlp.transcription.step  # type: ignore[attr-defined]
        h = res.T / res.nlp.N  # type: ignore[attr-defined]
        x = res.X[0]  # type: ignore[attr-defined]
        Q = [x[0:4]]
        for u in res.U:  # type: ignore[attr-defined]
            out = F(x0=x, u=u, p=[], tf=h) if step is None else step(x0=x, u=u, p=[], dt=h)
            x = np.asarray(out["xf"], dtype=float).reshape(-1)
            Q.append(x[0:4])
        if step is None:
            assert _norm_error(np.array(Q)) > 1e-9
        else:
            assert _norm_error(np.array(Q)) < 1e-13
    assert abs(lie.T / rk.T - 1.0) < 1e-6  # type: ignore[attr-defined]
