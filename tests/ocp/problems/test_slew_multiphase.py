"""Bilimoria & Wie through the multi-phase engine (``ocp.phases``).

Bilimoria & Wie (JGCD 16(3), 1993): for an inertially symmetric body with per-axis torque
bounds the rest-to-rest eigenaxis bang-bang manoeuvre (``2 sqrt(theta J / tau)``) is not
time-optimal; the 180 deg roll is about 8.5 % faster (``tests/ocp/problems/test_slew.py``:
T* = 3.2442 at N = 40, 3.2431 at N = 80, for J = tau = 1). Posed as two phases of free
durations (the rigid slew's own declaration without its terminal set, then without its
initial state, each 20 intervals, minimum ``T_1 + T_2``, the state continuous at the
junction), the single-grid optimum split at its middle node is a feasible point of the
two-phase NLP (both phases at its step), so the two-phase minimum time can only be as short
or shorter, and it stays between the N = 80 value and the single grid's: the same
manoeuvre, faster than the eigenaxis by the same margin, verified by CVODES.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.quaternion import quat_from_axis_angle
from ocp.initial_guess import InitialGuess
from ocp.multiple_shooting import MultipleShooting
from ocp.phases import MultiPhaseProblem, Phase
from ocp.problem import ConstraintKind
from ocp.problems import Discretisation, Horizon, RigidBodySlew, RigidSlewSpec
from ocp.result import OcpResult


def _half(res: OcpResult, k0: int, k1: int) -> InitialGuess:
    t = res.t
    mid = 0.5 * (t[k0:k1] + t[k0 + 1 : k1 + 1])
    tt = np.concatenate([[t[k0]], mid, [t[k1]]])
    U = res.U[k0:k1]
    return InitialGuess(tt - t[k0], res.sample(tt).states, np.vstack([U[:1], U, U[-1:]]))


def test_bilimoria_wie_roll_through_two_phases_matches_the_single_grid() -> None:
    qf = np.asarray(quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi), dtype=float)
    spec = RigidSlewSpec(np.eye(3), [1.0, 0.0, 0.0, 0.0], qf, 1.0, Horizon.free(0.01, 1e4),
                         discretisation=Discretisation(N=40, n_substeps=2))  # fmt: skip
    slew = RigidBodySlew(spec)
    single = slew.solve()
    first = slew.problem.copy()
    first.constraints[:] = [c for c in first.constraints if c.kind is not ConstraintKind.TERMINAL]
    first.name = "roll_first_half"
    second = slew.problem.copy()
    second.initial_state = None
    second.name = "roll_second_half"
    for p in (first, second):
        p.set_free_horizon(0.01, 1e4, single.T / 2)
    mp = MultiPhaseProblem([Phase(first, MultipleShooting(20, n_substeps=2), "first"),
                            Phase(second, MultipleShooting(20, n_substeps=2), "second")])
    res = mp.transcribe().solve(guess=[_half(single, 0, 20), _half(single, 20, 40)])
    assert res.success
    T_eig = 2.0 * math.sqrt(math.pi)
    T = float(np.sum(res.durations))
    assert 3.2431 * (1 - 1e-4) < T <= single.T * (1 + 1e-6), (T, single.T)
    assert T < 0.93 * T_eig
    assert res.link_violations["continuity_0_1"] < 1e-9
    # CVODES from the junction with the second phase's controls reaches the target attitude
    v = slew.verify(res.phase("second"))
    assert v.attitude_error_rad < 1e-5 and v.rate_error_rad_s < 1e-5
    assert v.torque_margin > -1e-7
