"""Docking approach and final approach as two phases of free durations
(ocp.problems.docking.phased).

With the phases on the single grid's split (``N_approach = k_s``, ``N_final = N - k_s``)
the single-grid optimum is a feasible point of the two-phase NLP (both phases at its step
``T / N``), so the two-phase minimum time started there is no longer (a restriction of
the switching time to ``(1 - f) T`` can only cost time); the keep-out holds during the
approach and the cone during the final approach between the nodes (CVODES).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_docking import make_spec

from ocp.errors import OcpDefinitionError
from ocp.problems import Discretisation, DockingObjective, Horizon, resimulate
from ocp.problems.docking.phased import PhasedDocking
from ocp.problems.docking.problem import cone_distance


def test_free_switch_is_no_slower_than_the_node_fraction_split() -> None:
    """N = 8 (2 RK4 substeps), minimum time. Measured: single grid T = 101.73 s with the
    switch at 76.30 s; two phases T = 101.70 s, switch at 76.70 s (31 iterations);
    CVODES margins between the nodes: keep-out +0.48 m, cone +0.07 m; 10 s in all (at
    N = 16: 101.83 -> 99.45 s, switch 70.0 -> 73.7 s)."""
    spec = make_spec(horizon=Horizon.free(20.0, 1000.0),
                     objective=DockingObjective.minimum_time(),
                     discretisation=Discretisation(N=8, n_substeps=2))  # fmt: skip
    pd = PhasedDocking(spec)
    sol = pd.solve()
    res = sol.result
    assert res.success and sol.start.success
    assert res.T <= sol.start.T * (1.0 + 1e-9)
    assert res.T == pytest.approx(sum(res.durations))
    assert max(res.violations.values()) < 1e-6
    p = pd.single
    a, f = res.phase("approach"), res.phase("final")
    _, X1, _ = resimulate(p.ode, a.X[0], a.T, a.U, per_interval=20)
    _, X2, _ = resimulate(p.ode, X1[-1], f.T, f.U, per_interval=20)
    ko = spec.constraints.keep_out
    cone = spec.constraints.approach_cone
    assert ko is not None and cone is not None
    assert np.min(np.linalg.norm(X1[:, 0:3], axis=1)) > float(ko.semi_axes_m[0])
    G = p.model.geometry_function
    geo = [G(x=x) for x in X2[:-20]]  # the last interval ends at the docking point (apex)
    a_t = np.array([np.asarray(g["a_t"]).ravel() for g in geo])
    d = np.array([np.asarray(g["d"]).ravel() for g in geo])
    assert np.min(cone_distance(cone.half_angle_rad, a_t, d)) > 0.0


def test_fuel_objectives_are_refused() -> None:
    with pytest.raises(OcpDefinitionError, match="fuel term"):
        PhasedDocking(make_spec(horizon=Horizon.free(20.0, 1000.0),
                                objective=DockingObjective.minimum_fuel()))  # fmt: skip
