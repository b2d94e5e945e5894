"""Safety monitor of the closed loop: keep-out sphere with an approach corridor, range limit.

Evaluated on the TRUE relative state at every sample (never on the measurement). With the
chaser's centre of mass at ``r = R_tl^T rho`` in the target body frame (``R_tl`` target
body -> LVLH, ``rho`` the LVLH relative position):

* keep-out: ``|r| < keep_out_radius_m`` is a violation unless ``r`` lies inside the approach
  cone (apex ``c``, unit axis ``k``, half-angle ``alpha``, all in the target body frame):
  ``angle(r - c, k) <= alpha`` -- the corridor along which docking is allowed;
* range: ``|r| > max_range_m`` is a violation (the chaser left the operations zone).

The approach cone usually starts at the target's docking port and opens along its axis
(:meth:`ApproachCone.from_port`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from dynamics.batched import quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_positive, check_unit_vector
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState

__all__ = ["ApproachCone", "SafetyMonitor", "SafetyViolation"]



@dataclass(frozen=True)
class ApproachCone:
    """A cone fixed in the target body frame.

    Attributes:
        apex_m: apex [m], target body frame.
        axis: unit axis (opening direction), target body frame.
        half_angle_rad: half-angle [rad], in (0, pi/2].
    """

    apex_m: Any
    axis: Any
    half_angle_rad: float

    def __post_init__(self) -> None:
        s = object.__setattr__
        c = as_vector(self.apex_m, 3, "ApproachCone.apex_m")
        k = check_unit_vector(self.axis, "ApproachCone.axis")
        c.setflags(write=False)
        k.setflags(write=False)
        s(self, "apex_m", c)
        s(self, "axis", k)
        a = check_positive(self.half_angle_rad, "half_angle_rad", "rad")
        if a > math.pi / 2:
            raise ModelParameterError(
                f"half_angle_rad = {a:g} rad exceeds pi/2; give the half-angle in radians"
            )
        s(self, "half_angle_rad", a)

    @classmethod
    def from_port(cls, port: DockingPort, half_angle_rad: float) -> ApproachCone:
        """Cone with its apex at ``port`` (a target port) opening along its axis."""
        return cls(port.position_m, port.axis, half_angle_rad)

    def contains(self, r_target_body: Arr) -> bool:
        """True when the point ``r`` [m] (target body frame) is inside the cone (the apex
        itself counts as inside)."""
        d = np.asarray(r_target_body, dtype=float) - self.apex_m
        dn = float(np.linalg.norm(d))
        if dn == 0.0:
            return True
        return float(d @ self.axis) >= dn * math.cos(self.half_angle_rad)


class SafetyViolation(NamedTuple):
    """Why the safety monitor stops a run."""

    kind: str
    """``"keep_out"`` or ``"range"``."""
    message: str
    """Human-readable cause with the numbers."""


@dataclass(frozen=True)
class SafetyMonitor:
    """Safety checks on the truth (module docstring); every one is optional.

    Attributes:
        keep_out_radius_m: radius [m] of the keep-out sphere about the target's centre of
            mass (``None``: no keep-out check).
        approach_cone: corridor inside which the keep-out sphere may be entered
            (``None``: the sphere may never be entered).
        max_range_m: largest allowed distance [m] between the centres of mass (``None``:
            unlimited).
    """

    keep_out_radius_m: float | None = None
    approach_cone: ApproachCone | None = None
    max_range_m: float | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        if self.keep_out_radius_m is not None:
            s(self, "keep_out_radius_m",
              check_positive(self.keep_out_radius_m, "keep_out_radius_m", "m"))
        if self.max_range_m is not None:
            s(self, "max_range_m", check_positive(self.max_range_m, "max_range_m", "m"))
        if self.approach_cone is not None and not isinstance(self.approach_cone, ApproachCone):
            raise ModelParameterError(
                f"approach_cone must be an ApproachCone, got {type(self.approach_cone).__name__}"
            )
        if (self.keep_out_radius_m is not None and self.max_range_m is not None
                and self.max_range_m <= self.keep_out_radius_m):
            raise ModelParameterError(
                f"max_range_m = {self.max_range_m:g} m must exceed keep_out_radius_m = "
                f"{self.keep_out_radius_m:g} m"
            )

    def check(self, truth: RelativeState) -> SafetyViolation | None:
        """The first violated check on the TRUE relative state, or ``None``."""
        rho = np.asarray(truth.rho, dtype=float)
        dist = float(np.linalg.norm(rho))
        if self.max_range_m is not None and dist > self.max_range_m:
            return SafetyViolation(
                "range", f"range {dist:.6g} m exceeds max_range_m = {self.max_range_m:g} m"
            )
        if self.keep_out_radius_m is not None and dist < self.keep_out_radius_m:
            r = quat_to_rot(np.asarray(truth.q_target_to_lvlh, dtype=float)).T @ rho
            if self.approach_cone is None or not self.approach_cone.contains(r):
                where = ("no approach cone" if self.approach_cone is None
                         else "outside the approach cone")
                return SafetyViolation(
                    "keep_out",
                    f"range {dist:.6g} m < keep_out_radius_m = {self.keep_out_radius_m:g} m, "
                    f"{where} (chaser at {np.array2string(r, precision=4)} m, target body)",
                )
        return None
