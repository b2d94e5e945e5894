"""Direct multiple shooting with a fixed-step explicit Runge-Kutta map per interval.

On interval ``k`` the control ``(u_k, aux_k)`` and the ODE parameter are held constant
(zero-order hold) and the state is propagated from the node ``x_k`` by ``n_substeps``
steps of an explicit RK method from :func:`dynamics.integrators.rk_integrator`; the gap
``x_{k+1} - F(x_k, u_k)`` is an equality of the NLP (Bock & Plitt 1984; Betts,
*Practical Methods for Optimal Control*, 2nd ed., sec. 4.7). Lagrange terms are integrated
by the same RK map as quadrature states ``q' = L(x, u, aux, t, T, p)`` (and ``s' = 1`` for
the time since ``t_k``), so cost and dynamics have the same order of accuracy. A term that
depends on neither ``x`` nor ``t`` (e.g. the control energy ``|u|^2``) is constant on the
interval and is integrated exactly as ``h L`` instead: the same value (every RK method's
weights sum to 1), without carrying it through the RK stages, which would make the
objective, its gradient and the Hessian of the Lagrangian several times larger (measured
on the CW transfer at N = 800: 5x the objective's and 8x the Hessian's SX instructions).

A custom one-step map (e.g. a Lie-group integrator that keeps a quaternion on the unit
sphere) plugs in through ``step``: a ``casadi.Function`` with inputs named
``x0, u, p, dt`` and output ``xf`` (``u`` the ODE control, ``p`` the ODE parameter, ``dt``
the interval length [s]). Lagrange terms are then integrated by the trapezoid rule on the
interval end points (second order). :meth:`MultipleShooting.lie_group` builds that step from
the Runge-Kutta-Munthe-Kaas map of :func:`dynamics.lie_integrators.rkmk_integrator`: the
attitude block (a unit quaternion or ``vec(R)``) of every interval's end state is the
node's attitude times a group exponential, so the chained steps stay on the group to
round-off where an RK map drifts off it (Munthe-Kaas, BIT 38 (1998); Iserles et al., Acta
Numerica 9 (2000), sec. 4). :meth:`MultipleShooting.lgvi` takes the Lie group variational
integrator of a rigid body (Lee, Leok & McClamroch 2007) for a ``[vec(R), Om]`` state.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from dynamics.attitude import Attitude
from dynamics.errors import ArpoError
from dynamics.integrators import RKMethod, rk_integrator
from dynamics.lie_integrators import lgvi_rigid_body, rkmk_integrator
from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.transcription import Arr, IntervalPieces, Transcription


class MultipleShooting(Transcription):
    """Direct multiple shooting on ``N`` uniform intervals.

    Args:
        N: number of intervals (>= 1).
        n_substeps: RK steps per interval (>= 1).
        method: RK method name or :class:`dynamics.integrators.RKMethod` (default RK4).
        step: optional custom one-step map ``step(x0, u, p, dt) -> xf`` replacing the RK
            map (see the module docstring).
    """

    def __init__(
        self,
        N: int,
        *,
        n_substeps: int = 4,
        method: RKMethod | str = RKMethod.RK4,
        step: ca.Function | None = None,
    ) -> None:
        super().__init__(N)
        if isinstance(n_substeps, bool) or not isinstance(n_substeps, (int, np.integer)) or (
            n_substeps < 1
        ):
            raise OcpDefinitionError(f"n_substeps = {n_substeps!r} must be an integer >= 1")
        self.n_substeps = int(n_substeps)
        try:
            self.method = RKMethod.parse(method)
        except ValueError as exc:
            raise OcpDefinitionError(str(exc)) from exc
        if step is not None:
            if not isinstance(step, ca.Function) or sorted(step.name_in()) != sorted(
                ["x0", "u", "p", "dt"]
            ) or "xf" not in step.name_out():
                raise OcpDefinitionError(
                    "step must be a casadi.Function with inputs named x0, u, p, dt and an "
                    f"output xf; got {step!r}"
                )
        self.step = step
        #: description of a Lie-group step (:meth:`lie_group`), ``None`` otherwise.
        self._lie: str | None = None
        #: the step of the unwarped ODE when ``step`` is its time-warped map
        #: (:func:`ocp.refinement.warped_step`), ``None`` otherwise.
        self._unwarped_step: ca.Function | None = None
        # id(lagrange) -> (lagrange, RK map, rows of L integrated through the map); the
        # Function is kept so that its id cannot be reused by another one while cached.
        self._cache: dict[int, tuple[ca.Function, ca.Function, tuple[int, ...]]] = {}

    @classmethod
    def lie_group(
        cls,
        N: int,
        ode: ca.Function,
        *,
        attitude: Attitude | str = Attitude.QUATERNION,
        attitude_at: int | tuple[int, ...] = 0,
        rate_at: int | None = None,
        n_substeps: int = 1,
        method: RKMethod | str = RKMethod.RK4,
    ) -> MultipleShooting:
        """Multiple shooting whose interval map is RKMK on the attitude (module docstring).

        Args:
            N: intervals.
            ode: the problem's ODE ``ode(x, u, p) -> xdot`` (its attitude rows
                ``1/2 q (x) (0, Om)`` or ``vec(R Om^)``).
            attitude: ``"quaternion"`` (``q_wxyz``, 4 entries) or ``"rotation_matrix"``.
            attitude_at: index of the attitude block's first entry in ``x``, or a tuple of
                them for several blocks of the same kind (the product group: every block
                stays on it).
            rate_at: index of the body rate ``Om`` [rad/s] in ``x`` (then the map is linear
                in the attitude entries, like the exact flow; ``None``: read off the ODE;
                one block only).
            n_substeps: RKMK steps per interval; method: the tableau in the Lie algebra.
        """
        try:
            kind = Attitude.parse(attitude)
            omega = None
            if rate_at is not None and isinstance(attitude_at, tuple) and len(attitude_at) > 1:
                raise OcpDefinitionError(
                    f"rate_at = {rate_at} names one body rate, but attitude_at = "
                    f"{attitude_at} has {len(attitude_at)} blocks: pass rate_at = None (the "
                    "rates are read off the ODE)"
                )
            if rate_at is not None:
                x = ca.SX.sym("x", ode.numel_in(0))
                uu, pp = ca.SX.sym("u", ode.numel_in(1)), ca.SX.sym("p", ode.numel_in(2))
                omega = ca.Function("omega", [x, uu, pp], [x[rate_at : rate_at + 3]],
                                    ["x", "u", "p"], ["Om"])  # fmt: skip
            F = rkmk_integrator("lie_interval", ode, None, n_substeps, kind, attitude_at,
                                method, omega)  # fmt: skip
        except (ArpoError, ValueError) as exc:
            raise OcpDefinitionError(f"MultipleShooting.lie_group: {exc}") from exc
        sym: Any = ca.SX if ode.is_a("SXFunction") else ca.MX
        x0, u = sym.sym("x0", ode.numel_in(0)), sym.sym("u", ode.numel_in(1))
        p, dt = sym.sym("p", ode.numel_in(2)), sym.sym("dt")
        step = ca.Function("lie_step", [x0, u, p, dt], [F(x0=x0, u=u, p=p, tf=dt)["xf"]],
                           ["x0", "u", "p", "dt"], ["xf"])  # fmt: skip
        out = cls(N, n_substeps=n_substeps, method=method, step=step)
        blocks = len(attitude_at) if isinstance(attitude_at, tuple) else 1
        on = kind.value if blocks == 1 else f"{blocks} {kind.value} blocks"
        out._lie = f"rkmk {RKMethod.parse(method).value} x {n_substeps} on {on}"
        return out

    @classmethod
    def lgvi(
        cls, N: int, inertia: Any, *, n_substeps: int = 1, newton_iterations: int = 6
    ) -> MultipleShooting:
        """Multiple shooting whose interval map is the Lie group variational integrator.

        For a rigid body with state ``[vec(R) (9, column-major), Om (3) rad/s]`` and the
        body torque [N m] as control, ``R' = R Om^``, ``J Om' = (J Om) x Om + tau``
        (:func:`dynamics.lie_integrators.lgvi_rigid_body`, Lee, Leok & McClamroch 2007):
        ``R`` stays orthogonal to round-off, symplectic, second order.

        Args:
            N: intervals.
            inertia: 3x3 inertia [kg m^2] (or its principal moments), body frame.
            n_substeps: LGVI steps per interval; newton_iterations: per step.
        """
        try:
            F = lgvi_rigid_body("lgvi_interval", inertia, None, n_substeps, True,
                                newton_iterations)  # fmt: skip
        except (ArpoError, ValueError) as exc:
            raise OcpDefinitionError(f"MultipleShooting.lgvi: {exc}") from exc
        x0, u = ca.SX.sym("x0", 12), ca.SX.sym("u", 3)
        p, dt = ca.SX.sym("p", 0), ca.SX.sym("dt")
        step = ca.Function("lgvi_step", [x0, u, p, dt], [F(x0=x0, u=u, p=p, tf=dt)["xf"]],
                           ["x0", "u", "p", "dt"], ["xf"])  # fmt: skip
        out = cls(N, n_substeps=n_substeps, step=step)
        out._lie = f"lgvi x {n_substeps} on rotation_matrix"
        return out

    def describe(self) -> str:
        """E.g. ``MultipleShooting(N=40, rk4 x 4)``."""
        if self._lie:
            return f"MultipleShooting(N={self.N}, {self._lie})"
        how = "custom step" if self.step is not None else f"{self.method.value} x {self.n_substeps}"
        return f"MultipleShooting(N={self.N}, {how})"

    def _n_interval_vars(self, nx: int) -> int:
        return 0

    def _interval_taus(self) -> Arr:
        return np.zeros(0)

    def _augmented_map(
        self, prob: OptimalControlProblem, lagrange: ca.Function
    ) -> tuple[ca.Function, tuple[int, ...]]:
        """RK map of ``[x; q; s]`` with ``q' = L_D``, ``s' = 1`` (physical time, tf input).

        ``L_D`` are the rows of ``L`` that depend on ``x`` or ``t`` (returned as indices);
        the other rows are constant on the interval and integrated exactly by the caller.
        """
        key = id(lagrange)
        cached = self._cache.get(key)
        if cached is not None and cached[0] is lagrange:
            return cached[1], cached[2]
        nx = prob.nx
        npi = int(prob.p.numel())
        xs = ca.SX.sym("x", nx)
        ua = ca.SX.sym("u", prob.nu + prob.n_aux)
        pa = ca.SX.sym("p", prob.np_ode + npi + 2)
        u, aux = ua[: prob.nu], ua[prob.nu :]
        p_ode, pi = pa[: prob.np_ode], pa[prob.np_ode : prob.np_ode + npi]
        t0, T = pa[-2], pa[-1]
        s = ca.SX.sym("s")
        L = lagrange(xs, u, aux, t0 + s, T, pi)
        xt = ca.vertcat(xs, s)
        rows = tuple(i for i in range(L.numel()) if ca.depends_on(L[i], xt))
        xdot = prob.ode(xs, u, p_ode)
        x = xs
        if rows:
            q = ca.SX.sym("q", len(rows))
            x = ca.vertcat(xs, q, s)
            xdot = ca.vertcat(xdot, L[list(rows)], 1)
        ode_aug = ca.Function("ode_aug", [x, ua, pa], [xdot], ["x", "u", "p"], ["xdot"])
        F = rk_integrator(f"{prob.name}_interval", ode_aug, None, self.n_substeps, self.method)
        self._cache[key] = (lagrange, F, rows)
        return F, rows

    def _interval(
        self,
        prob: OptimalControlProblem,
        lagrange: ca.Function,
        xk: ca.SX,
        vk: ca.SX,
        uk: ca.SX,
        ak: ca.SX,
        p_ode: ca.SX,
        pik: ca.SX,
        tk: ca.SX | float,
        h: ca.SX | float,
        T: ca.SX | float,
    ) -> IntervalPieces:
        nx, nL = prob.nx, lagrange.numel_out(0)
        if self.step is not None:
            x_end = self.step(x0=xk, u=uk, p=p_ode, dt=h)["xf"]
            if nL:
                L0 = lagrange(xk, uk, ak, tk, T, pik)
                L1 = lagrange(x_end, uk, ak, tk + h, T, pik)
                quad = 0.5 * h * (L0 + L1)
            else:
                quad = ca.SX(0, 1)
            return IntervalPieces(x_end, ca.SX(0, 1), np.zeros(0), quad)
        F, rows = self._augmented_map(prob, lagrange)
        nD = len(rows)
        x_start = ca.vertcat(xk, ca.DM.zeros(nD + 1)) if nD else xk
        xf = F(x0=x_start, p=ca.vertcat(p_ode, pik, tk, T), u=ca.vertcat(uk, ak), tf=h)["xf"]
        if nL == 0:
            return IntervalPieces(xf[:nx], ca.SX(0, 1), np.zeros(0), ca.SX(0, 1))
        # rows constant on the interval (no x, no t): exact integral h L
        L_k = lagrange(xk, uk, ak, tk, T, pik) if nD < nL else ca.SX(0, 1)
        parts: list[ca.SX] = [xf[nx + rows.index(i)] if i in rows else h * L_k[i]
                              for i in range(nL)]  # fmt: skip
        quad = ca.vertcat(*parts)
        return IntervalPieces(xf[:nx], ca.SX(0, 1), np.zeros(0), quad)

    def _state_sampler(self, prob: OptimalControlProblem) -> ca.Function:
        """Re-integrate from the node with the same scheme over the partial interval."""
        xk = ca.SX.sym("xk", prob.nx)
        vk = ca.SX.sym("vk", 0)
        uk = ca.SX.sym("uk", prob.nu)
        p = ca.SX.sym("p_ode", prob.np_ode)
        h = ca.SX.sym("h")
        tau = ca.SX.sym("tau")
        if self.step is not None:
            x = self.step(x0=xk, u=uk, p=p, dt=tau * h)["xf"]
        else:
            F = rk_integrator("sample", prob.ode, None, self.n_substeps, self.method)
            x = F(x0=xk, p=p, u=uk, tf=tau * h)["xf"]
        return ca.Function("ms_sampler", [xk, vk, uk, p, h, tau], [x])


__all__ = ["MultipleShooting"]
