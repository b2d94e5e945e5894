"""The two-vehicle truth plant with a VSCMG chaser: the docking loop's plant when
``[actuators] type = "vscmg"``.

Same target, gravity, sensors and interface as :class:`~guidance.plant.truth.TruthPlant`
(its ``state`` is the 26-entry rigid-body view, so every monitor and log works unchanged);
the chaser's rotation is the full Euler-Poincare model of its hub and units
(:class:`dynamics.vscmg.VscmgSpacecraft`: rotor offset, gimbal positions, bearing friction;
thesis eqs. 61-69), carried in an extended state ``[x (26), alpha (n), alpha' (n),
gamma' (n)]``, with the inertial-velocity translation of the truth plant (total mass, body
thrust through the centre of mass):

    b' = v,   M v' = F_g + R phi_c,   [q, Om, alpha, alpha', gamma']' = VscmgSpacecraft.ode(
        [q, Om, alpha, alpha', gamma'], [tau_g, tau_r], tau_ext = M_g + tau_d)

The gravity force and gravity-gradient moment are those of the truth plant with the
chaser's whole-vehicle mass properties (``config.chaser``, the inertia at the initial gimbal
angles; the gimbal motion changes it by ``~ sum (J_g + J_r)`` terms, 0.1 % for the shipped
units, which the moment neglects).

``step(u_body, dt)`` takes the controller's ``[phi_c, tau_c]``: the actuator model of the
config clips it (the ideal limits ``thrust_max_N``, ``torque_max_Nm``), the thrust goes to
the thrusters, and the body torque ``L`` is held over the sample while the on-board
attitude actuator loop realises it in continuous time inside the ODE: ``motor_law(x_vscmg,
L, alpha_noise) -> [tau_g, tau_r]`` (the steering law and the gimbal servo,
:func:`~guidance.control.vscmg_realisation.continuous_motor_law`, injected by the caller),
its output passed through the drive limits
(:func:`~guidance.plant.vscmg_chaser.limited_motor_torques`: motor torques clipped,
wheel-speed saturation, gimbal-rate limit). The gimbal-angle sensor error is drawn per
sample (``limits.gimbal_angle_sigma_rad``) and held. Why continuous: a sampled on-board
loop (steering and servo recomputed every inner step, motor torques held) delivered only
70 % of a constant commanded torque over 4 s at 20 Hz (the servo's sample-and-hold lag)
and 98 % at 100 Hz, at 37 ms of CPU per inner step; the continuous loop models drive
electronics running far faster than the 1 Hz guidance, in one CVODES call per sample.

Momentum management (optional, :mod:`guidance.plant.desaturation`): at each sample the
stored momentum ``h`` of the units decides a thruster-couple torque ``tau_d``, held over the
sample as an external moment on the chaser (no net force), while the on-board loop realises
``L - tau_d``: the vehicle receives ``L`` and the units unload toward zero momentum.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError, SolverError
from dynamics.hints import Arr
from dynamics.integrators import cvodes_integrator
from dynamics.quaternion import quat_to_rot
from dynamics.validation import as_vector, check_positive
from dynamics.vscmg import VscmgMode, VscmgSpacecraft
from guidance.plant.desaturation import Desaturation
from guidance.plant.state import PlantState
from guidance.plant.truth import (
    InitialConditions,
    TruthPlant,
    TruthPlantConfig,
    _body_rhs,
    _gravity,
)
from guidance.plant.vscmg_chaser import VscmgDriveLimits, limited_motor_torques
from ocp.problems.docking.vscmg_model import stored_momentum
from ocp.problems.slew import vscmg_singularity_measure

__all__ = ["VscmgTruthPlant", "vscmg_plant_ode"]

def vscmg_plant_ode(
    config: TruthPlantConfig, units: VscmgSpacecraft, motor_law: ca.Function,
    limits: VscmgDriveLimits,
) -> ca.Function:  # fmt: skip
    """``ode(x[26 + 3n], u[3], p[12 + k + n]) -> xdot`` (module docstring), SX: ``u`` the
    thrust ``phi_c`` [N], ``p = [disturbances (12), c (k), alpha_noise (n) rad]`` with ``c``
    the input of ``motor_law(x_vscmg, c, alpha_noise)`` (the body torque ``L`` (3) N m of
    the steering loop; :mod:`guidance.plant.vscmg_unit_truth` feeds servo accelerations)."""
    n = units.n
    k = int(motor_law.size1_in(1))
    x = ca.SX.sym("x", 26 + 3 * n)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 12 + k + n)
    g, cb = config.gravity, config.central_body
    xc = x[0:13]
    b, q = xc[0:3], xc[3:7]
    R = quat_to_rot(q / ca.norm_2(q))
    F, M = _gravity(b, R, config.chaser, g, cb)
    v_dot = (F + ca.mtimes(R, u + p[0:3])) / config.chaser.mass_kg
    xv = ca.vertcat(q, xc[10:13], x[26:])
    tau = motor_law(xv, p[12 : 12 + k], p[12 + k :])
    tg, tr = limited_motor_torques(limits, x[26 + n : 26 + 2 * n], x[26 + 2 * n :],
                                   tau[0:n], tau[n:])  # fmt: skip
    pv = ca.vertcat(M + p[3:6], ca.SX.zeros(units.np - 3))
    dv = units.ode(xv, ca.vertcat(tg, tr), pv)
    chaser = ca.vertcat(xc[7:10], dv[0:4], v_dot, dv[4:7])
    target = _body_rhs(x[13:26], p[6:9], p[9:12], config.target, g, cb)
    return ca.Function("vscmg_truth_plant_ode", [x, u, p], [ca.vertcat(chaser, target, dv[7:])],
                       ["x", "u", "p"], ["xdot"])  # fmt: skip


class VscmgTruthPlant(TruthPlant):
    """The truth plant with a VSCMG chaser (module docstring).

    Args:
        config: as for :class:`TruthPlant`; ``config.chaser`` holds the WHOLE vehicle's
            mass (the translation's) and inertia (the gravity-gradient moment's).
        initial: the pair's initial state.
        units: hub and units (``VscmgMode.VSCMG``, quaternion attitude, no rotor angles).
        internal0: initial ``[alpha (n), alpha' (n), gamma' (n)]`` [rad, rad/s].
        limits: the drive limits and the gimbal-angle noise (its ``thrust_max_N`` is not
            used: the config's actuator model clips the thrust).
        motor_law: the on-board loop (module docstring).
        seed: of the gimbal-angle sensor noise.
        desaturation: momentum management (:mod:`guidance.plant.desaturation`): at each
            sample the stored momentum decides the thruster torque ``tau_d`` held over it,
            applied as an external moment, and the units are commanded ``L - tau_d``;
            ``None``: no momentum management.
    """

    def __init__(self, config: TruthPlantConfig, initial: PlantState | InitialConditions,
                 units: VscmgSpacecraft, internal0: ArrayLike, limits: VscmgDriveLimits,
                 motor_law: ca.Function, seed: int = 0,
                 desaturation: Desaturation | None = None) -> None:  # fmt: skip
        if not isinstance(units, VscmgSpacecraft) or units.mode is not VscmgMode.VSCMG or (
                units.include_rotor_angles or units.attitude.size != 4):  # fmt: skip
            raise ModelParameterError(
                "VscmgTruthPlant.units must be a VscmgSpacecraft in VscmgMode.VSCMG with a "
                "quaternion attitude and no rotor angles"
            )
        super().__init__(config, initial)
        self.units = units
        self.limits = limits
        n = units.n
        self._internal = as_vector(internal0, 3 * n, "internal0").copy()
        self._ode_ext = vscmg_plant_ode(config, units, motor_law, limits)
        self._steps: dict[float, ca.Function] = {}
        self._noise = np.random.default_rng(seed)
        self._measure = vscmg_singularity_measure(units)
        #: Smallest singularity measure ``m = det(C C^T)`` of the unit gimbal-torque
        #: directions at the samples so far (the slew OCP's measure).
        self.singularity_min = float(self._measure(self._internal[:n]))
        self.desaturation = desaturation
        self._stored = stored_momentum(units)
        #: Largest stored momentum ``|h|`` [N m s] at the samples so far.
        self.stored_momentum_max = float(np.linalg.norm(self.stored_momentum()))
        w0 = np.abs(self._internal[2 * n :])
        #: Largest and smallest wheel speed magnitude ``|Omega_i|`` [rad/s] at the samples so
        #: far (every unit).
        self.wheel_speed_peak = float(np.max(w0))
        self.wheel_speed_low = float(np.min(w0))
        #: Per-sample record ``(t, [alpha, alpha', Omega], h)`` from the start (SI, body
        #: axes), one entry per :meth:`step` plus the initial one: the run's gimbal states
        #: and stored momentum (:meth:`unit_history`).
        self._history: list[Arr] = [self._history_row()]

    @property
    def internal(self) -> Arr:
        """``[alpha (n), alpha' (n), gamma' (n)]`` now [rad, rad/s]."""
        return self._internal.copy()

    def vscmg_state(self) -> Arr:
        """The chaser's ``VscmgSpacecraft`` state ``[q, Om, alpha, alpha', gamma']``."""
        x = self.state.x
        return np.concatenate([x[3:7], x[10:13], self._internal])

    def _step_integrator(self, dt: float) -> ca.Function:
        F = self._steps.get(dt)
        if F is None:
            cfg = self.config
            F = cvodes_integrator("vscmg_truth_step", self._ode_ext, dt, cfg.abstol,
                                  cfg.reltol, max_num_steps=int(cfg.max_num_steps))  # fmt: skip
            self._steps[dt] = F
        return F

    def step(self, u_body: ArrayLike, dt: float,
             disturbance: ArrayLike | None = None) -> PlantState:  # fmt: skip
        """Hold ``[phi_c, tau_c]`` for ``dt`` [s]: clipped by the config's actuator model,
        the thrust applied, the torque realised by the on-board loop (module docstring)."""
        out = self.config.actuators.apply(u_body, dt)
        dt = check_positive(dt, "dt (sample period)", "s")
        d = np.zeros(12) if disturbance is None else as_vector(disturbance, 12, "disturbance")
        L = np.asarray(out.u_applied[3:6], dtype=float)
        if self.desaturation is not None:  # thruster couple tau_d, the units take L - tau_d
            tau_d = self.desaturation.update(self.t, self.stored_momentum())
            d = d.copy()
            d[3:6] += tau_d
            L = L - tau_d
        return self._advance(out, L, d, dt)

    def _advance(self, out: Any, law_input: Arr, d: Arr, dt: float) -> PlantState:
        """Integrate one sample: the thrust of the actuator outcome ``out``, the on-board
        loop's input ``law_input`` and the disturbances ``d`` (12) held over ``dt`` [s]; the
        gimbal-angle sensor error drawn and held."""
        n = self.units.n
        sigma = self.limits.gimbal_angle_sigma_rad
        noise = self._noise.normal(0.0, sigma, n) if sigma > 0.0 else np.zeros(n)
        p = np.concatenate([d, np.asarray(law_input, dtype=float).reshape(-1), noise])
        x0 = np.concatenate([self.state.x, self._internal])
        t = self.t
        try:
            x = np.asarray(self._step_integrator(dt)(x0=x0, u=out.u_applied[0:3], p=p)["xf"],
                           dtype=float).reshape(-1)  # fmt: skip
        except RuntimeError as exc:
            raise SolverError(f"CVODES failed on [{t:g}, {t + dt:g}] s: {exc}") from exc
        if not np.all(np.isfinite(x)):
            raise SolverError(f"CVODES returned a non-finite state at t = {t + dt:g} s")
        if self.config.renormalize_quaternions:
            for k in (3, 16):
                x[k : k + 4] /= np.linalg.norm(x[k : k + 4])
        self._internal = x[26:].copy()
        self._state = PlantState.from_vector(t + dt, x[:26], out)
        self.singularity_min = min(self.singularity_min, float(self._measure(x[26 : 26 + n])))
        self.stored_momentum_max = max(self.stored_momentum_max,
                                       float(np.linalg.norm(self.stored_momentum())))
        w = np.abs(x[26 + 2 * n :])
        self.wheel_speed_peak = max(self.wheel_speed_peak, float(np.max(w)))
        self.wheel_speed_low = min(self.wheel_speed_low, float(np.min(w)))
        self._history.append(self._history_row())
        return self._state

    def _history_row(self) -> Arr:
        n = self.units.n
        m = float(self._measure(self._internal[:n]))
        return np.concatenate([[self.t], self._internal, self.stored_momentum(), [m]])

    def unit_history(self) -> Arr:
        """``(samples, 1 + 3 n + 4)``: per sample ``[t, alpha (n), alpha' (n), Omega (n),
        h (3), m]`` [s, rad, rad/s, rad/s, N m s, -]: the gimbal angles and rates, the wheel
        speeds, the stored momentum (body axes, relative to the hub) and the singularity
        measure ``m = det(C C^T)``, from the initial state to the current one."""
        return np.vstack(self._history)

    def reset(self, initial: PlantState | InitialConditions) -> PlantState:
        """Not supported with the VSCMG internal state (build a new plant)."""
        raise ModelParameterError("VscmgTruthPlant.reset: build a new plant instead")

    def stored_momentum(self) -> Arr:
        """The units' stored momentum ``h`` relative to the hub, body axes [N m s]
        (:func:`ocp.problems.docking.vscmg_model.stored_momentum`)."""
        n = self.units.n
        a = self._internal
        return np.asarray(self._stored(a[:n], a[n : 2 * n], a[2 * n :]),
                          dtype=float).reshape(3)  # fmt: skip

    def momentum(self) -> Any:
        """The chaser's inertial angular momentum ``R Pi`` of hub + gimbals + wheels about
        its centre of mass [N m s] (thesis eq. 66)."""
        xv = self.vscmg_state()
        return np.asarray(self.units.momenta(xv, np.zeros(self.units.np))[1],
                          dtype=float).reshape(3)  # fmt: skip
