"""The project side of every case: CVODES (Adams) propagation of a model's ODE.

``dynamics.integrators.propagate`` uses CVODES' default BDF method, which suits stiff
problems. Orbits and free rigid bodies are not stiff; CVODES' Adams-Moulton method reaches
the tight tolerances a cross-check needs at a fraction of the error (measured on the J2
case, 3 orbits, reltol 1e-14: BDF 1.0e-2 m, Adams 1.7e-4 m against Basilisk). This helper
builds the same ``dynamics.integrators.cvodes_integrator`` with ``linear_multistep_method =
"adams"``, so the integrator under test is still the project's own wrapper.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import SolverError
from dynamics.hints import Arr
from dynamics.integrators import check_ode, cvodes_integrator
from dynamics.validation import as_vector

__all__ = ["DEFAULT_ABSTOL", "DEFAULT_RELTOL", "propagate_adams"]

#: CVODES tolerances of the cases (relative, absolute).
DEFAULT_RELTOL = 1e-14
DEFAULT_ABSTOL = 1e-15


def propagate_adams(
    ode: ca.Function,
    x0: ArrayLike,
    t_grid: ArrayLike,
    reltol: float = DEFAULT_RELTOL,
    abstol: float = DEFAULT_ABSTOL,
    u: ArrayLike | None = None,
    p: ArrayLike | None = None,
) -> Arr:
    """States ``X`` (len(t_grid), nx) of ``ode(x, u, p)`` from ``x0`` at ``t_grid[0]``.

    ``u`` (constant, ``nu`` entries) and ``p`` default to zeros; CVODES Adams with
    ``max_num_steps = 10**6`` per output interval.
    """
    shape = check_ode(ode)
    t = np.asarray(t_grid, dtype=float)
    x0v = as_vector(x0, shape.nx, "x0")
    uv = np.zeros(shape.nu) if u is None else as_vector(u, shape.nu, "u")
    pv = np.zeros(shape.np) if p is None else as_vector(p, shape.np, "p")
    opts: dict[str, Any] = {"linear_multistep_method": "adams", "max_num_steps": 1_000_000}
    F = cvodes_integrator("validation_propagate", ode, t, abstol, reltol, **opts)
    U = np.tile(uv.reshape(-1, 1), (1, t.size - 1))
    try:
        xf = F(x0=x0v, p=pv, u=U)["xf"]
    except RuntimeError as exc:
        raise SolverError(f"CVODES (Adams) failed over [{t[0]:g}, {t[-1]:g}] s: {exc}") from exc
    X: Arr = np.vstack([x0v, np.asarray(xf, dtype=float).reshape(shape.nx, t.size - 1).T])
    return X
