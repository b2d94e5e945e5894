"""Navigation sensors on the truth: relative pose (or range and bearing), gyro, star tracker.

:class:`NavigationSensors` samples the TRUE relative state of the plant
(:class:`~guidance.plant.state.RelativeState`, target LVLH) at every loop sample and
returns what the sensors output, as a :class:`RelativeState` *view* so that a fault hook
(``PlantInputs.measurement_hook``) can act on it before the estimator sees it:

* ``q_chaser_to_lvlh``: the star tracker, ``q_c ⊗ exp(sigma_st n)`` (chaser axes);
* ``Om_chaser``: the gyro sample, ``Om_c + b + sigma_v / sqrt(dt) n``, the bias a random
  walk ``b_{k+1} = b_k + sigma_u sqrt(dt) n`` (Farrenkopf; Markley & Crassidis 2014 §6.2.4);
* ``rho`` and ``q_target_to_lvlh``: the relative sensor, when it sampled (NaN otherwise, and
  on a dropout), re-expressed in LVLH with the star tracker of the same view so that the
  estimator recovers exactly what the sensor measured (``r_c = -R(q_st)^T rho``,
  ``q_tc = q_st^* ⊗ q_t``):

  - pose: ``r_c = -R(q_c)^T rho + b_p + sigma(range) n``, ``sigma = sigma0 + k range``,
    and ``q_tc = q_c^* ⊗ q_t ⊗ exp(b_a + sigma_a n)`` (target axes);
  - range and bearing: ``[range, azimuth, elevation]`` of ``r_c`` with noise
    (``sigma(range)``, ``sigma_b``), returned as the point ``r_c`` they define;
    ``q_target_to_lvlh`` is NaN;

  no sample inside a scheduled outage (``PoseSensorModel.outages_s``); with probability
  ``outlier_probability``, and always inside a scheduled outlier burst
  (``PoseSensorModel.outlier_bursts_s``), a sample gets an extra error of
  ``outlier_sigma_m`` / ``outlier_sigma_rad`` (1 sigma);
* ``rho_dot`` and ``Om_target``: not measured (NaN).

Every sample draws the same number of normals and uniforms whatever happens, so a seed
gives the same noise for any settings of the probabilities.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.batched import quat_conj, quat_exp, quat_mul, quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.navigation.config import NavigationConfig, PoseKind
from guidance.plant.state import RelativeState

__all__ = ["NavigationSensors", "bearing_point", "range_bearing"]

_NAN3 = np.full(3, np.nan)
_NAN4 = np.full(4, np.nan)


def range_bearing(r: Arr) -> Arr:
    """``[range m, azimuth rad, elevation rad]`` of a point ``r`` (``atan2(y, x)``,
    ``asin(z / range)``)."""
    rng = float(np.linalg.norm(r))
    return np.array([rng, math.atan2(r[1], r[0]), math.asin(max(-1.0, min(1.0, r[2] / rng)))])


def bearing_point(z: Arr) -> Arr:
    """The point of ``[range, azimuth, elevation]`` (inverse of :func:`range_bearing`)."""
    rng, az, el = z
    return rng * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                           math.sin(el)])


def _unit_pos(q: Arr) -> Arr:
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


class NavigationSensors:
    """The sensors of the navigation layer (module docstring), seeded.

    Args:
        config: the navigation settings (sensor models).
        sample_time_s: the loop's sample period [s] (the gyro noise scales with it; the
            pose sensor's period must be a multiple of it).
        seed: noise seed (``None``: fresh entropy).

    Raises:
        ModelParameterError: a pose rate or latency that is not a multiple of the sample
            time.
    """

    def __init__(self, config: NavigationConfig, sample_time_s: float,
                 seed: int | None) -> None:
        if not (math.isfinite(sample_time_s) and sample_time_s > 0.0):
            raise ModelParameterError(f"sample_time_s = {sample_time_s!r} must be > 0 s")
        self.config = config
        self.dt = float(sample_time_s)
        self.period = config.pose.period_samples(self.dt)
        self.rng = np.random.default_rng(seed)
        self.bias = np.full(3, config.gyro.initial_bias_rad_s)
        self.counts = {"pose_samples": 0, "dropouts": 0, "outliers": 0, "outage": 0,
                       "burst": 0}

    def pose_sigma_m(self, range_m: float) -> float:
        """Position (or range) noise at ``range_m`` [m]: ``sigma0 + k range``."""
        p = self.config.pose
        return p.position_sigma_m + p.range_sigma_per_m * range_m

    def measure(self, k: int, truth: RelativeState) -> RelativeState:
        """Sensor outputs at loop sample ``k`` of the true relative state (module docstring);
        advances the gyro bias by one sample."""
        cfg, rng = self.config, self.rng
        n = rng.standard_normal(21)
        u = rng.uniform(size=2)
        q_c = np.asarray(truth.q_chaser_to_lvlh, dtype=float)
        q_st = _unit_pos(quat_mul(q_c, quat_exp(cfg.star_tracker.sigma_rad * n[0:3])))
        gyro = (np.asarray(truth.Om_chaser, dtype=float) + self.bias
                + cfg.gyro.arw_rad_s_sqrt_hz / math.sqrt(self.dt) * n[3:6])
        self.bias = self.bias + cfg.gyro.bias_rw_rad_s2_sqrt_hz * math.sqrt(self.dt) * n[6:9]
        rho, q_t = _NAN3, _NAN4
        if k % self.period == 0:
            self.counts["pose_samples"] += 1
            if cfg.pose.in_outage(float(truth.t)):
                self.counts["outage"] += 1
            elif u[0] < cfg.pose.dropout_probability:
                self.counts["dropouts"] += 1
            else:
                burst = cfg.pose.in_outlier_burst(float(truth.t))
                outlier = burst or u[1] < cfg.pose.outlier_probability
                self.counts["outliers"] += int(outlier)
                self.counts["burst"] += int(burst)
                r_c, q_tc = self._relative(truth, q_c, n[9:21], outlier)
                rho = -quat_to_rot(q_st) @ r_c
                q_t = _unit_pos(quat_mul(q_st, q_tc)) if q_tc is not None else _NAN4
        return RelativeState(float(truth.t), rho, _NAN3.copy(), q_st, q_t, gyro, _NAN3.copy())

    def _relative(self, truth: RelativeState, q_c: Arr, n: Arr,
                  outlier: bool) -> tuple[Arr, Arr | None]:
        p = self.config.pose
        r_c = -quat_to_rot(q_c).T @ np.asarray(truth.rho, dtype=float)
        sigma = self.pose_sigma_m(float(np.linalg.norm(r_c)))
        extra_m = p.outlier_sigma_m * n[6:9] if outlier else np.zeros(3)
        if p.kind is PoseKind.RANGE_BEARING:
            z = range_bearing(r_c)
            z = z + np.array([p.position_bias_m + sigma * n[0] + float(extra_m[0]),
                              p.bearing_sigma_rad * n[1], p.bearing_sigma_rad * n[2]])
            if outlier:
                z[1:3] += p.outlier_sigma_rad * n[9:11]
            z[0] = abs(z[0])
            return bearing_point(z), None
        r_m = r_c + p.position_bias_m + sigma * n[0:3] + extra_m
        dth = p.attitude_bias_rad + p.attitude_sigma_rad * n[3:6]
        if outlier:
            dth = dth + p.outlier_sigma_rad * n[9:12]
        q_tc = quat_mul(quat_mul(quat_conj(q_c), np.asarray(truth.q_target_to_lvlh)),
                        quat_exp(dth))
        return r_m, _unit_pos(q_tc)
