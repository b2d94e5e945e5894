"""Momentum management of a VSCMG chaser: desaturation with thruster torque.

The units absorb every body torque they give the vehicle: their stored momentum ``h``
(relative to the hub, body axes, :func:`ocp.problems.docking.vscmg_model.stored_momentum`)
changes as ``h' = -L - Om x h`` for a body torque ``L``, so a persistent torque demand
(synchronising with a tumbling target, a disturbance) drives ``|h|`` to the units' capacity,
where the wheels saturate and the gimbals reach the singular envelope. Desaturation (Wie,
Space Vehicle Dynamics and Control, sec. 7.5; Sidi, Spacecraft Dynamics and Control, sec.
7.8) applies an EXTERNAL torque from the reaction-control thrusters (fired in couples, no
net force) ``tau_d = sat(-k h)`` and commands the units ``L - tau_d`` at the same time: the
vehicle still receives the commanded ``L`` while ``h' = -(L - tau_d) - Om x h`` drives
``h`` back toward zero at the rate ``k``.

:class:`Desaturation` is the on-board logic with hysteresis: firing starts when
``|h| >= start_fraction * capacity`` and stops when ``|h| <= stop_fraction * capacity``; the
torque is held over a sample (the thrusters' command period). Between firings no external
moment but gravity acts, so the inertial angular momentum of hub + gimbals + wheels is
conserved there when the gravity has no gradient moment (the tests check it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector

__all__ = ["Desaturation", "DesaturationSettings"]


@dataclass(frozen=True)
class DesaturationSettings:
    """Thresholds, gain and torque limit of the desaturation (module docstring); SI.

    Attributes:
        capacity_Nms: the stored-momentum capacity ``h_max`` [N m s].
        start_fraction: firing starts at ``|h| >= start_fraction h_max``.
        stop_fraction: firing stops at ``|h| <= stop_fraction h_max`` (< start).
        gain_1_s: ``k`` of ``tau_d = -k h`` [1/s].
        torque_max_Nm: per-axis limit of the thruster torque [N m].
    """

    capacity_Nms: float
    start_fraction: float = 0.8
    stop_fraction: float = 0.3
    gain_1_s: float = 0.05
    torque_max_Nm: float = 0.1

    def __post_init__(self) -> None:
        for name in ("capacity_Nms", "gain_1_s", "torque_max_Nm"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ModelParameterError(
                    f"DesaturationSettings.{name} = {getattr(self, name)!r} must be a finite "
                    "number > 0"
                )
            object.__setattr__(self, name, v)
        a, b = float(self.start_fraction), float(self.stop_fraction)
        if not (0.0 < b < a <= 1.0):
            raise ModelParameterError(
                f"DesaturationSettings: stop_fraction = {b:g} and start_fraction = {a:g} need "
                "0 < stop_fraction < start_fraction <= 1 (hysteresis); lower stop_fraction"
            )
        object.__setattr__(self, "start_fraction", a)
        object.__setattr__(self, "stop_fraction", b)


@dataclass
class Desaturation:
    """The on-board desaturation logic (module docstring); one :meth:`update` per sample.

    Attributes:
        settings: thresholds, gain, limit.
        firing: whether the thrusters fire over the current sample.
        log: ``(t [s], tau_d (3) [N m])`` of every sample that fired.
    """

    settings: DesaturationSettings
    firing: bool = False
    log: list[tuple[float, Arr]] = field(default_factory=list)

    def update(self, t: float, h_body: ArrayLike) -> Arr:
        """The thruster torque ``tau_d`` [N m] (body axes) to hold over the sample starting
        at ``t`` [s], given the stored momentum ``h_body`` [N m s] (body axes) then."""
        s = self.settings
        h = as_vector(h_body, 3, "h_body")
        level = float(np.linalg.norm(h))
        if not self.firing and level >= s.start_fraction * s.capacity_Nms:
            self.firing = True
        elif self.firing and level <= s.stop_fraction * s.capacity_Nms:
            self.firing = False
        if not self.firing:
            return np.zeros(3)
        tau = np.clip(-s.gain_1_s * h, -s.torque_max_Nm, s.torque_max_Nm)
        self.log.append((float(t), tau.copy()))
        return tau

    def angular_impulse(self, dt: float) -> float:
        """``sum_k |tau_d,k| dt`` [N m s] over the samples that fired, sample period ``dt``
        [s] (what the thrusters delivered)."""
        return float(dt) * float(sum(np.linalg.norm(tau) for _, tau in self.log))
