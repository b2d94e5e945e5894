"""The docking model with a VSCMG chaser: the rigid docking model's translation, target
tumble and attitude kinematics, with the chaser's Euler equation replaced by the hub +
gimbals + wheels dynamics of a VSCMG cluster driven by its servo accelerations.

State ``[x_dock (nx), alpha (n), alpha' (n), Omega (n)]``: ``x_dock`` the state of
:class:`~ocp.problems.docking.model.DockingModel` (chaser ``Om_c`` inertial, chaser body
axes), then the gimbal angles [rad], gimbal rates [rad/s] and wheel speeds [rad/s] of the
``n`` units. Control ``[F (3) N, alpha'' (n) rad/s^2, Omega' (n) rad/s^2]``: body-fixed
thrust and the gimbal-rate and wheel-speed servo accelerations.

Why accelerations, not motor torques: with the torques as controls the gimbal nutation
(frequency ``~ I_s Omega / sqrt(G_g J)``, 10-15 rad/s for small-satellite units) makes the
ODE stiff and the RK4 steps of the transcription would have to resolve it; the motor
torques depend on the state anyway (thesis eqs. 64-65), so they are path constraints
either way, and with piecewise-constant accelerations the gimbal rates and wheel speeds are
piecewise linear, so their bounds at the nodes hold between them exactly.
(:mod:`ocp.problems.slew.vscmg_model` states the same for the slew.)

The chaser's rotation (``servo``: :func:`~ocp.problems.slew.vscmg_model.vscmg_servo_model`
in the NLP, the generic Euler-Poincare :func:`~ocp.problems.slew.vscmg_model.
vscmg_servo_model_full` in the verification, rotor offset and friction included) gives
``Om_c'`` and the motor torques from ``[q, Om_c, alpha, alpha', Omega]``, the accelerations
and the external moment (the gravity-gradient moment of the rigid model when enabled: the
vehicle's inertia at the initial gimbal angles). Two derived quantities:

- the **body torque** ``L = J_c Om_c' - (J_c Om_c) x Om_c - M_gg`` [N m]: the torque an
  ideal actuator would apply to the rigid vehicle of inertia ``J_c`` (``[chaser]
  inertia_kgm2``) to give it the same motion. Bounding it by the ideal torque limit makes
  every VSCMG trajectory a trajectory of the ideal-torque docking model within that limit,
  so the VSCMG minimum time can be no shorter (the consistency check of the tests);
- the **stored momentum** ``h = sum_i [I_s,i Omega_i beta_i + G_g,i alpha'_i g_i]`` [N m s],
  body axes: the units' momentum relative to the hub (thesis eq. 66 minus ``J Om``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from dynamics.vscmg import VscmgSpacecraft
from ocp.problems.docking.model import DockingModel

__all__ = [
    "VscmgDockingFunctions",
    "stored_momentum",
    "vscmg_docking_functions",
    "wheel_momentum_capacity",
]


def wheel_momentum_capacity(sc: VscmgSpacecraft, speed_bounds: tuple[float, float]) -> float:
    """``sum_i I_s,i max|Omega|`` [N m s]: the wheels' summed momentum at the speed bound
    of largest magnitude (an upper bound of ``|h|`` for any array geometry)."""
    w = max(abs(float(v)) for v in speed_bounds)
    return float(sum(u.rotor_spin_inertia * w for u in sc.units))


def stored_momentum(sc: VscmgSpacecraft) -> ca.Function:
    """``h(alpha, alpha_dot, Omega) -> h`` [N m s], body axes (module docstring)."""
    n = sc.n
    al, ald, Og = (ca.SX.sym(k, n) for k in ("alpha", "alpha_dot", "Omega"))
    h = ca.SX.zeros(3)
    for i, u in enumerate(sc.units):
        Gg = float(np.diag(u.gimbal_inertia)[0] + u.rotor_transverse_inertia)
        h = h + u.rotor_spin_inertia * Og[i] * u.spin_axis(al[i])
        h = h + Gg * ald[i] * ca.DM(u.gimbal_axis)
    return ca.Function("stored_momentum", [al, ald, Og], [h],
                       ["alpha", "alpha_dot", "Omega"], ["h"])  # fmt: skip


@dataclass(frozen=True, eq=False)
class VscmgDockingFunctions:
    """The model's Functions (module docstring).

    Attributes:
        ode: ``ode(x, u, p) -> xdot`` (``p`` empty).
        outputs: ``outputs(x, u) -> (tau_motor (2n) N m, L (3) N m, h (3) N m s)``:
            ``[tau_gimbal, tau_rotor]``, the body torque and the stored momentum.
        nx_dock: size of the rigid docking state (the first block).
        n: number of units.
    """

    ode: ca.Function
    outputs: ca.Function
    nx_dock: int
    n: int

    @property
    def nx(self) -> int:
        """State size ``nx_dock + 3 n``."""
        return self.nx_dock + 3 * self.n

    @property
    def nu(self) -> int:
        """Control size ``3 + 2 n``."""
        return 3 + 2 * self.n


def vscmg_docking_functions(model: DockingModel, sc: VscmgSpacecraft,
                            servo: ca.Function) -> VscmgDockingFunctions:  # fmt: skip
    """The composed model (module docstring) of ``model``'s docking with the units of
    ``sc`` whose rotation is ``servo(x_s, u_s, tau_ext) -> (xdot_s, tau_motor)`` on the
    state ``[q, Om, alpha, alpha', Omega]`` (:mod:`ocp.problems.slew.vscmg_model`)."""
    n, nxd = sc.n, model.nx
    x = ca.SX.sym("x", nxd + 3 * n)
    u = ca.SX.sym("u", 3 + 2 * n)
    p = ca.SX.sym("p", 0)
    sl = model.slices
    xd = x[0:nxd]
    al, ald, Og = x[nxd : nxd + n], x[nxd + n : nxd + 2 * n], x[nxd + 2 * n :]
    acc = u[3:]
    rigid = model.ode()(xd, ca.vertcat(u[0:3], ca.SX.zeros(3)), ca.SX.zeros(0))
    Jc = ca.DM(model.chaser.inertia_kgm2)
    Om = xd[sl["Om_c"]]
    gyro = ca.cross(ca.mtimes(Jc, Om), Om)
    M_ext = ca.mtimes(Jc, rigid[sl["Om_c"]]) - gyro  # the rigid model's moment: M_gg or 0
    xs = ca.vertcat(xd[sl["q_c"]], Om, al, ald, Og)
    xs_dot, tau_motor = servo(xs, acc, M_ext)
    dOm = xs_dot[4:7]
    xdot = ca.vertcat(rigid[0 : sl["Om_c"].start], dOm, rigid[sl["Om_c"].stop :],
                      ald, acc)  # fmt: skip
    L = ca.mtimes(Jc, dOm) - gyro - M_ext
    h = stored_momentum(sc)(al, ald, Og)
    ode = ca.Function("vscmg_docking_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
    outputs = ca.Function("vscmg_docking_outputs", [x, u], [tau_motor, L, h], ["x", "u"],
                          ["tau_motor", "L", "h"])  # fmt: skip
    return VscmgDockingFunctions(ode=ode, outputs=outputs, nx_dock=nxd, n=n)
