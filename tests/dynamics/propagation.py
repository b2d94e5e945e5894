"""Reference propagation shared by the dynamics tests (one place for the integrator settings).

Two truths, both on a model's ``ode(x, u, p) -> xdot`` Function:

- :func:`truth`: CVODES through ``dynamics.integrators.propagate`` (sample-and-hold
  controls), by default the Adams method with functional iteration at
  ``abstol = reltol = 1e-12``: the non-stiff method of CVODES (Hindmarsh et al., SUNDIALS,
  ACM TOMS 31, 2005), which on these conservative rigid-body problems keeps the first
  integrals about ten times better than the default BDF.
- :func:`dop853`: SciPy's explicit Dormand-Prince 8(5,3) pair (Hairer, Norsett & Wanner,
  *Solving ODEs I*, 2nd ed., ch. II), an integrator independent of CasADi's, for the
  relative-motion models compared with Kepler propagation.

States come back one row per time, ``(len(grid), nx)``, with the initial state first (the
array orientation of ``dynamics.hints``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from dynamics.integrators import ControlLaw, propagate

#: CVODES absolute and relative tolerance of the conservation tests.
TOL = 1e-12
#: CVODES options of :func:`truth` (non-stiff multistep method, no Newton iteration).
ADAMS: dict[str, Any] = {
    "linear_multistep_method": "adams",
    "nonlinear_solver_iteration": "functional",
    "max_num_steps": 200000,
}


def truth(
    ode: ca.Function,
    x0: ArrayLike,
    grid: ArrayLike,
    u: ArrayLike | ControlLaw | None = None,
    p: ArrayLike | None = None,
    tol: float = TOL,
    **opts: Any,
) -> NDArray[np.float64]:
    """CVODES states on ``grid`` [s], one row per time (``X[0] = x0``).

    ``u`` is what ``dynamics.integrators.propagate`` takes (``None`` for zero, a constant
    vector, one row per interval, or a feedback law ``u(t_k, x_k)``, each held on its
    interval); ``p`` defaults to zeros of the model's parameter size. ``tol`` is both CVODES
    tolerances; ``opts`` override :data:`ADAMS`.
    """
    pv = np.zeros(ode.size1_in("p")) if p is None else p
    return propagate(ode, x0, grid, u=u, p=pv, abstol=tol, reltol=tol, **{**ADAMS, **opts})[1]


def dop853(
    ode: ca.Function,
    x0: ArrayLike,
    grid: ArrayLike,
    u: ArrayLike | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-10,
) -> NDArray[np.float64]:
    """SciPy DOP853 states at the times ``grid`` [s] (``grid[0]`` is the start), one row
    per time, for a model without parameters; ``u`` is held constant (zero by default)."""
    f = ode.expand()
    uu = np.zeros(ode.size1_in("u")) if u is None else np.asarray(u, dtype=float)
    ts = np.asarray(grid, dtype=float)
    sol = solve_ivp(
        lambda _t, x: np.asarray(f(x, uu, [])).ravel(),
        (float(ts[0]), float(ts[-1])),
        np.asarray(x0, dtype=float),
        t_eval=ts,
        method="DOP853",
        rtol=rtol,
        atol=atol,
    )
    return np.asarray(sol.y.T, dtype=float)
