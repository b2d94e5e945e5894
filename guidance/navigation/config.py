"""Validated settings of the navigation layer: sensors and estimator (``[navigation]``).

All SI (the scenario table converts degrees once, :mod:`guidance.scenario.navigation`).
Noise figures are 1-sigma. Frames of equations.md §0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dynamics.errors import ModelParameterError
from dynamics.hints import ParseableEnum

__all__ = [
    "CovarianceHoldSettings",
    "EstimatorSettings",
    "GyroModel",
    "MheSettings",
    "NavigationConfig",
    "NavigationMode",
    "PoseKind",
    "PoseSensorModel",
    "StarTrackerModel",
]


class NavigationMode(ParseableEnum, error=ModelParameterError, label="mode"):
    """What the controller is fed."""

    IDEAL = "ideal"
    """The plant's relative-state sensor as it is (``[closed_loop.sensors]``: truth plus
    its noise and bias), no estimator."""
    EKF = "ekf"
    """The multiplicative EKF's estimate from the pose sensor, gyro and star tracker."""
    MHE = "mhe"
    """The EKF's estimate, its target model using the inertia ratios of the moving-horizon
    estimator (:mod:`guidance.navigation.mhe`) on the pose sensor's attitude samples once
    they are observable."""


class PoseKind(ParseableEnum, error=ModelParameterError, label="kind"):
    """What the relative sensor measures."""

    POSE = "pose"
    """Lidar/vision pose: the target's position and attitude in chaser axes."""
    RANGE_BEARING = "range_bearing"
    """Range, azimuth and elevation of the target in chaser axes (no attitude)."""


def _nonneg(value: float, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value >= 0.0):
        raise ModelParameterError(f"{name} = {value!r} {unit} must be a finite number >= 0")
    return float(value)


def _positive(value: float, name: str, unit: str) -> float:
    v = _nonneg(value, name, unit)
    if v <= 0.0:
        raise ModelParameterError(f"{name} = {value!r} {unit} must be > 0")
    return v


def _probability(value: float, name: str, high: float = 1.0) -> float:
    v = _nonneg(value, name, "")
    if v >= high:
        raise ModelParameterError(f"{name} = {value!r} must be in [0, {high:g})")
    return v


@dataclass(frozen=True)
class PoseSensorModel:
    """Relative sensor on the chaser (lidar or vision), sampled at ``rate_hz``.

    Position noise ``sigma = position_sigma_m + range_sigma_per_m * range`` per axis (chaser
    axes) [m]; attitude noise a rotation vector in target axes [rad]; a constant bias on
    each. Each sample is lost with probability ``dropout_probability``, or, if not, is an
    outlier with probability ``outlier_probability`` (``outlier_sigma_m`` /
    ``outlier_sigma_rad`` added, 1 sigma). A sample reaches the filter ``latency_s`` after
    it was taken (a whole number of loop samples).

    Attributes:
        kind: pose, or range and bearing only.
        rate_hz: sample rate [Hz] (the loop's sample time must divide its period).
        position_sigma_m, range_sigma_per_m: position noise at zero range [m] and its
            growth with range [m/m].
        attitude_sigma_rad: attitude noise [rad].
        bearing_sigma_rad: azimuth/elevation noise (range_bearing) [rad].
        position_bias_m, attitude_bias_rad: biases [m], [rad] (per axis, same each axis).
        dropout_probability, outlier_probability: per sample.
        outlier_sigma_m, outlier_sigma_rad: size of an outlier [m], [rad].
        latency_s: measurement age when it arrives [s].
        outages_s: scheduled outages ``((t_start, t_end), ...)`` [s, plant time, inclusive]:
            no relative-sensor sample in them (the star tracker and gyro keep working).
        outlier_bursts_s: scheduled outlier bursts ``((t_start, t_end), ...)`` [s, plant
            time, inclusive]: every relative-sensor sample in them is an outlier (the
            ``outlier_sigma_*`` error added), e.g. a reflection or a misidentified feature.
    """

    kind: PoseKind = PoseKind.POSE
    rate_hz: float = 1.0
    position_sigma_m: float = 0.01
    range_sigma_per_m: float = 0.0
    attitude_sigma_rad: float = 0.3 * math.pi / 180.0
    bearing_sigma_rad: float = 0.1 * math.pi / 180.0
    position_bias_m: float = 0.0
    attitude_bias_rad: float = 0.0
    dropout_probability: float = 0.0
    outlier_probability: float = 0.0
    outlier_sigma_m: float = 1.0
    outlier_sigma_rad: float = 10.0 * math.pi / 180.0
    latency_s: float = 0.0
    outages_s: tuple[tuple[float, float], ...] = ()
    outlier_bursts_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "kind", PoseKind.parse(self.kind))
        s(self, "outages_s", _windows(self.outages_s, "outages_s"))
        s(self, "outlier_bursts_s", _windows(self.outlier_bursts_s, "outlier_bursts_s"))
        s(self, "rate_hz", _positive(self.rate_hz, "rate_hz", "Hz"))
        if not 0.01 <= self.rate_hz <= 100.0:
            raise ModelParameterError(f"rate_hz = {self.rate_hz!r} Hz must be in [0.01, 100]")
        for name, unit in (("position_sigma_m", "m"), ("range_sigma_per_m", "m/m"),
                           ("attitude_sigma_rad", "rad"), ("bearing_sigma_rad", "rad"),
                           ("outlier_sigma_m", "m"), ("outlier_sigma_rad", "rad"),
                           ("latency_s", "s")):  # fmt: skip
            s(self, name, _nonneg(getattr(self, name), name, unit))
        for name in ("position_bias_m", "attitude_bias_rad"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ModelParameterError(f"{name} = {v!r} must be a finite number")
            s(self, name, float(v))
        for name in ("dropout_probability", "outlier_probability"):
            s(self, name, _probability(getattr(self, name), name))
        if self.kind is PoseKind.POSE and (self.attitude_sigma_rad <= 0.0
                                           or self.position_sigma_m <= 0.0):
            raise ModelParameterError(
                f"position_sigma_m = {self.position_sigma_m:g} m and attitude_sigma_rad = "
                f"{self.attitude_sigma_rad:g} rad must be > 0 (the filter weighs the pose by "
                "them)")
        if self.kind is PoseKind.RANGE_BEARING and (self.bearing_sigma_rad <= 0.0
                                                    or self.position_sigma_m <= 0.0):
            raise ModelParameterError(
                "range_bearing needs position_sigma_m (range noise) and bearing_sigma_rad > 0")

    def in_outage(self, t: float) -> bool:
        """True when plant time ``t`` [s] is inside a scheduled outage."""
        return any(a - 1e-9 <= t <= b + 1e-9 for a, b in self.outages_s)

    def in_outlier_burst(self, t: float) -> bool:
        """True when plant time ``t`` [s] is inside a scheduled outlier burst."""
        return any(a - 1e-9 <= t <= b + 1e-9 for a, b in self.outlier_bursts_s)

    def period_samples(self, sample_time_s: float) -> int:
        """Loop samples per sensor sample; refuses a period that is not a multiple of the
        loop's sample time."""
        return _multiple(1.0 / self.rate_hz, sample_time_s, "rate_hz", self.rate_hz, "Hz",
                         minimum=1)

    def latency_samples(self, sample_time_s: float) -> int:
        """Loop samples of latency; refuses one that is not a multiple of the sample time."""
        return _multiple(self.latency_s, sample_time_s, "latency_s", self.latency_s, "s",
                         minimum=0)


def _windows(value: object, name: str) -> tuple[tuple[float, float], ...]:
    """``((t0, t1), ...)`` with ``0 <= t0 <= t1`` finite [s]."""
    try:
        pairs = tuple((float(a), float(b)) for a, b in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ModelParameterError(
            f"{name} = {value!r} must be a sequence of (t_start_s, t_end_s) pairs") from exc
    for a, b in pairs:
        if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a <= b):
            raise ModelParameterError(
                f"{name}: window ({a:g}, {b:g}) s must have 0 <= t_start_s <= t_end_s")
    return pairs


def _multiple(value: float, dt: float, key: str, given: float, unit: str, minimum: int) -> int:
    k = round(value / dt)
    if k < minimum or abs(k * dt - value) > 1e-9 * max(1.0, value):
        raise ModelParameterError(
            f"{key} = {given:g} {unit}" + (f" (a period of {value:g} s)" if unit == "Hz" else "")
            + f" is not a whole number (>= {minimum}) of the loop's sample time {dt:g} s; the "
            f"sensor is sampled with the loop: use a multiple of {dt:g} s (or change "
            "[closed_loop] sample_time_s)")
    return int(k)


@dataclass(frozen=True)
class GyroModel:
    """Chaser rate gyro (Farrenkopf model; Markley & Crassidis 2014, §6.2.4): sampled rate
    ``g = Om_c + b + sigma_v / sqrt(dt) n_v`` with ``b' = sigma_u n_u``.

    Attributes:
        arw_rad_s_sqrt_hz: angle random walk ``sigma_v`` [rad/s/sqrt(Hz)] = [rad/sqrt(s)].
        bias_rw_rad_s2_sqrt_hz: rate random walk ``sigma_u`` [rad/s^2/sqrt(Hz)].
        initial_bias_rad_s: true initial bias, each axis [rad/s].
    """

    arw_rad_s_sqrt_hz: float = 1e-5
    bias_rw_rad_s2_sqrt_hz: float = 1e-7
    initial_bias_rad_s: float = 1e-4

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "arw_rad_s_sqrt_hz",
          _nonneg(self.arw_rad_s_sqrt_hz, "arw_rad_s_sqrt_hz", "rad/sqrt(s)"))
        s(self, "bias_rw_rad_s2_sqrt_hz",
          _nonneg(self.bias_rw_rad_s2_sqrt_hz, "bias_rw_rad_s2_sqrt_hz", "rad/s^1.5"))
        b = self.initial_bias_rad_s
        if isinstance(b, bool) or not isinstance(b, int | float) or not math.isfinite(b):
            raise ModelParameterError(f"initial_bias_rad_s = {b!r} must be a finite number")
        s(self, "initial_bias_rad_s", float(b))


@dataclass(frozen=True)
class StarTrackerModel:
    """Chaser star tracker: attitude (body -> LVLH, the orbit known) with a rotation-vector
    noise ``sigma_rad`` in chaser axes, every loop sample."""

    sigma_rad: float = 1e-4

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma_rad", _positive(self.sigma_rad, "sigma_rad", "rad"))


@dataclass(frozen=True)
class EstimatorSettings:
    """EKF tuning.

    Attributes:
        accel_psd_m2_s3: translational white-acceleration PSD ``q_a`` [m^2/s^3] (unmodelled
            differential gravity, thrust errors).
        target_alpha_psd_rad2_s3: target angular-acceleration PSD [rad^2/s^3] (inertia
            error, gravity-gradient moment).
        chaser_alpha_psd_rad2_s3: extra chaser attitude-rate PSD [rad^2/s^3] (torque and
            inertia errors within a step).
        gate_probability: chi-square gate: a measurement whose NIS exceeds this quantile
            is rejected (0.9973: the 3-sigma-equivalent gate).
        initial_position_sigma_m, initial_velocity_sigma_m_s, initial_attitude_sigma_rad,
        initial_rate_sigma_rad_s, initial_bias_sigma_rad_s: initial 1-sigma [m, m/s, rad,
            rad/s, rad/s]; the closed loop starts from the first pose sample and replaces
            the position and attitude ones by the sensors' (velocity, rates and bias start
            at zero).
        n_substeps: RK4 steps per filter step.
        reinitialize_after: this many consecutive relative-sensor samples gated out
            re-initialise the filter from the newest one (a first sample that was an
            outlier, or a lost track, would otherwise gate out every good sample after
            it); 0: never.
    """

    accel_psd_m2_s3: float = 1e-6
    target_alpha_psd_rad2_s3: float = 1e-8
    chaser_alpha_psd_rad2_s3: float = 1e-6
    gate_probability: float = 0.9973
    initial_position_sigma_m: float = 0.1
    initial_velocity_sigma_m_s: float = 0.05
    initial_attitude_sigma_rad: float = 0.02
    initial_rate_sigma_rad_s: float = 3.0 * math.pi / 180.0
    initial_bias_sigma_rad_s: float = 0.03 * math.pi / 180.0
    n_substeps: int = 2
    reinitialize_after: int = 5

    def __post_init__(self) -> None:
        s = object.__setattr__
        r = self.reinitialize_after
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r <= 10000:
            raise ModelParameterError(
                f"reinitialize_after = {r!r} must be an integer in [0, 10000] (0: never)")
        for name, unit in (("accel_psd_m2_s3", "m^2/s^3"),
                           ("target_alpha_psd_rad2_s3", "rad^2/s^3"),
                           ("chaser_alpha_psd_rad2_s3", "rad^2/s^3")):  # fmt: skip
            s(self, name, _nonneg(getattr(self, name), name, unit))
        for name, unit in (("initial_position_sigma_m", "m"),
                           ("initial_velocity_sigma_m_s", "m/s"),
                           ("initial_attitude_sigma_rad", "rad"),
                           ("initial_rate_sigma_rad_s", "rad/s"),
                           ("initial_bias_sigma_rad_s", "rad/s")):  # fmt: skip
            s(self, name, _positive(getattr(self, name), name, unit))
        g = self.gate_probability
        if isinstance(g, bool) or not isinstance(g, int | float) or not 0.5 <= g < 1.0:
            raise ModelParameterError(f"gate_probability = {g!r} must be in [0.5, 1)")
        k = self.n_substeps
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 100:
            raise ModelParameterError(f"n_substeps = {k!r} must be an integer in [1, 100]")


@dataclass(frozen=True)
class MheSettings:
    """The inertia-ratio MHE in the loop (``mode = "mhe"``, :mod:`guidance.navigation.mhe`).

    Attributes:
        window: relative-sensor samples per window minus one (``K`` intervals of the
            sensor's period).
        every: sensor samples between two solves (each solve warm-started from the last).
        observable_sigma: the log-ratio 1-sigma (the window's information plus its
            arrival cost) below which the ratios are observable and handed to the EKF's
            target model (0.1: 10 %).
        prior_sigma_log: 1-sigma of the arrival cost on the log ratios about the nominal
            inertia's before any window is solved (later windows take the previous
            estimate and its information).
    """

    window: int = 30
    every: int = 10
    observable_sigma: float = 0.1
    prior_sigma_log: float = 0.5

    def __post_init__(self) -> None:
        for name, lo, hi in (("window", 2, 1000), ("every", 1, 1000)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ModelParameterError(f"{name} = {v!r} must be an integer in [{lo}, {hi}]")
        for name in ("observable_sigma", "prior_sigma_log"):
            object.__setattr__(self, name, _positive(getattr(self, name), name, ""))


@dataclass(frozen=True)
class CovarianceHoldSettings:
    """Hold outside the keep-out zone while the estimate is too uncertain.

    The approach may not enter (and leaves) its final phase while the 1-sigma of the
    estimated relative position (``sqrt(trace P_rho)``) exceeds ``position_sigma_m`` or
    that of the target's attitude (``sqrt(trace P_th_t)``) exceeds ``attitude_sigma_rad``;
    it resumes once both are below ``resume_fraction`` of their thresholds (hysteresis).
    ``None`` disables a threshold; both ``None``: no hold.

    Attributes:
        position_sigma_m: position 1-sigma threshold [m].
        attitude_sigma_rad: target attitude 1-sigma threshold [rad].
        resume_fraction: fraction of the thresholds to resume below, in (0, 1].
    """

    position_sigma_m: float | None = None
    attitude_sigma_rad: float | None = None
    resume_fraction: float = 0.5

    def __post_init__(self) -> None:
        for name, unit in (("position_sigma_m", "m"), ("attitude_sigma_rad", "rad")):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _positive(v, name, unit))
        f = _positive(self.resume_fraction, "resume_fraction", "")
        if f > 1.0:
            raise ModelParameterError(f"resume_fraction = {f!r} must be in (0, 1]")
        object.__setattr__(self, "resume_fraction", f)

    @property
    def enabled(self) -> bool:
        """True when a threshold is set."""
        return self.position_sigma_m is not None or self.attitude_sigma_rad is not None


@dataclass(frozen=True)
class NavigationConfig:
    """Everything the navigation layer needs.

    Attributes:
        mode: ideal knowledge (the plant's sensor) or the EKF's estimate.
        pose: the relative sensor.
        gyro, star_tracker: the chaser's attitude sensors.
        estimator: the EKF's tuning.
        mhe: the inertia-ratio MHE (used when ``mode = "mhe"``).
        hold: the covariance-driven hold of the approach.
        seed: seed of the navigation sensors' noise (``None``: follow
            ``[closed_loop.sensors] seed``, so ``--seed`` and campaigns vary both).
    """

    mode: NavigationMode = NavigationMode.IDEAL
    pose: PoseSensorModel = field(default_factory=PoseSensorModel)
    gyro: GyroModel = field(default_factory=GyroModel)
    star_tracker: StarTrackerModel = field(default_factory=StarTrackerModel)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    seed: int | None = None
    mhe: MheSettings = field(default_factory=MheSettings)
    hold: CovarianceHoldSettings = field(default_factory=CovarianceHoldSettings)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", NavigationMode.parse(self.mode))
        for name, cls in (("pose", PoseSensorModel), ("gyro", GyroModel),
                          ("star_tracker", StarTrackerModel),
                          ("estimator", EstimatorSettings), ("mhe", MheSettings),
                          ("hold", CovarianceHoldSettings)):  # fmt: skip
            if not isinstance(getattr(self, name), cls):
                raise ModelParameterError(
                    f"NavigationConfig.{name} must be a {cls.__name__}, got "
                    f"{type(getattr(self, name)).__name__}")
        s = self.seed
        if s is not None and (isinstance(s, bool) or not isinstance(s, int) or s < 0):
            raise ModelParameterError(f"seed = {s!r} must be an integer >= 0 or None")

    @property
    def enabled(self) -> bool:
        """True when the controller is fed the estimate."""
        return self.mode in (NavigationMode.EKF, NavigationMode.MHE)
