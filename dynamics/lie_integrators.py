"""Lie-group integrators that keep the attitude on SO(3) / unit quaternions to round-off.

Two integrators, both returning a ``casadi.Function`` with the ``casadi.integrator``
signature of :mod:`dynamics.integrators` (``x0, z0, p, u, adj_* [, tf] -> xf, ...``), so they
swap with :func:`~dynamics.integrators.rk_integrator` / CVODES, can be called with SX or MX
inside an NLP and chained with ``Function.mapaccum``:

* :func:`rkmk_integrator` — Runge–Kutta–Munthe-Kaas (RKMK) for any model whose state holds
  one or several attitude blocks (``vec(R)``, 9 entries column-major, or ``q_wxyz``, 4
  entries; several: the product group, e.g. a chaser's and a target's attitude, each block
  with its own ``theta`` in its own copy of R^3) plus vector states, in the project's ODE
  contract ``ode(x, u, p) -> xdot`` with the attitude rows ``R' = R Om^`` or
  ``q' = 1/2 q ⊗ (0, Om)`` (equations.md §1-2). Writing
  ``R(t) = R_n exp(theta(t)^)`` the body rate satisfies ``Om = J_r(theta) theta'``, so

      theta' = J_r(theta)^-1 Om(R_n exp(theta), y)                (right-trivialised dexp)

  is integrated with any explicit tableau in the Lie algebra R^3 (together with the vector
  states ``y``), and every stage and the update use the group exponential:
  ``R_{n+1} = R_n exp(theta)`` (``q_{n+1} = q_n ⊗ quat_exp(theta)``). The order of the
  underlying RK method is kept (Munthe-Kaas 1998, Thm 4.1: order ``p`` with the exact
  ``dexp^-1``). Orthogonality / unit norm is lost only to round-off in the products.
* :func:`lgvi_rigid_body` — the Lie group variational integrator of Lee, Leok and
  McClamroch for the attitude dynamics of a rigid body, state ``[vec(R), Om]``; it conserves
  the inertial angular momentum ``R J Om`` exactly (to round-off) when torque-free and keeps
  the energy error bounded (symplectic), second order.

References:
    H. Munthe-Kaas, "Runge–Kutta methods on Lie groups", BIT 38 (1998) 92-111;
    A. Iserles, H. Munthe-Kaas, S. Nørsett, A. Zanna, "Lie-group methods", Acta Numerica 9
    (2000) 215-365, sec. 4; T. Lee, M. Leok, N. H. McClamroch, "A Lie group variational
    integrator for the attitude dynamics of a rigid body with applications to the 3D
    pendulum", IEEE CCA 2005, eqs. (9)-(11); and "Lie group variational integrators for the
    full body problem", Comput. Methods Appl. Mech. Engrg. 196 (2007) 2907-2924, eqs. (21)-(23)
    (forced form).
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from dynamics.attitude import Attitude
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.integrators import (
    ButcherTableau,
    OdeShape,
    RKMethod,
    _check_steps,
    _check_tf,
    check_ode,
    integrator_function,
    one_step_function,
)
from dynamics.quaternion import quat_conj, quat_exp, quat_mul
from dynamics.so3 import exp_so3, right_jacobian_inv_so3, vee
from dynamics.validation import check_inertia

__all__ = ["lgvi_rigid_body", "rkmk_integrator"]

def _attitude_start(attitude_at: int | slice, size: int, nx: int) -> int:
    if isinstance(attitude_at, slice):
        start, stop, step = attitude_at.indices(nx)
        if step != 1 or stop - start != size:
            raise DimensionError(
                f"attitude_at = {attitude_at} selects {len(range(start, stop, step))} entries "
                f"(step {step}); the attitude block has {size} contiguous entries"
            )
    elif isinstance(attitude_at, (int, np.integer)) and not isinstance(attitude_at, bool):
        start = int(attitude_at)
    else:
        raise ModelParameterError(
            f"attitude_at = {attitude_at!r} must be the index of the first attitude entry "
            "in x (int) or its slice, e.g. model.state_slices['R']"
        )
    if start < 0 or start + size > nx:
        raise DimensionError(
            f"attitude block [{start}, {start + size}) does not fit in a state of size {nx}"
        )
    return start


def _attitude_starts(attitude_at: Any, size: int, nx: int) -> tuple[int, ...]:
    """The first entry of every attitude block, increasing; the blocks must not overlap."""
    if isinstance(attitude_at, (tuple, list)):
        if not attitude_at:
            raise ModelParameterError("attitude_at: give at least one attitude block")
        starts = tuple(sorted(_attitude_start(a, size, nx) for a in attitude_at))
    else:
        starts = (_attitude_start(attitude_at, size, nx),)
    for a, b in zip(starts, starts[1:], strict=False):
        if b < a + size:
            raise DimensionError(
                f"attitude blocks at {list(starts)} overlap: each has {size} entries"
            )
    return starts


def _check_omega(omega: Any, nx: int, nu: int, npar: int, nb: int = 1) -> None:
    if not isinstance(omega, ca.Function) or list(omega.name_in()) != ["x", "u", "p"]:
        raise ModelParameterError(
            "omega must be a casadi.Function omega(x, u, p) -> Om (body angular velocity "
            "[rad/s], 3x1) with inputs named 'x', 'u', 'p'"
        )
    sizes = (omega.numel_in(0), omega.numel_in(1), omega.numel_in(2))
    if sizes != (nx, nu, npar) or omega.n_out() != 1 or omega.numel_out(0) != 3 * nb:
        raise DimensionError(
            f"omega: inputs of sizes {sizes} and output {omega.size_out(0)}; expected "
            f"({nx}, {nu}, {npar}) like the ode and a {3 * nb}x1 output (3 per attitude "
            "block)"
        )


def rkmk_integrator(
    name: str,
    ode: ca.Function,
    tf: float | None,
    n_steps: int = 1,
    attitude: str | Enum = "rotation_matrix",
    attitude_at: int | slice | tuple[int, ...] = 0,
    method: RKMethod | str = RKMethod.RK4,
    omega: ca.Function | None = None,
) -> ca.Function:
    """Runge–Kutta–Munthe-Kaas map on SO(3) x R^k with the ``casadi.integrator`` signature.

    Args:
        name: name of the returned Function.
        ode: ``ode(x, u, p) -> xdot`` (equations.md §0) whose attitude rows are
            ``vec(R Om^)`` (``attitude="rotation_matrix"``) or ``1/2 q ⊗ (0, Om)``
            (``"quaternion"``); any term along ``q`` (norm stabilisation) is ignored.
        tf: interval duration [s] (> 0), or ``None`` to add a scalar input ``tf`` [s].
        n_steps: number of equal steps ``h = tf / n_steps``.
        attitude: ``"rotation_matrix"``, ``"quaternion"`` or a ``dynamics.attitude.Attitude``.
        attitude_at: index of the first attitude entry in ``x``, or its slice
            (e.g. ``model.state_slices["R"]``); a tuple of first indices for several
            blocks of the same kind (the product group: each block composed with its own
            exponential).
        method: explicit tableau of the Lie-algebra RK scheme (order is kept).
        omega: optional ``omega(x, u, p) -> Om`` giving the body rate [rad/s] (3 per
            block, stacked in the order of the blocks in ``x``). By default it
            is read off the ODE: ``Om = vee(R^T R')`` or ``Om = 2 vec(q* ⊗ q')``, exact for
            ``R`` on SO(3) / unit ``q``, which every stage is. Off the manifold (e.g. an NLP
            iterate with ``vec(R)`` as decision variables) that reading also responds to the
            non-orthogonal part of ``R``; passing ``omega`` (e.g. ``x[Om slice]``) makes the
            map linear in ``R`` like the exact flow, so its Jacobian matches the ODE's in
            every direction, not only the tangent ones.

    Returns:
        ``F(x0, z0, p, u, adj_xf, adj_zf, adj_qf[, tf]) -> (xf, ...)``. The attitude of
        ``xf`` is ``R_n exp(theta)`` / ``q_n ⊗ quat_exp(theta)``: as orthogonal / unit as
        ``x0``'s up to round-off. ``u``, ``p`` are held over the interval.
    """
    shape = check_ode(ode)
    kind = Attitude.parse(attitude)
    na = kind.size
    starts = _attitude_starts(attitude_at, na, shape.nx)
    nb = len(starts)
    steps = _check_steps(n_steps)
    tableau = RKMethod.parse(method).tableau
    tf_val = _check_tf(tf)
    if omega is not None:
        _check_omega(omega, *shape, nb=nb)
    is_sx = ode.is_a("SXFunction") and (omega is None or omega.is_a("SXFunction"))
    sym: Any = ca.SX if is_sx else ca.MX
    x0 = sym.sym("x0", shape.nx)
    p = sym.sym("p", shape.np)
    u = sym.sym("u", shape.nu)
    tf_sym = sym.sym("tf") if tf_val is None else None
    duration: Any = tf_sym if tf_val is None else tf_val
    h = duration / steps
    # the vector states are the pieces of x between the blocks: cuts[i]..starts[i]
    cuts = (0,) + tuple(a + na for a in starts)
    ends = starts + (shape.nx,)

    def split(x: Any) -> tuple[Any, Any]:
        att = ca.vertcat(*[x[a : a + na] for a in starts])
        return att, ca.vertcat(*[x[c:e] for c, e in zip(cuts, ends, strict=True)])

    def join(att: Any, rest: Any) -> Any:
        parts, r = [], 0
        for i, (c, e) in enumerate(zip(cuts, ends, strict=True)):
            parts.append(rest[r : r + e - c])
            r += e - c
            if i < nb:
                parts.append(att[i * na : (i + 1) * na])
        return ca.vertcat(*parts)

    def per_block(f: Any) -> Any:
        """``f(att_i, v_i) -> 3 or na entries`` applied to every block, stacked."""

        def g(att: Any, v: Any) -> Any:
            m = v.numel() // nb
            return ca.vertcat(*[f(att[i * na : (i + 1) * na], v[i * m : (i + 1) * m])
                                for i in range(nb)])  # fmt: skip

        return g

    if kind is Attitude.ROTATION_MATRIX:

        def compose_one(att: Any, theta: Any) -> Any:
            return ca.vec(ca.mtimes(ca.reshape(att, 3, 3), exp_so3(theta)))

        def rate_one(att: Any, att_dot: Any) -> Any:
            return vee(ca.mtimes(ca.reshape(att, 3, 3).T, ca.reshape(att_dot, 3, 3)))

    else:

        def compose_one(att: Any, theta: Any) -> Any:
            return quat_mul(att, quat_exp(theta))

        def rate_one(att: Any, att_dot: Any) -> Any:
            # q' = q (x) (0, Om) / 2 gives q* (x) q' = |q|^2 (0, Om) / 2: exact off the
            # unit sphere too (an NLP iterate's q_k), so the map is homogeneous in q
            return 2.0 * quat_mul(quat_conj(att), att_dot)[1:4] / ca.sumsqr(att)

    compose, rate_from_ode = per_block(compose_one), per_block(rate_one)

    def dexpinv(theta: Any, Om: Any) -> Any:
        return ca.vertcat(*[ca.mtimes(right_jacobian_inv_so3(theta[3 * i : 3 * i + 3]),
                                      Om[3 * i : 3 * i + 3]) for i in range(nb)])  # fmt: skip

    def one_step(x: Any, uu: Any, pp: Any, hh: Any) -> Any:
        def stage(att: Any, rest: Any) -> tuple[Any, Any]:
            """Body rate Om and vector-state derivative at a stage point."""
            xi = join(att, rest)
            att_dot, rest_dot = split(ode(xi, uu, pp))
            Om = omega(xi, uu, pp) if omega is not None else rate_from_ode(att, att_dot)
            return Om, rest_dot

        return _rkmk_step(x, hh, tableau, split, join, compose, stage, dexpinv)

    step = one_step_function(f"{name}_step", sym, shape, one_step)
    x = x0
    for _ in range(steps):
        x = step(x, u, p, h)
    return integrator_function(name, sym, x0, p, u, x, tf_sym)


def _lincomb(terms: Any) -> Any:
    """``sum_i c_i v_i`` over ``(c_i, v_i)`` pairs (at least one), without a dead ``0 +``."""
    acc: Any = None
    for c, v in terms:
        acc = c * v if acc is None else acc + c * v
    return acc


def _rkmk_step(
    x: Any,
    h: Any,
    tableau: ButcherTableau,
    split: Any,
    join: Any,
    compose: Any,
    stage: Any,
    dexpinv: Any,
) -> Any:
    """One RKMK step (Iserles et al. 2000, Algorithm 4.2, right-trivialised form)."""
    att_n, rest_n = split(x)
    ks: list[Any] = []  # theta' at the stages (Lie algebra, body frame)
    ls: list[Any] = []  # vector-state derivatives at the stages
    for i in range(tableau.stages):
        row = [(a, j) for j, a in enumerate(tableau.a[i][:i]) if a != 0.0]
        if row:
            theta = h * _lincomb((a, ks[j]) for a, j in row)
            rest = rest_n + h * _lincomb((a, ls[j]) for a, j in row)
            Om, rest_dot = stage(compose(att_n, theta), rest)
            ks.append(dexpinv(theta, Om))
        else:  # theta = 0: J_r(0)^-1 = I and the stage is the current point
            Om, rest_dot = stage(att_n, rest_n)
            ks.append(Om)
        ls.append(rest_dot)
    theta = h * _lincomb((b, k) for b, k in zip(tableau.b, ks, strict=True) if b != 0.0)
    rest = rest_n + h * _lincomb((b, ell) for b, ell in zip(tableau.b, ls, strict=True) if b != 0.0)
    return join(compose(att_n, theta), rest)


def lgvi_rigid_body(
    name: str,
    inertia: Any,
    tf: float | None,
    n_steps: int = 1,
    controlled: bool = True,
    newton_iterations: int = 6,
) -> ca.Function:
    """Lie group variational integrator for rigid-body attitude dynamics (Lee et al.).

    State ``x = [vec(R) (9, column-major), Om (3) rad/s]`` with ``R' = R Om^``,
    ``J Om' = (J Om) x Om + tau`` (thesis eqs. 2, 4 without gravity). Control
    ``u = tau`` [N m], body frame, held over the interval (size 0 if ``controlled=False``);
    no parameters. With ``Pi = J Om`` and ``J_d = tr(J)/2 I - J`` each step solves

        h (Pi_k + h/2 tau)^ = F J_d - J_d F^T          for F = exp(f^) in SO(3),
        R_{k+1} = R_k F,   Pi_{k+1} = F^T (Pi_k + h/2 tau) + h/2 tau

    (Lee, Leok, McClamroch 2007, eqs. 21-23, with a constant moment). The implicit equation
    is solved by ``newton_iterations`` Newton steps on ``f`` from ``f = h J^-1 Pi``,
    unrolled symbolically so the map is an SX Function (use ``h |Om| <~ 1``; the Newton
    error then is below round-off after 4 iterations). Torque-free, ``R Pi`` and ``|Pi|``
    are conserved to round-off whatever the Newton accuracy; the method is symplectic,
    second order.

    Args:
        name: name of the returned Function.
        inertia: 3x3 inertia [kg m^2] (or its 3 principal moments), body frame.
        tf: interval duration [s] (> 0), or ``None`` to add a scalar input ``tf`` [s].
        n_steps: number of equal steps.
        controlled: whether ``u`` is the body torque (else ``u`` has size 0).
        newton_iterations: Newton steps per time step (>= 1).

    Returns:
        A Function with the ``casadi.integrator`` signature (see dynamics.integrators).
    """
    J = check_inertia(inertia)
    steps = _check_steps(n_steps)
    iters = _check_steps(newton_iterations)
    tf_val = _check_tf(tf)
    Jd = ca.DM(0.5 * np.trace(J) * np.eye(3) - J)
    Jm = ca.DM(J)
    Jinv = ca.DM(np.linalg.inv(J))

    f_s = ca.SX.sym("f", 3)
    target = ca.SX.sym("a", 3)
    F_s = exp_so3(f_s)
    residual = vee(ca.mtimes(F_s, Jd) - ca.mtimes(Jd, F_s.T)) - target
    newton = ca.Function(
        "lgvi_newton", [f_s, target], [f_s - ca.solve(ca.jacobian(residual, f_s), residual)]
    )

    x0 = ca.SX.sym("x0", 12)
    u = ca.SX.sym("u", 3 if controlled else 0)
    p = ca.SX.sym("p", 0)
    tf_sym = ca.SX.sym("tf") if tf_val is None else None
    duration: Any = tf_sym if tf_val is None else tf_val
    h = duration / steps

    def one_step(x: Any, tau: Any, _p: Any, hh: Any) -> Any:
        Pi_plus = ca.mtimes(Jm, x[9:12]) + (0.5 * hh * tau if controlled else 0.0)
        f = hh * ca.mtimes(Jinv, Pi_plus)
        for _ in range(iters):
            f = newton(f, hh * Pi_plus)
        F = exp_so3(f)
        Pi = ca.mtimes(F.T, Pi_plus) + (0.5 * hh * tau if controlled else 0.0)
        R = ca.mtimes(ca.reshape(x[0:9], 3, 3), F)
        return ca.vertcat(ca.vec(R), ca.mtimes(Jinv, Pi))

    step = one_step_function(f"{name}_step", ca.SX, OdeShape(12, u.numel(), 0), one_step)
    x = x0
    for _ in range(steps):
        x = step(x, u, p, h)
    return integrator_function(name, ca.SX, x0, p, u, x, tf_sym)
