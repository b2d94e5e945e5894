"""Properties every model's ``ode(x, u, p) -> xdot`` must have, written once, run over all.

Each property is one test parametrised over the table ``CASES`` of ``model_cases.py``
(every model of ``dynamics/`` with an ``ode``, in each of its attitude forms and modes;
their first integrals are in ``model_invariants.py``): a new model gets every check by
adding one row.

1. Contract (equations.md §0): the Function takes ``x, u, p`` and returns ``xdot``, with the
   sizes its declared layouts (or ``state_names``/``control_names``) add up to.
2. Finite right-hand side on random valid states, controls and parameters (hypothesis
   draws the seeds; deterministic under ``CI``, see ``tests/conftest.py``).
3. Attitude manifolds are invariant: at ``|q| = 1``, ``d/dt |q|^2 = 2 q . q' = 0`` for
   ``q' = 1/2 q (x) (0, Om)``; at ``R in SO(3)``, ``d/dt (R^T R) = R'^T R + R^T R' = 0``
   for ``R' = R Om^`` (equations.md §1). Checked on the vector field itself, pointwise.
4. First integrals of the free flow (no input, no disturbance; the vehicle models without
   orbital gravity), integrated with CVODES (Adams, ``abstol = reltol = 1e-12``): energy
   (or the Jacobi integral of the relative-motion models), angular momentum and linear
   momentum where the physics conserves them, and the attitude constraint along the flow.
   Each invariant names its law.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_cases import BY_NAME, CASES, IDS, Arr, Case
from model_invariants import Invariant, attitude_constraint
from propagation import truth

import dynamics
from dynamics.lagrange import LagrangianSystem

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


# ------------------------------------------------------------------------------ properties


def test_every_model_with_an_ode_is_in_the_table() -> None:
    """Every class of ``dynamics/`` that defines ``ode`` has a case (``EulerPoincareSystem``
    through the VSCMG spacecraft, whose equations it builds): a new model cannot skip the
    properties."""
    defined = [
        cls
        for info in pkgutil.iter_modules(dynamics.__path__)
        for _, cls in inspect.getmembers(
            importlib.import_module(f"dynamics.{info.name}"), inspect.isclass
        )
        if cls.__module__ == f"dynamics.{info.name}" and "ode" in vars(cls)
    ]
    assert len(defined) >= 10
    models = [c.model for c in CASES] + [getattr(c.model, "system", None) for c in CASES]
    missing = [cls.__name__ for cls in defined if not any(isinstance(m, cls) for m in models)]
    assert not missing, f"models with an ode() but no case in CASES: {missing}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_ode_signature_matches_declared_layouts(case: Case) -> None:
    """``ode(x, u, p) -> xdot``: names and column sizes from the declared layouts; the
    state names (where the model has them) label every state entry."""
    f = case.ode()
    xs, us, ps = case.layouts()
    nx, nu, n_p = (sum(n for _, n in lay) for lay in (xs, us, ps))
    assert f.name_in() == ["x", "u", "p"]
    assert f.name_out() == ["xdot"]
    assert f.size_in("x") == (nx, 1)
    assert f.size_in("u") == (nu, 1)
    assert f.size_in("p") == (n_p, 1)
    assert f.size_out("xdot") == (nx, 1)
    for attr, size in (("nx", nx), ("nu", nu), ("np", n_p)):
        if hasattr(case.model, attr) and not isinstance(case.model, LagrangianSystem):
            assert getattr(case.model, attr) == size, attr
    names = getattr(case.model, "state_names", None)
    if names is not None:
        assert len(names) == nx and len(set(names)) == nx


@pytest.mark.parametrize("case", CASES, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_ode_is_finite_on_random_valid_inputs(case: Case, seed: int) -> None:
    """A valid state (unit quaternion, rotation matrix, pitch off gimbal lock, positions at
    orbit radius where there is gravity) and any bounded input give a finite ``xdot``."""
    x, u, p = case.sample(np.random.default_rng(seed))
    xdot = np.asarray(case.ode()(x, u, p), dtype=float)
    assert np.all(np.isfinite(xdot)), (x, u, p, xdot)


ATTITUDE_CASES = [c for c in CASES if c.attitude_blocks()]


@pytest.mark.parametrize("case", ATTITUDE_CASES, ids=[c.name for c in ATTITUDE_CASES])
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_vector_field_is_tangent_to_the_attitude_manifold(case: Case, seed: int) -> None:
    """At ``|q| = 1``: ``d/dt |q|^2 = 2 q . q' = 0``; at ``R in SO(3)``:
    ``d/dt (R^T R) = R'^T R + R^T R' = 0`` (equations.md §1), so the flow stays on S^3 and
    SO(3) exactly; rounding only (``1e-13`` relative to the rate)."""
    x, u, p = case.sample(np.random.default_rng(seed))
    xdot = np.asarray(case.ode()(x, u, p), dtype=float).ravel()
    for name in case.attitude_blocks():
        sl = case.model.state_slice(name)
        a, a_dot = x[sl], xdot[sl]
        if name == "R":
            R, R_dot = a.reshape(3, 3, order="F"), a_dot.reshape(3, 3, order="F")
            err = np.linalg.norm(R_dot.T @ R + R.T @ R_dot)
        else:
            err = abs(2.0 * a @ a_dot)
        assert err <= 1e-13 * (1.0 + np.linalg.norm(a_dot)), (name, err)


FREE = [
    (c, inv)
    for c in CASES
    for inv in (*c.invariants, *(attitude_constraint(b) for b in c.attitude_blocks()))
    if c.invariants
]


@cache
def _free_flow(name: str) -> tuple[Arr, Arr]:
    """States of the free flow of a case (u = 0, p = free_p) from a seeded random state,
    CVODES Adams at 1e-12, 21 samples; and the parameters used."""
    case = BY_NAME[name]
    rng = np.random.default_rng(20261222)
    x0, _, _ = case.sample(rng)
    n_p = case.ode().size1_in("p")
    p = case.free_p(case.model, rng) if case.free_p else np.zeros(n_p)
    X = truth(case.ode(), x0, np.linspace(0.0, case.horizon_s, 21), p=p)
    return X, p


#: Relative drift allowed on a first integral over a free run at CVODES 1e-12.
DRIFT = 1e-8


@pytest.mark.parametrize(("case", "invariant"), FREE, ids=[f"{c.name}-{i.name}" for c, i in FREE])
def test_free_flow_conserves_first_integrals(case: Case, invariant: Invariant) -> None:
    """Each law of ``invariant.law`` holds along the free flow: ``max_t |I(t) - I(0)|`` is
    below ``1e-8`` of ``|I(0)|`` (CVODES at 1e-12); and the flow is not trivial (the state
    moves by more than 1 % of its size), so the test could fail."""
    X, p = _free_flow(case.name)
    values = invariant.value(case.model, X, p)
    scale = np.linalg.norm(values[0])
    assert scale > 0.0, f"{invariant.name} is zero at t = 0: nothing to conserve"
    drift = float(np.max(np.linalg.norm(values - values[0], axis=1)) / scale)
    assert drift < DRIFT, f"{case.name}: {invariant.name} drifts by {drift:.2e} ({invariant.law})"
    assert np.max(np.abs(X - X[0])) > 0.01 * np.max(np.abs(X[0]))
