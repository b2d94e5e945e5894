"""High-fidelity two-vehicle truth plant for closed-loop rendezvous simulation.

The chaser and the tumbling target are rigid bodies propagated together in inertial space
(one combined ODE, one CVODES integrator per sample period, built once and reused). The
physics is that of thesis eqs. 1-6 (equations.md §2) with the gravity of equations.md §3
(default: two-body + J2 on the centre of mass, second-order full-body potential with its
gravity-gradient moment, for both bodies; the J2 part of the moment is neglected, as in
``dynamics.gravity.GravityModel.FULL_BODY_J2``). Written with the *inertial* velocity
``v = R nu`` instead of the thesis' body-frame velocity:

    b' = v
    m v' = F_g(b, R) + R (phi_c + phi_d)                 (F_g inertial = -dV/db)
    q' = 1/2 q ⊗ (0, Om)
    J Om' = (J Om) x Om + M_g(b, R) + tau_c + tau_d

which is thesis eqs. 1-4 differentiated through ``v = R nu`` (``v' = R nu' + R Om^ nu``;
tested equal to ``dynamics.rigid_body.RigidBody6DOF``). This is a model distinct from the
controllers' (body-frame velocity, relative or CW models): a smooth inertial velocity lets
CVODES take long steps instead of resolving a 7.5 km/s vector spinning with the tumble;
gravity is evaluated as an inertial force (no ``R R^T`` round trip) and ``R`` is built from
``q / |q|``, so neither the force nor the moment sees the integrator's quaternion norm
drift (without this, a 1e-9 norm drift became a 1e-8 energy drift per orbit). After each
step both quaternions are projected back on the unit sphere (``renormalize_quaternions``).

Measured (one orbit at 500 km, 51.6 deg, 3 deg/s tumble, Adams 1e-12): relative energy
drift of each body 2.4e-12 with 60 s samples, 1.4e-11 with 10 s, 1.4e-10 with 1 s (each
sample restarts CVODES; the drift is the same for both bodies, so the relative state is
far more accurate: with point-mass gravity it matches the exact nonlinear relative motion
to 2 um over the orbit at 1 s samples). One ``step`` takes ~0.15-0.35 ms.

State ``x`` (26) = ``[b, q_wxyz, v, Om]`` of the chaser, then of the target;
control ``u`` (6) = ``[phi_c, tau_c]`` applied to the chaser, body frame (the output of the
actuator model, held over the sample: sample-and-hold); parameter ``p`` (12) =
``[phi_d, tau_d]`` of the chaser then ``[phi_d0, tau_d0]`` of the target, body frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics import batched
from dynamics.errors import ModelParameterError, SolverError
from dynamics.frames import lvlh_angular_velocity, lvlh_rotation, lvlh_to_inertial
from dynamics.gravity import (
    EARTH,
    CentralBody,
    GravityModel,
    full_body_force_moment,
    j2_acceleration,
    point_mass_acceleration,
)
from dynamics.hints import Arr, ParseableEnum
from dynamics.integrators import cvodes_integrator
from dynamics.orbits import OrbitElements, elements_to_cartesian
from dynamics.quaternion import quat_kinematics, quat_to_rot
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from dynamics.validation import as_vector, check_positive, check_unit_quaternion
from guidance.plant.actuators import ActuatorModel
from guidance.plant.mismatch import ControllerParams, ModelMismatch
from guidance.plant.ports import DockingErrors, DockingPort, docking_errors
from guidance.plant.sensors import SensorModel
from guidance.plant.state import PlantState, RelativeState, relative_state

__all__ = [
    "InitialConditions",
    "MultistepMethod",
    "TruthPlant",
    "TruthPlantConfig",
    "circular_orbit",
    "plant_ode",
]


#: Number of integrators (one per distinct sample period) a plant keeps.
MAX_CACHED_INTEGRATORS = 8


class MultistepMethod(ParseableEnum, error=ModelParameterError, label="method"):
    """CVODES linear multistep method."""

    ADAMS = "adams"
    """Adams-Moulton with functional iteration (non-stiff; ~10x less invariant drift than
    BDF at tight tolerances on these problems)."""
    BDF = "bdf"
    """Backward differentiation with Newton iteration (stiff)."""


@dataclass(frozen=True, eq=False)
class TruthPlantConfig:
    """Everything the truth plant needs, validated on construction.

    Attributes:
        chaser: TRUE chaser mass properties.
        target: TRUE target mass properties.
        gravity: gravity on both bodies (default: full-body + J2, equations.md §3).
        central_body: attracting body.
        actuators: chaser actuator model (default ideal).
        sensors: relative-navigation sensor model (default perfect, seed 0).
        mismatch: factors from the true to the controller's mass properties.
        abstol, reltol: CVODES tolerances.
        method: CVODES multistep method (default Adams).
        max_num_steps: CVODES step limit per sample period.
        renormalize_quaternions: project both quaternions on the unit sphere after each
            step.
    """

    chaser: RigidBodyParams
    target: RigidBodyParams
    gravity: GravityModel = GravityModel.FULL_BODY_J2
    central_body: CentralBody = EARTH
    actuators: ActuatorModel = ActuatorModel()
    sensors: SensorModel = SensorModel()
    mismatch: ModelMismatch = ModelMismatch()
    abstol: float = 1e-12
    reltol: float = 1e-12
    method: MultistepMethod = MultistepMethod.ADAMS
    max_num_steps: int = 100_000
    renormalize_quaternions: bool = True

    def __post_init__(self) -> None:
        for field, cls in (
            ("chaser", RigidBodyParams),
            ("target", RigidBodyParams),
            ("central_body", CentralBody),
            ("actuators", ActuatorModel),
            ("sensors", SensorModel),
            ("mismatch", ModelMismatch),
        ):
            value = getattr(self, field)
            if not isinstance(value, cls):
                raise ModelParameterError(
                    f"TruthPlantConfig.{field} must be a {cls.__name__}, got "
                    f"{type(value).__name__}"
                )
        s = object.__setattr__
        s(self, "gravity", GravityModel.parse(self.gravity))
        s(self, "method", MultistepMethod.parse(self.method))
        s(self, "abstol", check_positive(self.abstol, "abstol"))
        s(self, "reltol", check_positive(self.reltol, "reltol"))
        n = self.max_num_steps
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ModelParameterError(f"max_num_steps = {n!r} must be an integer >= 1")

    def controller_params(self) -> ControllerParams:
        """The mass properties a controller should use: the true ones perturbed by
        :attr:`mismatch` (the plant itself always integrates the true ones)."""
        return self.mismatch.controller_params(self.chaser, self.target)

    def chaser_model(self) -> RigidBody6DOF:
        """Thesis-form model of the TRUE chaser (quaternion, same gravity, disturbances)."""
        return RigidBody6DOF(self.chaser, gravity=self.gravity, central_body=self.central_body)

    def target_model(self) -> TumblingTarget:
        """Thesis-form model of the TRUE target (quaternion, same gravity, disturbances)."""
        return TumblingTarget(self.target, gravity=self.gravity, central_body=self.central_body)


def _gravity(
    b: Any, R: Any, params: RigidBodyParams, gravity: GravityModel, body: CentralBody
) -> tuple[Any, Any]:
    """``(F_inertial [N], M_body [N m])`` of ``gravity`` on a body (equations.md §3)."""
    m = params.mass_kg
    zero = ca.DM.zeros(3, 1)
    if gravity is GravityModel.NONE:
        return zero, zero
    if gravity.has_moment:
        F, M, _ = full_body_force_moment(b, R, m, ca.DM(params.inertia_kgm2), body.mu)
    else:
        F, M = m * point_mass_acceleration(b, body.mu), zero
    if gravity.has_j2:
        F = F + m * j2_acceleration(b, body)
    return F, M


def _body_rhs(
    x: Any, phi: Any, tau: Any, params: RigidBodyParams, gravity: GravityModel,
    body: CentralBody,
) -> Any:
    b, q, v, Om = x[0:3], x[3:7], x[7:10], x[10:13]
    R = quat_to_rot(q / ca.norm_2(q))
    J = ca.DM(params.inertia_kgm2)
    F, M = _gravity(b, R, params, gravity, body)
    v_dot = (F + ca.mtimes(R, phi)) / params.mass_kg
    Om_dot = ca.mtimes(ca.DM(params.inertia_inv), ca.cross(ca.mtimes(J, Om), Om) + M + tau)
    return ca.vertcat(v, quat_kinematics(q, Om), v_dot, Om_dot)


def plant_ode(config: TruthPlantConfig) -> ca.Function:
    """``ode(x[26], u[6], p[12]) -> xdot`` of the plant (module docstring), SX."""
    x = ca.SX.sym("x", 26)
    u = ca.SX.sym("u", 6)
    p = ca.SX.sym("p", 12)
    g, cb = config.gravity, config.central_body
    xc = _body_rhs(x[0:13], u[0:3] + p[0:3], u[3:6] + p[3:6], config.chaser, g, cb)
    xt = _body_rhs(x[13:26], p[6:9], p[9:12], config.target, g, cb)
    return ca.Function("truth_plant_ode", [x, u, p], [ca.vertcat(xc, xt)], ["x", "u", "p"],
                       ["xdot"])


def circular_orbit(
    altitude_m: float,
    inclination_rad: float = 0.0,
    raan_rad: float = 0.0,
    arg_latitude_rad: float = 0.0,
    body: CentralBody = EARTH,
) -> OrbitElements:
    """Circular orbit at ``altitude_m`` [m] above ``body.radius`` (angles in radians)."""
    alt = check_positive(altitude_m, "altitude_m", "m")
    return OrbitElements(body.radius + alt, 0.0, inclination_rad, raan_rad, 0.0, arg_latitude_rad)


@dataclass(frozen=True, eq=False)
class InitialConditions:
    """Initial state of the pair: the target's orbit and attitude, the chaser relative to
    the target's LVLH frame.

    Attributes:
        target_orbit: osculating elements of the target, or a number: the altitude [m] of
            a circular equatorial orbit (:func:`circular_orbit` for other planes).
        chaser_position_lvlh_m: ``rho`` [m], LVLH.
        chaser_velocity_lvlh_m_s: ``rho'`` [m/s] seen in the rotating LVLH frame.
        chaser_q_lvlh_wxyz: chaser attitude relative to LVLH (chaser body -> LVLH).
        chaser_rate_body_rad_s: chaser angular velocity w.r.t. inertial, body frame
            [rad/s]; ``None`` (default): rotating with the LVLH frame (LVLH-holding).
        target_q_lvlh_wxyz: target attitude relative to LVLH (target body -> LVLH).
        target_rate_body_rad_s: target tumble rate w.r.t. inertial, body frame [rad/s].
    """

    target_orbit: OrbitElements | float
    chaser_position_lvlh_m: Any
    chaser_velocity_lvlh_m_s: Any = (0.0, 0.0, 0.0)
    chaser_q_lvlh_wxyz: Any = (1.0, 0.0, 0.0, 0.0)
    chaser_rate_body_rad_s: Any = None
    target_q_lvlh_wxyz: Any = (1.0, 0.0, 0.0, 0.0)
    target_rate_body_rad_s: Any = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        orb = self.target_orbit
        if not isinstance(orb, OrbitElements):
            check_positive(orb, "target_orbit (circular altitude)", "m")
        s = object.__setattr__
        s(self, "chaser_position_lvlh_m", as_vector(self.chaser_position_lvlh_m, 3,
                                                    "chaser_position_lvlh_m"))
        s(self, "chaser_velocity_lvlh_m_s", as_vector(self.chaser_velocity_lvlh_m_s, 3,
                                                      "chaser_velocity_lvlh_m_s"))
        s(self, "chaser_q_lvlh_wxyz", check_unit_quaternion(self.chaser_q_lvlh_wxyz,
                                                            "chaser_q_lvlh_wxyz"))
        s(self, "target_q_lvlh_wxyz", check_unit_quaternion(self.target_q_lvlh_wxyz,
                                                            "target_q_lvlh_wxyz"))
        if self.chaser_rate_body_rad_s is not None:
            s(self, "chaser_rate_body_rad_s", as_vector(self.chaser_rate_body_rad_s, 3,
                                                        "chaser_rate_body_rad_s"))
        s(self, "target_rate_body_rad_s", as_vector(self.target_rate_body_rad_s, 3,
                                                    "target_rate_body_rad_s"))

    def target_elements(self, body: CentralBody = EARTH) -> OrbitElements:
        """The target's orbital elements (a bare altitude becomes a circular orbit)."""
        if isinstance(self.target_orbit, OrbitElements):
            return self.target_orbit
        return circular_orbit(float(self.target_orbit), body=body)


class TruthPlant:
    """The two-vehicle truth plant (module docstring).

    ``step(u_body, dt)`` applies the actuator model to the chaser's body-frame command,
    holds the result for ``dt`` seconds and integrates both bodies with a CVODES integrator
    built once per distinct ``dt`` (:meth:`integrator`) and reused. It never integrates a
    NaN/inf command (``NonFiniteCommandError``, before any state change).
    """

    def __init__(self, config: TruthPlantConfig, initial: PlantState | InitialConditions) -> None:
        if not isinstance(config, TruthPlantConfig):
            raise ModelParameterError(
                f"config must be a TruthPlantConfig, got {type(config).__name__}"
            )
        self._config = config
        self._ode = plant_ode(config)
        self._integrators: dict[float, ca.Function] = {}
        xt = ca.SX.sym("x_t", 13)
        F, _ = _gravity(xt[0:3], quat_to_rot(xt[3:7] / ca.norm_2(xt[3:7])), config.target,
                        config.gravity, config.central_body)
        self._target_accel = ca.Function("target_gravity_acceleration", [xt],
                                         [F / config.target.mass_kg], ["x_t"], ["a"])
        self._energy: tuple[ca.Function, ca.Function] | None = None
        self._rng = config.sensors.rng()
        self._state = self._initial_state(initial)

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> TruthPlantConfig:
        """The plant's configuration (true parameters)."""
        return self._config

    @property
    def ode(self) -> ca.Function:
        """``ode(x[26], u[6], p[12]) -> xdot`` integrated by the plant."""
        return self._ode

    @property
    def state(self) -> PlantState:
        """Current TRUE state."""
        return self._state

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self._state.t

    def controller_params(self) -> ControllerParams:
        """Perturbed mass properties for the controller (``config.controller_params()``)."""
        return self._config.controller_params()

    # ------------------------------------------------------------------ initial state
    def _initial_state(self, initial: PlantState | InitialConditions) -> PlantState:
        if isinstance(initial, PlantState):
            x = as_vector(initial.x, 26, "initial.x").copy()
            for k, who in ((3, "chaser"), (16, "target")):
                x[k : k + 4] = check_unit_quaternion(x[k : k + 4], f"initial {who} q_wxyz")
            return PlantState.from_vector(initial.t, x)
        if not isinstance(initial, InitialConditions):
            raise ModelParameterError(
                f"initial must be a PlantState or InitialConditions, got "
                f"{type(initial).__name__}"
            )
        cb = self._config.central_body
        r_t, v_t = elements_to_cartesian(initial.target_elements(cb), cb.mu)
        C = lvlh_rotation(r_t, v_t)
        R_t = C @ batched.quat_to_rot(initial.target_q_lvlh_wxyz)
        q_t = batched.rot_to_quat(R_t)
        x_t = np.concatenate([r_t, q_t, v_t, initial.target_rate_body_rad_s])
        a_t = self._target_acceleration(x_t)
        w = lvlh_angular_velocity(r_t, v_t, a_t)
        r_c, v_c = lvlh_to_inertial(
            r_t, v_t, initial.chaser_position_lvlh_m, initial.chaser_velocity_lvlh_m_s, a_t
        )
        R_cl = batched.quat_to_rot(initial.chaser_q_lvlh_wxyz)
        R_c = C @ R_cl
        Om_c = (R_cl.T @ w if initial.chaser_rate_body_rad_s is None
                else initial.chaser_rate_body_rad_s)
        x_c = np.concatenate([r_c, batched.rot_to_quat(R_c), v_c, Om_c])
        return PlantState.from_vector(0.0, np.concatenate([x_c, x_t]))

    def reset(self, initial: PlantState | InitialConditions) -> PlantState:
        """Restart from ``initial`` (the sensor generator is re-seeded too)."""
        self._state = self._initial_state(initial)
        self._rng = self._config.sensors.rng()
        return self._state

    # ------------------------------------------------------------------ integration
    def integrator(self, dt: float) -> ca.Function:
        """CVODES integrator over one sample period ``dt`` [s] (built on first use, cached;
        ``casadi.integrator`` signature, ``F(x0, p, u) -> xf``)."""
        dt = check_positive(dt, "dt (sample period)", "s")
        F = self._integrators.get(dt)
        if F is None:
            cfg = self._config
            opts: dict[str, Any] = {
                "linear_multistep_method": cfg.method.value,
                "max_num_steps": int(cfg.max_num_steps),
            }
            if cfg.method is MultistepMethod.ADAMS:
                opts["nonlinear_solver_iteration"] = "functional"
            F = cvodes_integrator("truth_plant_step", self._ode, dt, cfg.abstol,
                                  cfg.reltol, **opts)
            if len(self._integrators) >= MAX_CACHED_INTEGRATORS:
                self._integrators.pop(next(iter(self._integrators)))
            self._integrators[dt] = F
        return F

    def step(
        self, u_body: ArrayLike, dt: float, disturbance: ArrayLike | None = None
    ) -> PlantState:
        """Hold the chaser command ``u_body = [phi_c (3) N, tau_c (3) N m]`` (body frame)
        for ``dt`` [s] and advance both bodies; returns the new state (its ``applied`` is
        the actuator output that was integrated).

        Args:
            u_body: controller command, body frame; passed through ``config.actuators``.
            dt: sample period [s] (> 0).
            disturbance: optional body-frame disturbances (12) ``[phi_d, tau_d]`` of the
                chaser then of the target [N, N m], held over the step.

        Raises:
            NonFiniteCommandError: ``u_body`` has NaN or inf (the state is unchanged).
            DimensionError: wrong sizes. StateError: non-finite disturbance.
            SolverError: CVODES failed (the state is unchanged).
        """
        out = self._config.actuators.apply(u_body, dt, self.t)
        p = np.zeros(12) if disturbance is None else as_vector(disturbance, 12, "disturbance")
        F = self.integrator(dt)
        x0 = self._state.x
        try:
            xf = np.asarray(F(x0=x0, u=out.u_applied, p=p)["xf"], dtype=float).reshape(-1)
        except RuntimeError as exc:
            raise SolverError(
                f"CVODES failed on [{self.t:g}, {self.t + dt:g}] s from x = {x0}: {exc}"
            ) from exc
        if not np.all(np.isfinite(xf)):
            raise SolverError(f"CVODES returned a non-finite state at t = {self.t + dt:g} s")
        if self._config.renormalize_quaternions:
            for k in (3, 16):
                xf[k : k + 4] /= np.linalg.norm(xf[k : k + 4])
        self._state = PlantState.from_vector(self.t + dt, xf, out)
        return self._state

    # ------------------------------------------------------------------ relative state
    def _target_acceleration(self, x_t: Arr) -> Arr:
        return np.asarray(self._target_accel(x_t), dtype=float).reshape(3)

    def target_acceleration(self) -> Arr:
        """The target's gravitational acceleration [m/s^2], inertial (defines the LVLH
        frame's rate; the piecewise-constant disturbances are not included)."""
        return self._target_acceleration(self._state.x[13:26])

    def lvlh_frame(self) -> tuple[Arr, Arr]:
        """``(C, omega)``: LVLH -> inertial rotation and the LVLH angular velocity w.r.t.
        inertial [rad/s] in LVLH components, from the TRUE target state."""
        tg = self._state.target
        C = lvlh_rotation(tg.b, tg.v)
        return C, lvlh_angular_velocity(tg.b, tg.v, self.target_acceleration())

    def relative_state(self) -> RelativeState:
        """TRUE relative state in the target's LVLH frame (``guidance.plant.state``)."""
        s = self._state
        return relative_state(s.t, s.chaser, s.target, self.target_acceleration())

    def measure(self, rng: np.random.Generator | None = None) -> RelativeState:
        """Noisy, biased measurement of :meth:`relative_state` (``config.sensors``); draws
        from ``rng``, or from the plant's own generator seeded with ``sensors.seed``."""
        gen = self._rng if rng is None else rng
        return self._config.sensors.measure(self.relative_state(), gen)

    def docking_errors(self, port_chaser: DockingPort, port_target: DockingPort) -> DockingErrors:
        """TRUE port-to-port errors (``guidance.plant.ports``), LVLH and target frame."""
        C, w = self.lvlh_frame()
        return docking_errors(self._state.chaser, self._state.target, port_chaser,
                              port_target, C, w)

    # ------------------------------------------------------------------ invariants
    def energies(self) -> tuple[float, float]:
        """Total energy [J] (kinetic + potential of the gravity option) of the chaser and
        the target, evaluated with ``RigidBody6DOF.energy`` (thesis-form model)."""
        if self._energy is None:
            self._energy = (self._config.chaser_model().energy(),
                            self._config.target_model().energy())
        Ec, Et = self._energy
        s = self._state
        return (float(Ec(s.chaser.thesis_state())[0]), float(Et(s.target.thesis_state())[0]))

