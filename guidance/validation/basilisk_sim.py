"""Basilisk builders: the same spacecraft as the project's models, simulated by Basilisk.

Basilisk (AVS Lab, University of Colorado; PyPI package ``bsk``, optional extra
``validation``) is imported lazily, inside the functions, so the rest of the toolkit never
needs it. One hub (``spacecraft.Spacecraft``) with the given mass and inertia about its
centre of mass (``r_BcB_B = 0``, so hub point B is the centre of mass), optionally:

- a central body (``gravityEffector.GravBodyData``, ``isCentralBody``) with a point-mass
  model or a degree-2 ``SphericalHarmonicsGravityModel`` carrying only ``J2``
  (``cBar[2][0] = -J2 / sqrt(5)``: Basilisk's coefficients are fully normalised). With no
  planet ephemeris message the planet sits at the inertial origin with its frame equal to
  N, so the J2 axis is ``N_z`` as in ``dynamics.gravity``;
- the gravity-gradient torque (``GravityGradientEffector``, same body);
- further effectors through :class:`BasiliskAttachment` (the hook later reaction-wheel and
  VSCMG cases use to add their state effectors and recorders).

The hub state message ``scStateOutMsg`` is recorded every ``sample_s``; the recorder at
time ``t_k`` holds the state at ``t_k`` (the first row is the initial state).
"""

from __future__ import annotations

import enum
import importlib.metadata
import importlib.util
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.gravity import EARTH, CentralBody
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_inertia, check_positive
from guidance.validation.conventions import basilisk_to_ours

__all__ = [
    "BASILISK_MISSING",
    "BasiliskAttachment",
    "BasiliskGravity",
    "BasiliskIntegrator",
    "BasiliskRun",
    "BasiliskSpacecraft",
    "BasiliskTrajectory",
    "basilisk_available",
    "basilisk_gravity_acceleration",
    "basilisk_gravity_gradient_torque",
    "basilisk_version",
    "module_available",
    "run_basilisk",
]

#: Message for a missing Basilisk install (used by the runner's SKIPPED status).
BASILISK_MISSING = (
    "Basilisk is not installed; install the optional extra: "
    "pip install 'arpo-toolkit[validation]' (PyPI package bsk)"
)

_NS = 1_000_000_000  # nanoseconds per second


def module_available(name: str) -> bool:
    """True when module ``name`` can be found (without importing it); a module blocked
    with ``sys.modules[name] = None`` counts as missing."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def basilisk_available() -> bool:
    """True when ``import Basilisk`` would succeed (without importing it)."""
    return module_available("Basilisk")


def basilisk_version() -> str | None:
    """Installed ``bsk`` distribution version, or None."""
    try:
        return importlib.metadata.version("bsk")
    except importlib.metadata.PackageNotFoundError:
        return None


def _require() -> None:
    if not basilisk_available():
        raise ImportError(BASILISK_MISSING)


class BasiliskGravity(enum.Enum):
    """Gravity acting on the hub's centre of mass in the Basilisk simulation."""

    NONE = "none"
    POINT_MASS = "point_mass"
    J2 = "j2"


class BasiliskIntegrator(enum.Enum):
    """Basilisk state integrator (``svIntegrators``)."""

    RK4 = "rk4"
    """Classic fixed-step RK4 (Basilisk's default)."""
    RKF45 = "rkf45"
    """Runge-Kutta-Fehlberg 4(5), adaptive inside each task step."""
    RKF78 = "rkf78"
    """Runge-Kutta-Fehlberg 7(8), adaptive inside each task step."""


@dataclass(frozen=True, eq=False)
class BasiliskSpacecraft:
    """Initial hub state and the forces acting on it, in Basilisk's conventions (SI).

    Attributes:
        mass_kg: hub mass [kg].
        inertia_kgm2: inertia about the centre of mass, body frame [kg m^2] (3x3).
        r_BN_N: initial position [m], inertial. v_BN_N: initial velocity [m/s], inertial.
        sigma_BN: initial MRPs of B relative to N. omega_BN_B: initial rate [rad/s], body.
        gravity: central-body gravity on the centre of mass.
        gravity_gradient: add the ``GravityGradientEffector`` torque (needs gravity).
        central_body: mu, equatorial radius and J2 (identical constants to the project's).
    """

    mass_kg: float
    inertia_kgm2: Any
    r_BN_N: Any = (0.0, 0.0, 0.0)
    v_BN_N: Any = (0.0, 0.0, 0.0)
    sigma_BN: Any = (0.0, 0.0, 0.0)
    omega_BN_B: Any = (0.0, 0.0, 0.0)
    gravity: BasiliskGravity = BasiliskGravity.NONE
    gravity_gradient: bool = False
    central_body: CentralBody = EARTH

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass_kg", check_positive(self.mass_kg, "mass_kg", "kg"))
        object.__setattr__(self, "inertia_kgm2", check_inertia(self.inertia_kgm2, "inertia"))
        for name in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B"):
            object.__setattr__(self, name, as_vector(getattr(self, name), 3, name))
        object.__setattr__(self, "gravity", BasiliskGravity(self.gravity))
        if self.gravity_gradient and self.gravity is BasiliskGravity.NONE:
            raise ModelParameterError(
                "gravity_gradient=True needs a central body: set gravity to POINT_MASS or J2"
            )


@dataclass(frozen=True)
class BasiliskRun:
    """Time settings of a Basilisk run.

    Attributes:
        duration_s: simulated time [s].
        step_s: task (integrator) step [s]; a whole number of nanoseconds.
        sample_s: recorder interval [s], a whole multiple of ``step_s``.
        integrator: RK4 (fixed step) or RKF45/RKF78 (adaptive within each step).
        rel_tol, abs_tol: tolerances of the adaptive integrators (ignored by RK4).
    """

    duration_s: float
    step_s: float
    sample_s: float
    integrator: BasiliskIntegrator = BasiliskIntegrator.RK4
    rel_tol: float = 1e-12
    abs_tol: float = 1e-12

    def __post_init__(self) -> None:
        check_positive(self.duration_s, "duration_s", "s")
        check_positive(self.step_s, "step_s", "s")
        check_positive(self.sample_s, "sample_s", "s")
        object.__setattr__(self, "integrator", BasiliskIntegrator(self.integrator))
        step = round(self.step_s * _NS)
        sample = round(self.sample_s * _NS)
        if abs(step - self.step_s * _NS) > 1e-3 or sample % step != 0:
            raise ModelParameterError(
                f"step_s = {self.step_s!r} s must be whole nanoseconds and sample_s = "
                f"{self.sample_s!r} s a whole multiple of it"
            )

    @property
    def step_ns(self) -> int:
        """Task step [ns]."""
        return round(self.step_s * _NS)

    @property
    def sample_ns(self) -> int:
        """Recorder interval [ns]."""
        return round(self.sample_s * _NS)

    @property
    def stop_ns(self) -> int:
        """Stop time [ns] (the last whole sample at or before ``duration_s``)."""
        n = math.floor(self.duration_s * _NS / self.sample_ns + 1e-9)
        return n * self.sample_ns

    @property
    def sample_times(self) -> Arr:
        """The recorded sample times [s], ``0, sample_s, ..., stop_ns`` (as the recorder)."""
        return np.arange(0.0, self.stop_ns / _NS + 1e-9, self.sample_s, dtype=np.float64)

    def with_step(self, step_s: float) -> BasiliskRun:
        """The same run with another task step (e.g. doubled, for a step-halving estimate)."""
        return BasiliskRun(
            self.duration_s, step_s, self.sample_s, self.integrator, self.rel_tol, self.abs_tol
        )


class BasiliskAttachment(Protocol):
    """Adds effectors/recorders to a Basilisk simulation (reaction wheels, VSCMGs ...)."""

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effectors and recorders, add them to ``spacecraft`` and the task."""

    def collect(self) -> dict[str, Arr]:
        """After the run: recorded arrays by name (rows aligned with the hub samples)."""


@dataclass(frozen=True)
class BasiliskTrajectory:
    """Recorded hub states of a Basilisk run (Basilisk's conventions, SI)."""

    t: Arr
    """Sample times [s], shape (N,)."""
    sigma_BN: Arr
    """MRPs of B relative to N (shadow set), (N, 3)."""
    omega_BN_B: Arr
    """Body rate [rad/s], body frame, (N, 3)."""
    r_BN_N: Arr
    """Position [m], inertial, (N, 3)."""
    v_BN_N: Arr
    """Velocity [m/s], inertial, (N, 3)."""
    extras: dict[str, Arr] = field(default_factory=dict)
    """Arrays collected by attachments."""

    def to_ours(self) -> Arr:
        """States ``[b, q_wxyz, nu, Om]`` (N, 13) in the project's quaternion layout."""
        X: Arr = basilisk_to_ours(self.sigma_BN, self.omega_BN_B, self.r_BN_N, self.v_BN_N)
        return X


def _col(v: ArrayLike) -> list[list[float]]:
    return [[float(a)] for a in np.asarray(v, dtype=float).reshape(3)]


def _grav_body(gravity: BasiliskGravity, body: CentralBody, keep: list[Any]) -> Any:
    from Basilisk.simulation import gravityEffector
    from Basilisk.simulation import sphericalHarmonicsGravityModel as shm

    g = gravityEffector.GravBodyData()
    g.planetName = "central_body"
    g.mu = body.mu
    g.radEquator = body.radius
    g.isCentralBody = True
    if gravity is BasiliskGravity.J2:
        m = shm.SphericalHarmonicsGravityModel()
        m.muBody = body.mu
        m.radEquator = body.radius
        m.maxDeg = 2
        m.cBar = [[1.0], [0.0, 0.0], [-body.j2 / math.sqrt(5.0), 0.0, 0.0]]
        m.sBar = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]
        g.gravityModel = m
        keep.append(m)
    keep.append(g)
    return g


def _integrator(sc: Any, run: BasiliskRun) -> Any:
    from Basilisk.simulation import svIntegrators

    cls = {
        BasiliskIntegrator.RK4: svIntegrators.svIntegratorRK4,
        BasiliskIntegrator.RKF45: svIntegrators.svIntegratorRKF45,
        BasiliskIntegrator.RKF78: svIntegrators.svIntegratorRKF78,
    }[run.integrator]
    integ = cls(sc)
    if run.integrator is not BasiliskIntegrator.RK4:
        hub = sc.hub
        for state in (
            hub.nameOfHubPosition,
            hub.nameOfHubVelocity,
            hub.nameOfHubSigma,
            hub.nameOfHubOmega,
        ):
            integ.setRelativeTolerance(state, run.rel_tol)
            integ.setAbsoluteTolerance(state, run.abs_tol)
    sc.setIntegrator(integ)
    return integ


def run_basilisk(
    craft: BasiliskSpacecraft,
    run: BasiliskRun,
    attachments: Sequence[BasiliskAttachment] = (),
) -> BasiliskTrajectory:
    """Simulate ``craft`` with Basilisk and return the recorded hub states.

    Raises:
        ImportError: Basilisk is not installed (message: how to install it).
    """
    _require()
    from Basilisk.simulation import GravityGradientEffector, gravityEffector, spacecraft
    from Basilisk.utilities import SimulationBaseClass

    keep: list[Any] = []  # keep SWIG objects alive for the whole run
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("validation_process")
    task = "validation_task"
    proc.addTask(sim.CreateNewTask(task, run.step_ns))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "validation_spacecraft"
    keep.append(_integrator(sc, run))
    sc.hub.mHub = craft.mass_kg
    sc.hub.r_BcB_B = _col((0.0, 0.0, 0.0))
    sc.hub.IHubPntBc_B = np.asarray(craft.inertia_kgm2, dtype=float).tolist()
    sc.hub.r_CN_NInit = _col(craft.r_BN_N)
    sc.hub.v_CN_NInit = _col(craft.v_BN_N)
    sc.hub.sigma_BNInit = _col(craft.sigma_BN)
    sc.hub.omega_BN_BInit = _col(craft.omega_BN_B)
    if craft.gravity is not BasiliskGravity.NONE:
        g = _grav_body(craft.gravity, craft.central_body, keep)
        sc.gravField.setGravBodies(gravityEffector.GravBodyVector([g]))
    sim.AddModelToTask(task, sc)
    if craft.gravity_gradient:
        gg = GravityGradientEffector.GravityGradientEffector()
        gg.ModelTag = "gravity_gradient"
        gg.addPlanetName("central_body")
        sc.addDynamicEffector(gg)
        sim.AddModelToTask(task, gg)
        keep.append(gg)
    for att in attachments:
        att.attach(sim, sc, task)
    rec = sc.scStateOutMsg.recorder(run.sample_ns)
    sim.AddModelToTask(task, rec)

    sim.InitializeSimulation()
    sim.ConfigureStopTime(run.stop_ns)
    sim.ExecuteSimulation()

    extras: dict[str, Arr] = {}
    for att in attachments:
        extras.update(att.collect())
    return BasiliskTrajectory(
        t=np.asarray(rec.times(), dtype=float) / _NS,
        sigma_BN=np.asarray(rec.sigma_BN, dtype=float),
        omega_BN_B=np.asarray(rec.omega_BN_B, dtype=float),
        r_BN_N=np.asarray(rec.r_BN_N, dtype=float),
        v_BN_N=np.asarray(rec.v_BN_N, dtype=float),
        extras=extras,
    )


def basilisk_gravity_acceleration(
    r_N: ArrayLike, gravity: BasiliskGravity, body: CentralBody = EARTH
) -> Arr:
    """Basilisk's gravity acceleration [m/s^2] at ``r_N`` [m] (planet frame = N).

    Evaluates the same gravity model ``run_basilisk`` builds (``computeField``).
    """
    _require()
    from Basilisk.simulation import pointMassGravityModel

    keep: list[Any] = []
    if gravity is BasiliskGravity.J2:
        model = _grav_body(gravity, body, keep).gravityModel
    elif gravity is BasiliskGravity.POINT_MASS:
        model = pointMassGravityModel.PointMassGravityModel()
        model.muBody = body.mu
    else:
        return np.zeros(3)
    model.initializeParameters()
    return np.asarray(model.computeField(as_vector(r_N, 3, "r_N")), dtype=float).reshape(3)


def basilisk_gravity_gradient_torque(craft: BasiliskSpacecraft) -> Arr:
    """``GravityGradientEffector`` torque [N m], body frame, at the initial state of ``craft``.

    Runs one task step and returns the torque message at ``t = 0`` (computed from the
    initial state).
    """
    _require()
    from Basilisk.simulation import GravityGradientEffector, gravityEffector, spacecraft
    from Basilisk.utilities import SimulationBaseClass

    if not craft.gravity_gradient:
        raise ModelParameterError("basilisk_gravity_gradient_torque: craft.gravity_gradient is off")
    keep: list[Any] = []
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("gg_process")
    proc.addTask(sim.CreateNewTask("gg_task", _NS))
    sc = spacecraft.Spacecraft()
    sc.hub.mHub = craft.mass_kg
    sc.hub.IHubPntBc_B = np.asarray(craft.inertia_kgm2, dtype=float).tolist()
    sc.hub.r_CN_NInit = _col(craft.r_BN_N)
    sc.hub.v_CN_NInit = _col(craft.v_BN_N)
    sc.hub.sigma_BNInit = _col(craft.sigma_BN)
    sc.hub.omega_BN_BInit = _col(craft.omega_BN_B)
    g = _grav_body(craft.gravity, craft.central_body, keep)
    sc.gravField.setGravBodies(gravityEffector.GravBodyVector([g]))
    sim.AddModelToTask("gg_task", sc)
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.addPlanetName("central_body")
    sc.addDynamicEffector(gg)
    sim.AddModelToTask("gg_task", gg)
    rec = gg.gravityGradientOutMsg.recorder()
    sim.AddModelToTask("gg_task", rec)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(_NS)
    sim.ExecuteSimulation()
    return np.asarray(rec.gravityGradientTorque_B, dtype=float)[0].reshape(3)
