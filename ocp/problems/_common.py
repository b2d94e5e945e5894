"""Pieces shared by the problem families: discretisation spec, horizon spec, re-simulation.

Everything here is SI. The problem builders (:mod:`ocp.problems.docking`,
:mod:`ocp.problems.slew`, :mod:`ocp.problems.transfer`) take a :class:`Discretisation` and a
:class:`Horizon` and re-simulate their optimal controls with CVODES through
:func:`resimulate` (sample-and-hold on the NLP's own intervals, refined between nodes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.gravity import EARTH
from dynamics.hints import Arr, ParseableEnum
from dynamics.integrators import RKMethod, propagate
from ocp.collocation import CollocationScheme, DirectCollocation
from ocp.errors import OcpDefinitionError
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem
from ocp.solvers import SolverConfig
from ocp.transcription import BuildMode, TranscribedOcp, Transcription

#: IPOPT settings used by the problem builders unless a SolverConfig is given: tight
#: tolerance, adaptive barrier (fewer iterations on these problems) and a generous limit.
DEFAULT_IPOPT: dict[str, Any] = {"tol": 1e-8, "max_iter": 1000, "mu_strategy": "adaptive"}


def default_solver() -> SolverConfig:
    """IPOPT with :data:`DEFAULT_IPOPT`."""
    return SolverConfig.ipopt(DEFAULT_IPOPT)


class TranscriptionMethod(ParseableEnum, error=OcpDefinitionError, label="Discretisation.method"):
    """Which direct transcription to use."""

    MULTIPLE_SHOOTING = "multiple_shooting"  #: RK map per interval (ocp.MultipleShooting)
    COLLOCATION = "collocation"  #: orthogonal collocation (ocp.DirectCollocation)


def _finite(value: Any, label: str, unit: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise OcpDefinitionError(f"{label} = {value!r} {unit} must be finite")
    return v


def check_speed_range(bounds: Any, speed0: Any, owner: str, bounds_name: str,
                      speed0_name: str) -> tuple[float, float]:  # fmt: skip
    """The ``(min, max)`` wheel-speed range [rad/s] of a VSCMG specification, checked: both
    finite with ``min < max``, and every initial speed ``speed0`` inside it.

    ``owner``, ``bounds_name`` and ``speed0_name`` name the specification and its two fields
    in the messages (``VscmgDockingSpec.wheel_speed_bounds_rad_s``).

    Raises:
        OcpDefinitionError: a bound not finite, ``min >= max``, or an initial speed outside.
    """
    lo, hi = (float(v) for v in bounds)
    w0 = np.asarray(speed0, dtype=float)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise OcpDefinitionError(
            f"{owner}.{bounds_name} = {bounds!r} is invalid: need finite min < max [rad/s]"
        )
    if np.any(w0 < lo) or np.any(w0 > hi):
        raise OcpDefinitionError(
            f"{owner}.{speed0_name} = {w0.tolist()} is outside {bounds_name} = "
            f"({lo:g}, {hi:g}) rad/s"
        )
    return lo, hi


def _int_at_least(value: Any, lo: int, label: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise OcpDefinitionError(f"{label} = {value!r} is invalid: it must be an integer >= {lo}")
    return int(value)


@dataclass(frozen=True)
class Discretisation:
    """How the continuous problem becomes an NLP.

    Attributes:
        N: number of uniform intervals (>= 1); controls are constant on each.
        method: multiple shooting or direct collocation.
        n_substeps: RK steps per interval (multiple shooting), >= 1.
        rk_method: explicit RK method name (multiple shooting), e.g. ``'rk4'``.
        degree: collocation polynomial degree, 1..5.
        scheme: collocation points, ``'radau'`` or ``'legendre'``.
        build: how the NLP is built (:class:`~ocp.transcription.BuildMode`); every mode
            gives the same NLP.
        integrator: the interval map of multiple shooting: ``'rk'`` (the explicit
            ``rk_method``) or ``'rkmk'`` (Runge-Kutta-Munthe-Kaas with that tableau on the
            model's attitude block, :meth:`ocp.multiple_shooting.MultipleShooting.lie_group`:
            the attitude stays on the group to round-off; for families that name their
            attitude block: the slews).
    """

    N: int = 40
    method: TranscriptionMethod | str = TranscriptionMethod.MULTIPLE_SHOOTING
    n_substeps: int = 4
    rk_method: str = "rk4"
    degree: int = 3
    scheme: str = "radau"
    build: BuildMode | str = BuildMode.AUTO
    integrator: str = "rk"

    def __post_init__(self) -> None:
        object.__setattr__(self, "N", _int_at_least(self.N, 1, "Discretisation.N"))
        object.__setattr__(self, "method", TranscriptionMethod.parse(self.method))
        object.__setattr__(
            self, "n_substeps", _int_at_least(self.n_substeps, 1, "Discretisation.n_substeps")
        )
        try:
            RKMethod.parse(self.rk_method)
        except ValueError as exc:
            raise OcpDefinitionError(f"Discretisation.rk_method: {exc}") from exc
        deg = _int_at_least(self.degree, 1, "Discretisation.degree")
        if deg > 5:
            raise OcpDefinitionError(f"Discretisation.degree = {deg} is invalid: use 1..5")
        object.__setattr__(self, "degree", deg)
        try:
            CollocationScheme(str(self.scheme).lower())
        except ValueError:
            raise OcpDefinitionError(
                f"Discretisation.scheme = {self.scheme!r} is invalid: use 'radau' or 'legendre'"
            ) from None
        try:
            object.__setattr__(self, "build", BuildMode.parse(self.build))
        except ValueError as exc:
            raise OcpDefinitionError(f"Discretisation.build: {exc}") from exc
        if self.integrator not in ("rk", "rkmk"):
            raise OcpDefinitionError(
                f"Discretisation.integrator = {self.integrator!r} is invalid: use 'rk' or "
                "'rkmk'"
            )
        if self.integrator == "rkmk" and self.method is not TranscriptionMethod.MULTIPLE_SHOOTING:
            raise OcpDefinitionError(
                "Discretisation.integrator = 'rkmk' is a multiple-shooting step: set method "
                "= 'multiple_shooting' (collocation has no interval map)"
            )

    def transcription(self, attitude: LieAttitude | None = None) -> Transcription:
        """The :class:`~ocp.transcription.Transcription` object this spec describes.

        ``attitude``: where the model keeps its attitude (needed by ``integrator =
        'rkmk'``; families without one refuse that integrator).
        """
        if self.integrator == "rkmk":
            if attitude is None:
                raise OcpDefinitionError(
                    "Discretisation.integrator = 'rkmk' needs a model with one attitude "
                    "block; this problem family does not name one: use integrator = 'rk'"
                )
            return MultipleShooting.lie_group(
                self.N, attitude.ode, attitude=attitude.kind, attitude_at=attitude.start,
                rate_at=attitude.rate_at, n_substeps=self.n_substeps, method=self.rk_method,
            )  # fmt: skip
        if self.method is TranscriptionMethod.MULTIPLE_SHOOTING:
            return MultipleShooting(self.N, n_substeps=self.n_substeps, method=self.rk_method)
        return DirectCollocation(self.N, degree=self.degree, scheme=self.scheme)

    def transcribe(self, problem: OptimalControlProblem, solver: SolverConfig | None,
                   attitude: LieAttitude | None = None) -> TranscribedOcp:  # fmt: skip
        """``problem`` transcribed as this spec says, built in its :attr:`build` mode."""
        return self.transcription(attitude).transcribe(problem, solver, build=self.build)


@dataclass(frozen=True)
class LieAttitude:
    """Where a model keeps its attitude, for a Lie-group interval map.

    Attributes:
        ode: the problem's ODE ``ode(x, u, p) -> xdot``.
        kind: ``"quaternion"`` or ``"rotation_matrix"``.
        start: index of the attitude block's first entry in ``x``, or a tuple of them for
            several blocks of the same kind (e.g. the docking's chaser and target
            quaternions: each stays on the group).
        rate_at: index of the body rate [rad/s] in ``x`` (``None``: read off the ODE;
            only ``None`` with several blocks).
    """

    ode: ca.Function
    kind: str
    start: int | tuple[int, ...]
    rate_at: int | None = None


@dataclass(frozen=True)
class Horizon:
    """Fixed or free horizon length [s].

    Build with :meth:`fixed` or :meth:`free`. A free horizon is optimised in
    ``[lower_s, upper_s]``; ``guess_s`` (optional) starts the solver.

    Attributes:
        fixed_s: the fixed length [s] (``None`` for a free horizon).
        lower_s, upper_s: bounds of a free horizon [s], ``0 < lower_s <= upper_s``.
        guess_s: initial guess of a free horizon [s] (``None``: the problem estimates one).
    """

    fixed_s: float | None = None
    lower_s: float | None = None
    upper_s: float | None = None
    guess_s: float | None = None

    def __post_init__(self) -> None:
        if self.fixed_s is not None:
            if self.lower_s is not None or self.upper_s is not None or self.guess_s is not None:
                raise OcpDefinitionError(
                    "Horizon: give either fixed_s or (lower_s, upper_s[, guess_s]), not both"
                )
            T = float(self.fixed_s)
            if not math.isfinite(T) or T <= 0.0:
                raise OcpDefinitionError(
                    f"Horizon.fixed_s = {self.fixed_s!r} s is invalid: it must be finite and > 0"
                )
            object.__setattr__(self, "fixed_s", T)
            return
        if self.lower_s is None or self.upper_s is None:
            raise OcpDefinitionError(
                "Horizon: give fixed_s, or both lower_s and upper_s for a free horizon"
            )
        lo, hi = float(self.lower_s), float(self.upper_s)
        if not (math.isfinite(lo) and lo > 0.0):
            raise OcpDefinitionError(
                f"Horizon.lower_s = {self.lower_s!r} s is invalid: it must be finite and > 0"
            )
        if not (math.isfinite(hi) and hi >= lo):
            raise OcpDefinitionError(
                f"Horizon.upper_s = {self.upper_s!r} s is invalid: it must be finite and >= "
                f"lower_s = {lo:g} s"
            )
        object.__setattr__(self, "lower_s", lo)
        object.__setattr__(self, "upper_s", hi)
        if self.guess_s is not None:
            g = float(self.guess_s)
            if not (math.isfinite(g) and lo <= g <= hi):
                raise OcpDefinitionError(
                    f"Horizon.guess_s = {self.guess_s!r} s is invalid: it must lie in "
                    f"[lower_s, upper_s] = [{lo:g}, {hi:g}] s"
                )
            object.__setattr__(self, "guess_s", g)

    @classmethod
    def fixed(cls, T_s: float) -> Horizon:
        """A fixed horizon of ``T_s`` seconds."""
        return cls(fixed_s=T_s)

    @classmethod
    def free(cls, lower_s: float, upper_s: float, guess_s: float | None = None) -> Horizon:
        """A free horizon in ``[lower_s, upper_s]`` seconds."""
        return cls(lower_s=lower_s, upper_s=upper_s, guess_s=guess_s)

    @property
    def is_free(self) -> bool:
        """Whether the horizon length is a decision variable."""
        return self.fixed_s is None

    def apply(self, prob: OptimalControlProblem, guess_s: float) -> None:
        """Set this horizon on ``prob``; ``guess_s`` is used when no guess was given."""
        if self.fixed_s is not None:
            prob.set_horizon(self.fixed_s)
            return
        lo, hi = float(self.lower_s), float(self.upper_s)  # type: ignore[arg-type]
        g = self.guess_s if self.guess_s is not None else float(np.clip(guess_s, lo, hi))
        prob.set_free_horizon(lo, hi, g)


class LimitKind(ParseableEnum, error=OcpDefinitionError, label="limit kind"):
    """Shape of an actuator limit."""

    PER_AXIS = "per_axis"  #: ``|u_i| <= u_max_i`` on each body axis (a box)
    NORM = "norm"  #: ``|u|_2 <= u_max`` (a ball)


@dataclass(frozen=True)
class TargetOrbit:
    """The target's Keplerian orbit.

    Attributes:
        semi_major_axis_m: semi-major axis (the radius of a circular orbit) [m], > 0.
        eccentricity: in ``[0, 1)``; ``> 0`` adds the true anomaly to the state.
        true_anomaly_rad: the target's true anomaly at ``t = 0`` [rad] (eccentric only).
        mu_m3_s2: gravitational parameter [m^3/s^2] (Earth by default).
    """

    semi_major_axis_m: float
    eccentricity: float = 0.0
    true_anomaly_rad: float = 0.0
    mu_m3_s2: float = EARTH.mu

    def __post_init__(self) -> None:
        a = float(self.semi_major_axis_m)
        if not math.isfinite(a) or a <= 0.0:
            raise OcpDefinitionError(
                f"TargetOrbit.semi_major_axis_m = {self.semi_major_axis_m!r} m is invalid: "
                "it must be finite and > 0"
            )
        e = float(self.eccentricity)
        if not math.isfinite(e) or not 0.0 <= e < 1.0:
            raise OcpDefinitionError(
                f"TargetOrbit.eccentricity = {self.eccentricity!r} is invalid: it must be in "
                "[0, 1)"
            )
        mu = float(self.mu_m3_s2)
        if not math.isfinite(mu) or mu <= 0.0:
            raise OcpDefinitionError(f"TargetOrbit.mu_m3_s2 = {self.mu_m3_s2!r} must be > 0")
        if a * (1.0 - e) <= 0.0:
            raise OcpDefinitionError("TargetOrbit: perigee radius a (1 - e) must be > 0")
        object.__setattr__(self, "semi_major_axis_m", a)
        object.__setattr__(self, "eccentricity", e)
        object.__setattr__(
            self, "true_anomaly_rad",
            _finite(self.true_anomaly_rad, "TargetOrbit.true_anomaly_rad", "rad"),
        )  # fmt: skip
        object.__setattr__(self, "mu_m3_s2", mu)

    @classmethod
    def circular(cls, radius_m: float, mu_m3_s2: float = EARTH.mu) -> TargetOrbit:
        """A circular orbit of radius ``radius_m`` [m]."""
        return cls(semi_major_axis_m=radius_m, mu_m3_s2=mu_m3_s2)

    @property
    def mean_motion(self) -> float:
        """``sqrt(mu / a^3)`` [rad/s]."""
        return math.sqrt(self.mu_m3_s2 / self.semi_major_axis_m**3)



def fine_grid(T: float, N: int, per_interval: int) -> Arr:
    """Uniform grid on ``[0, T]`` with ``per_interval`` steps inside each of ``N`` intervals."""
    return np.linspace(0.0, T, N * per_interval + 1)


def resimulate(
    ode: ca.Function,
    x0: Any,
    T: float,
    U: Arr,
    p: Any = None,
    per_interval: int = 10,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
    t_nodes: Arr | None = None,
) -> tuple[Arr, Arr, Arr]:
    """Re-simulate piecewise-constant controls with CVODES on a refined grid.

    Args:
        ode: ``ode(x, u, p) -> xdot``.
        x0: initial state.
        T: horizon [s]; the controls ``U`` (``(N, nu)``, row ``k`` for interval ``k``) are
            held on ``[k T/N, (k+1) T/N)``, or on ``[t_nodes[k], t_nodes[k+1])``.
        p: the ODE parameter (``None`` when empty).
        per_interval: output points inside each interval (>= 1).
        t_nodes: the node times [s] of a non-uniform mesh, ``(N + 1,)`` from 0 to ``T``
            (``None``: uniform).

    Returns:
        ``(t, X, Uf)``: the refined grid ``(M+1,)``, the CVODES states ``(M+1, nx)`` and the
        control held on each refined step ``(M, nu)``.
    """
    U = np.asarray(U, dtype=float)
    N = U.shape[0]
    if t_nodes is None:
        t = fine_grid(T, N, per_interval)
    else:
        tn = np.asarray(t_nodes, dtype=float).reshape(-1)
        if tn.size != N + 1 or np.any(np.diff(tn) <= 0.0):
            raise OcpDefinitionError(
                f"resimulate: t_nodes must be {N + 1} increasing node times, got {tn.size}"
            )
        frac = np.arange(per_interval) / per_interval
        t = np.concatenate([tn[k] + frac * (tn[k + 1] - tn[k]) for k in range(N)] + [tn[-1:]])
    Uf = np.repeat(U, per_interval, axis=0)

    def held(tk: float, _x: Arr) -> Arr:
        j = int(np.searchsorted(t, tk + 1e-9 * (t[1] - t[0]), side="right")) - 1
        return Uf[min(max(j, 0), Uf.shape[0] - 1)]

    # a callable control restarts CVODES at every grid point: the BDF history never spans
    # a control discontinuity (one integrator over the whole grid fails its error test at
    # bang-bang switches with tight tolerances)
    _, X = propagate(ode, x0, t, u=held, p=p, abstol=abstol, reltol=reltol)
    return t, X, Uf


__all__ = [
    "DEFAULT_IPOPT",
    "Discretisation",
    "Horizon",
    "LieAttitude",
    "LimitKind",
    "TargetOrbit",
    "TranscriptionMethod",
    "check_speed_range",
    "default_solver",
    "fine_grid",
    "resimulate",
]
