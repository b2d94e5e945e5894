"""Direct multiple shooting with a fixed-step explicit Runge-Kutta map per interval.

On interval ``k`` the control ``(u_k, aux_k)`` and the ODE parameter are held constant
(zero-order hold) and the state is propagated from the node ``x_k`` by ``n_substeps``
steps of an explicit RK method from :func:`dynamics.integrators.rk_integrator`; the gap
``x_{k+1} - F(x_k, u_k)`` is an equality of the NLP (Bock & Plitt 1984; Betts,
*Practical Methods for Optimal Control*, 2nd ed., sec. 4.7). Lagrange terms are integrated
by the same RK map as quadrature states ``q' = L(x, u, aux, t, T, p)`` (and ``s' = 1`` for
the time since ``t_k``), so cost and dynamics have the same order of accuracy.

A custom one-step map (e.g. a Lie-group integrator that keeps a quaternion on the unit
sphere) plugs in through ``step``: a ``casadi.Function`` with inputs named
``x0, u, p, dt`` and output ``xf`` (``u`` the ODE control, ``p`` the ODE parameter, ``dt``
the interval length [s]). Lagrange terms are then integrated by the trapezoid rule on the
interval end points (second order).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dynamics.integrators import RKMethod, rk_integrator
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
        self._cache: dict[int, ca.Function] = {}

    def describe(self) -> str:
        """E.g. ``MultipleShooting(N=40, rk4 x 4)``."""
        how = "custom step" if self.step is not None else f"{self.method.value} x {self.n_substeps}"
        return f"MultipleShooting(N={self.N}, {how})"

    def _n_interval_vars(self, nx: int) -> int:
        return 0

    def _interval_taus(self) -> Arr:
        return np.zeros(0)

    def _augmented_map(self, prob: OptimalControlProblem, lagrange: ca.Function) -> ca.Function:
        """RK map of ``[x; q; s]`` with ``q' = L``, ``s' = 1`` (physical time, tf input)."""
        key = id(lagrange)
        if key in self._cache:
            return self._cache[key]
        nx, nL = prob.nx, lagrange.numel_out(0)
        npi = int(prob.p.numel())
        x = ca.SX.sym("x", nx + (nL + 1 if nL else 0))
        ua = ca.SX.sym("u", prob.nu + prob.n_aux)
        pa = ca.SX.sym("p", prob.np_ode + npi + 2)
        xs, u, aux = x[:nx], ua[: prob.nu], ua[prob.nu :]
        p_ode, pi = pa[: prob.np_ode], pa[prob.np_ode : prob.np_ode + npi]
        t0, T = pa[-2], pa[-1]
        xdot = prob.ode(xs, u, p_ode)
        if nL:
            s = x[-1]
            xdot = ca.vertcat(xdot, lagrange(xs, u, aux, t0 + s, T, pi), 1)
        ode_aug = ca.Function("ode_aug", [x, ua, pa], [xdot], ["x", "u", "p"], ["xdot"])
        F = rk_integrator(f"{prob.name}_interval", ode_aug, None, self.n_substeps, self.method)
        self._cache[key] = F
        return F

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
        F = self._augmented_map(prob, lagrange)
        x_start = ca.vertcat(xk, ca.DM.zeros(nL + 1)) if nL else xk
        xf = F(x0=x_start, p=ca.vertcat(p_ode, pik, tk, T), u=ca.vertcat(uk, ak), tf=h)["xf"]
        quad = xf[nx : nx + nL] if nL else ca.SX(0, 1)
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
