"""The compiled Riccati interior point of the RTI QP (ocp.rhc.riccati_qp), checked against
the KKT conditions of the QP (Nocedal & Wright 2006, thm. 16.4), an independent active-set
solver (qpOASES on the dense QP), the closed-form finite-horizon LQR (discrete Riccati
recursion, Bellman's principle) and, for the tangential predictor, a fresh solve at the
moved initial state."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ocp.errors import OcpDefinitionError
from ocp.rhc.riccati_qp import RiccatiQp, StageQp, riccati_qp_available

pytestmark = pytest.mark.skipif(not riccati_qp_available(), reason="no C compiler")


def random_qp(rng: np.random.Generator, N: int, nx: int, nu: int, ng: int, x0: np.ndarray,
              box: float = 0.5, band: float = 0.05) -> StageQp:
    """A strictly convex stage QP, feasible by construction: the rows are a band of width
    ``2 band`` around their values on a trajectory from ``x0`` with inputs inside the box
    (two-sided for the first row, lower only for the others; the last input has no upper
    bound), so that bounds and rows are active at the optimum."""
    nz = nx + nu
    A = np.eye(nx) + 0.1 * rng.standard_normal((N, nx, nx)) / np.sqrt(nx)
    B = rng.standard_normal((N, nx, nu))
    b = 0.1 * rng.standard_normal((N, nx))
    H = np.empty((N, nz, nz))
    for k in range(N):
        M = rng.standard_normal((nz, nz))
        H[k] = M @ M.T / nz + 0.1 * np.eye(nz)
    M = rng.standard_normal((nx, nx))
    Cx, Cu = rng.standard_normal((N, ng, nx)), rng.standard_normal((N, ng, nu))
    x, c = x0.copy(), np.empty((N, ng))
    for k in range(N):
        u = rng.uniform(-0.5 * box, 0.5 * box, nu)
        c[k] = Cx[k] @ x + Cu[k] @ u
        x = A[k] @ x + B[k] @ u + b[k]
    ubu = np.full((N, nu), box)
    ubu[:, -1] = np.inf
    ug = np.full((N, ng), np.inf)
    ug[:, 0] = c[:, 0] + band
    return StageQp(A=A, B=B, b=b, H=H, h=rng.standard_normal((N, nz)),
                   HN=M @ M.T / nx + np.eye(nx), hN=rng.standard_normal(nx),
                   lbu=np.full((N, nu), -box), ubu=ubu, Cx=Cx, Cu=Cu, lg=c - band,
                   ug=ug)  # fmt: skip


def kkt_residual(q: StageQp, x0: np.ndarray, s) -> dict[str, float]:  # noqa: ANN001
    """Max-norm of every KKT condition, recomputed here from the returned primal-dual
    point: stationarity, dynamics, initial state, bounds, dual signs, complementarity."""
    N, nx, nu, _ = q.dims()
    x, u, pi = s.x, s.u, s.pi
    stat = 0.0
    for k in range(N):
        z = np.concatenate([x[k], u[k]])
        g = q.H[k] @ z + q.h[k]
        g[:nx] += q.A[k].T @ pi[k] - (pi[k - 1] if k else 0.0)
        g[nx:] += q.B[k].T @ pi[k]
        C = np.hstack([q.Cx[k], q.Cu[k]])
        g -= C.T @ (s.lam_g_lower[k] - s.lam_g_upper[k])
        g[nx:] -= s.lam_u_lower[k] - s.lam_u_upper[k]
        stat = max(stat, np.abs(g[nx:] if k == 0 else g).max())
    stat = max(stat, np.abs(q.HN @ x[N] + q.hN - pi[N - 1]).max())
    dyn = max(np.abs(q.A[k] @ x[k] + q.B[k] @ u[k] + q.b[k] - x[k + 1]).max() for k in range(N))
    c = np.einsum("kij,kj->ki", q.Cx, x[:N]) + np.einsum("kij,kj->ki", q.Cu, u)
    with np.errstate(invalid="ignore"):
        viol = max(np.max(q.lbu - u), np.max(u - q.ubu), np.max(q.lg - c), np.max(c - q.ug), 0.0)
        comp = max(np.nanmax(s.lam_u_lower * np.where(np.isfinite(q.lbu), u - q.lbu, 0)),
                   np.nanmax(s.lam_u_upper * np.where(np.isfinite(q.ubu), q.ubu - u, 0)),
                   np.nanmax(s.lam_g_lower * np.where(np.isfinite(q.lg), c - q.lg, 0)),
                   np.nanmax(s.lam_g_upper * np.where(np.isfinite(q.ug), q.ug - c, 0)))
    duals = min(s.lam_u_lower.min(), s.lam_u_upper.min(), s.lam_g_lower.min(),
                s.lam_g_upper.min(), 0.0)  # fmt: skip
    return {"stationarity": stat, "dynamics": dyn, "x0": float(np.abs(x[0] - x0).max()),
            "bounds": float(viol), "dual sign": float(-duals), "complementarity": float(comp)}


def dense_qpoases(q: StageQp, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same QP on all stacked variables, solved by qpOASES (active set)."""
    N, nx, nu, ng = q.dims()
    nz = nx + nu
    nw = N * nz + nx
    H = np.zeros((nw, nw))
    g = np.zeros(nw)
    rows, lb, ub = [], [], []
    for k in range(N):
        s = slice(k * nz, (k + 1) * nz)
        H[s, s], g[s] = q.H[k], q.h[k]
        R = np.zeros((nx, nw))
        R[:, k * nz : k * nz + nx], R[:, k * nz + nx : (k + 1) * nz] = -q.A[k], -q.B[k]
        R[:, (k + 1) * nz : (k + 1) * nz + nx] = np.eye(nx)
        C = np.zeros((ng, nw))
        C[:, k * nz : k * nz + nx], C[:, k * nz + nx : (k + 1) * nz] = q.Cx[k], q.Cu[k]
        rows += [R, C]
        lb += [q.b[k], q.lg[k]]
        ub += [q.b[k], q.ug[k]]
    H[N * nz :, N * nz :], g[N * nz :] = q.HN, q.hN
    lbx, ubx = np.full(nw, -np.inf), np.full(nw, np.inf)
    lbx[:nx] = ubx[:nx] = x0
    for k in range(N):
        lbx[k * nz + nx : (k + 1) * nz], ubx[k * nz + nx : (k + 1) * nz] = q.lbu[k], q.ubu[k]
    Am = np.vstack(rows)
    solver = ca.conic("ref", "qpoases", {"h": ca.DM(H).sparsity(), "a": ca.DM(Am).sparsity()},
                      {"printLevel": "none"})  # fmt: skip
    w = np.array(solver(h=H, g=g, a=Am, lba=np.concatenate(lb), uba=np.concatenate(ub),
                        lbx=lbx, ubx=ubx)["x"]).reshape(-1)  # fmt: skip
    st = w[: N * nz].reshape(N, nz)
    return np.vstack([st[:, :nx], w[N * nz :]]), st[:, nx:]


# two problem sizes only: each size is its own compiled library (a few seconds to build)
@pytest.mark.parametrize(("N", "nx", "nu", "ng"), [(5, 6, 3, 2), (12, 6, 3, 2), (40, 13, 8, 2)])
def test_solution_meets_kkt_and_matches_an_active_set_solver(N: int, nx: int, nu: int,
                                                             ng: int) -> None:
    rng = np.random.default_rng(N)
    x0 = rng.standard_normal(nx)
    q = random_qp(rng, N, nx, nu, ng, x0, box=0.1)
    s = RiccatiQp(N, nx, nu, ng, tol=1e-9, max_iter=100).solve(q, x0)
    assert s.success, s.status
    res = kkt_residual(q, x0, s)
    assert max(res.values()) < 1e-7, res
    # bounds and rows are active, so the interior point had work to do
    assert ((s.lam_u_lower > 1e-3) | (s.lam_u_upper > 1e-3)).sum() >= 2
    assert ((s.lam_g_lower > 1e-3) | (s.lam_g_upper > 1e-3)).any()
    if N <= 12:  # the KKT conditions alone prove optimality (convex QP); the dense
        # active-set solver is an independent cross-check where it is quick
        X, U = dense_qpoases(q, x0)
        assert np.abs(X - s.x).max() < 1e-5
        assert np.abs(U - s.u).max() < 1e-5


def test_unconstrained_lq_equals_the_closed_form_lqr() -> None:
    """Without inequalities the QP is the finite-horizon LQR: u_k = K_k x_k with the gains
    of the discrete Riccati recursion P_k = Q + A'P A - A'P B (R + B'P B)^-1 B'P A."""
    rng = np.random.default_rng(7)
    N, nx, nu, ng = 20, 6, 3, 2
    # three double integrators (position, velocity), sample time 0.1
    A = np.kron(np.eye(3), np.array([[1.0, 0.1], [0.0, 1.0]]))
    B = np.kron(np.eye(3), np.array([[0.005], [0.1]]))
    Q, R = np.diag([1.0, 0.1, 2.0, 0.2, 0.5, 0.3]), np.diag([0.5, 0.3, 0.2])
    H = np.zeros((nx + nu, nx + nu))
    H[:nx, :nx], H[nx:, nx:] = Q, R
    inf = np.full((N, nu), np.inf)
    rows = np.full((N, ng), np.inf)  # rows without bounds: no inequality at all
    q = StageQp(A=np.repeat(A[None], N, 0), B=np.repeat(B[None], N, 0), b=np.zeros((N, nx)),
                H=np.repeat(H[None], N, 0), h=np.zeros((N, nx + nu)), HN=Q, hN=np.zeros(nx),
                lbu=-inf, ubu=inf, Cx=rng.standard_normal((N, ng, nx)),
                Cu=rng.standard_normal((N, ng, nu)), lg=-rows, ug=rows)  # fmt: skip
    x0 = rng.standard_normal(nx)
    s = RiccatiQp(N, nx, nu, ng).solve(q, x0)
    assert s.success and s.iterations <= 2
    P = Q.copy()
    K = [np.zeros((nu, nx))] * N
    for k in range(N - 1, -1, -1):
        K[k] = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ A + A.T @ P @ B @ K[k]
    x = x0.copy()
    for k in range(N):
        u = K[k] @ x
        assert np.allclose(s.u[k], u, atol=1e-10)
        x = A @ x + B @ u
    assert np.isclose(s.objective, 0.5 * x0 @ P @ x0, rtol=1e-10)


def test_predictor_equals_a_fresh_solve_and_refuses_an_active_set_change() -> None:
    rng = np.random.default_rng(3)
    N, nx, nu, ng = 12, 6, 3, 2
    x0 = rng.standard_normal(nx)
    q = random_qp(rng, N, nx, nu, ng, x0, box=0.1, band=1.0)  # stays feasible when x0 moves
    solver = RiccatiQp(N, nx, nu, ng, tol=1e-9, max_iter=100)
    with pytest.raises(OcpDefinitionError, match="converged solve"):
        solver.predict(q, np.zeros(nx))
    assert solver.solve(q, x0).success
    dx = 1e-4 * rng.standard_normal(nx)
    p = solver.predict(q, dx)
    assert p is not None and p.iterations == 0
    fresh = RiccatiQp(N, nx, nu, ng, tol=1e-10, max_iter=100).solve(q, x0 + dx)
    assert np.abs(p.u - fresh.u).max() < 1e-6
    assert np.abs(p.x - fresh.x).max() < 1e-6
    assert max(kkt_residual(q, x0 + dx, p).values()) < 1e-6
    # a large move changes the active set: refused, the warm solve still finds the optimum
    assert solver.solve(q, x0).success
    big = 0.3 * np.ones(nx)
    assert solver.predict(q, big) is None
    s = solver.solve(q, x0 + big, warm=3)
    assert s.success and max(kkt_residual(q, x0 + big, s).values()) < 1e-6


def test_wrong_sizes_are_refused_with_the_sizes() -> None:
    rng = np.random.default_rng(0)
    q = random_qp(rng, 5, 6, 3, 2, np.zeros(6))
    with pytest.raises(OcpDefinitionError, match=r"\(5, 6, 3, 2\)"):
        RiccatiQp(6, 6, 3, 2).solve(q, np.zeros(6))
    with pytest.raises(OcpDefinitionError, match="x0 has 2 entries"):
        RiccatiQp(5, 6, 3, 2).solve(q, np.zeros(2))
    with pytest.raises(OcpDefinitionError, match="N, nx, nu >= 1"):
        RiccatiQp(0, 6, 3, 2)
