"""Relative-navigation sensor model: Gaussian noise plus a constant bias, seeded.

A measurement of the true :class:`~guidance.plant.state.RelativeState` is

    rho_m     = rho     + b_p + s_p * n_p          (LVLH components, m)
    rho_dot_m = rho_dot + b_v + s_v * n_v          (LVLH components, m/s)
    q_m       = q ⊗ exp(b_a + s_a * n_a)           (rotation-vector error in the body frame,
                                                    for the chaser and the target attitude)
    Om_m      = Om      + b_w + s_w * n_w          (body frame, chaser and target rates)

with independent standard normal ``n_*`` (3 each), biases ``b_*`` and standard deviations
``s_*`` per axis. The attitude error is multiplied on the right, so
``quat_log(q^-1 ⊗ q_m) = b_a + s_a n_a`` is the error expressed in that body's frame; the
chaser and target attitudes (and rates) get independent draws with the same bias and
sigma. Each measurement draws exactly 18 normals from the generator, in the order
position, velocity, chaser attitude, target attitude, chaser rate, target rate, whether
or not a sigma is zero, so a seed gives the same sequence for any noise levels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.batched import quat_exp, quat_mul
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from guidance.plant.state import RelativeState

__all__ = ["SensorModel"]

Vec3 = tuple[float, float, float]


def _axes(value: Any, name: str, unit: str, nonneg: bool) -> Vec3:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise DimensionError(f"{name}: give one number or 3 (x, y, z) [{unit}], got {value!r}")
    if not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0.0)):
        need = "finite and >= 0" if nonneg else "finite"
        raise ModelParameterError(f"{name} = {value!r} {unit} is invalid: entries must be {need}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class SensorModel:
    """Noise (standard deviation) and bias of each measured quantity; the default is a
    perfect sensor. Each field takes one number (all axes) or three (x, y, z).

    Attributes:
        position_sigma_m, position_bias_m: relative position, LVLH [m].
        velocity_sigma_m_s, velocity_bias_m_s: relative velocity, LVLH [m/s].
        attitude_sigma_rad, attitude_bias_rad: rotation-vector error of the chaser and the
            target attitude, own body frame [rad].
        rate_sigma_rad_s, rate_bias_rad_s: chaser and target body rates [rad/s].
        seed: seed of the generator made by :meth:`rng` (``None``: fresh entropy, not
            reproducible).
    """

    position_sigma_m: Any = 0.0
    position_bias_m: Any = 0.0
    velocity_sigma_m_s: Any = 0.0
    velocity_bias_m_s: Any = 0.0
    attitude_sigma_rad: Any = 0.0
    attitude_bias_rad: Any = 0.0
    rate_sigma_rad_s: Any = 0.0
    rate_bias_rad_s: Any = 0.0
    seed: int | None = 0

    def __post_init__(self) -> None:
        for name, unit in (("position", "m"), ("velocity", "m/s"), ("attitude", "rad"),
                           ("rate", "rad/s")):
            suffix = {"m": "_m", "m/s": "_m_s", "rad": "_rad", "rad/s": "_rad_s"}[unit]
            for kind, nonneg in (("sigma", True), ("bias", False)):
                field = f"{name}_{kind}{suffix}"
                object.__setattr__(self, field, _axes(getattr(self, field), field, unit, nonneg))
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise ModelParameterError(f"seed = {self.seed!r} must be a non-negative int or None")

    def rng(self) -> np.random.Generator:
        """A new ``numpy.random.Generator`` seeded with :attr:`seed`."""
        return np.random.default_rng(self.seed)

    @property
    def is_perfect(self) -> bool:
        """True when every sigma and bias is zero (the measurement is the truth)."""
        return not any(
            any(getattr(self, f))
            for f in (
                "position_sigma_m", "position_bias_m", "velocity_sigma_m_s",
                "velocity_bias_m_s", "attitude_sigma_rad", "attitude_bias_rad",
                "rate_sigma_rad_s", "rate_bias_rad_s",
            )
        )

    def measure(self, truth: RelativeState, rng: np.random.Generator) -> RelativeState:
        """Noisy, biased measurement of ``truth`` (module docstring); draws 18 normals."""
        n = rng.standard_normal(18)

        def add(x: Arr, bias: Vec3, sigma: Vec3, k: int) -> Arr:
            return x + np.asarray(bias) + np.asarray(sigma) * n[3 * k : 3 * k + 3]

        def rot(q: Arr, k: int) -> Arr:
            dq = quat_exp(np.asarray(self.attitude_bias_rad)
                      + np.asarray(self.attitude_sigma_rad) * n[3 * k : 3 * k + 3])
            out = quat_mul(q, dq)
            out = out / np.linalg.norm(out)
            return -out if out[0] < 0.0 else out

        return RelativeState(
            truth.t,
            add(truth.rho, self.position_bias_m, self.position_sigma_m, 0),
            add(truth.rho_dot, self.velocity_bias_m_s, self.velocity_sigma_m_s, 1),
            rot(truth.q_chaser_to_lvlh, 2),
            rot(truth.q_target_to_lvlh, 3),
            add(truth.Om_chaser, self.rate_bias_rad_s, self.rate_sigma_rad_s, 4),
            add(truth.Om_target, self.rate_bias_rad_s, self.rate_sigma_rad_s, 5),
        )
