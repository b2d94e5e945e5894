"""One time series of an approach, in the frame it is shown in: what the animation draws.

Both loaders (:mod:`guidance.apps.animate.loaders`: a closed-loop run folder, a solve output
folder) produce an :class:`ApproachFrames`; the renderer (:mod:`guidance.apps.animate.render`)
consumes nothing else.

The display frame (:class:`DisplayFrame`) is centred on the TARGET's centre of mass:

* ``LVLH``: the target's LVLH frame (equations.md §0: x radial outward, y along-track,
  z orbit normal); the target turns in it with its tumble;
* ``TARGET``: the target body frame (what a docking camera on the target sees): the target
  stands still (``target_R = I``) and the chaser comes in along the port axis.

Rotations map body axes to display axes (``p_display = R p_body``), so a point ``r`` fixed
in the chaser is at ``chaser_pos_m + chaser_R r``; positions are in metres, times in
seconds, the thrust in newtons in the chaser body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import Arr, ParseableEnum
from dynamics.validation import (
    as_samples,
    as_vector,
    check_positive,
    check_rotations,
    check_unit_vector,
)
from guidance.plant.ports import DockingPort
from guidance.plant.vscmg_record import UnitLog

__all__ = ["ApproachFrames", "DisplayFrame"]



class DisplayFrame(
    ParseableEnum, error=ModelParameterError, label="display frame",
    invalid="{label} {value!r} is unknown",
):
    """Frame the approach is drawn in (module docstring)."""

    LVLH = "lvlh"
    """Target's LVLH frame, origin at the target's centre of mass."""
    TARGET = "target"
    """Target body frame, origin at the target's centre of mass (the target stands still)."""


def _array(value: Any, shape: tuple[int, ...], name: str, finite: bool = True) -> Arr:
    return as_samples(value, shape, f"ApproachFrames.{name}", finite=finite,
                      fix=" (drop the bad samples first)")  # fmt: skip


@dataclass(frozen=True, eq=False)
class ApproachFrames:
    """The approach as a time series in one display frame (module docstring).

    Arrays have one row per sample (``N >= 1``) and are stored read-only.

    Attributes:
        t: sample times [s], non-decreasing, ``(N,)``.
        chaser_pos_m: chaser centre of mass relative to the target's [m], display frame,
            ``(N, 3)``.
        chaser_R: chaser body -> display frame, ``(N, 3, 3)``.
        target_R: target body -> display frame, ``(N, 3, 3)`` (identity in ``TARGET``).
        thrust_body_N: force acting on the chaser [N], chaser body frame, ``(N, 3)``; NaN
            where there was none (e.g. the final sample of a run).
        chaser_port: the chaser's docking port (chaser body frame), or ``None``.
        target_port: the target's docking port (target body frame), or ``None``.
        keep_out_radius_m: keep-out sphere about the target's centre of mass [m] or ``None``.
        cone_half_angle_rad: approach-cone half-angle [rad] in ``(0, pi/2]`` or ``None``.
        cone_apex_m: cone apex [m], target body frame (``None``: the target port's centre).
        cone_axis: unit cone axis, target body frame (``None``: the target port's axis).
        frame: the display frame.
        chaser_vel_m_s: rate of ``chaser_pos_m`` as seen in the display frame [m/s],
            ``(N, 3)``, or ``None`` (then :attr:`speed_m_s` differentiates positions).
        chaser_box_m: chaser box edge lengths along its body axes [m] (3).
        target_box_m: target box edge lengths along its body axes [m] (3).
        thrust_max_N: force that draws the longest arrow [N] (``None``: the largest
            ``|thrust|`` of the series).
        title: headline of the animation.
        status: how the approach ended (e.g. ``"docked"``), shown on the last frames.
        units: the VSCMG units' record at the samples ``t``
            (:class:`~guidance.plant.vscmg_record.UnitLog`: gimbal angles and rates, wheel
            speeds, stored momentum, singularity measure), drawn in an inset; ``None``
            without units.
    """

    t: Any
    chaser_pos_m: Any
    chaser_R: Any
    target_R: Any
    thrust_body_N: Any
    chaser_port: DockingPort | None = None
    target_port: DockingPort | None = None
    keep_out_radius_m: float | None = None
    cone_half_angle_rad: float | None = None
    cone_apex_m: Any = None
    cone_axis: Any = None
    frame: DisplayFrame = DisplayFrame.LVLH
    chaser_vel_m_s: Any = None
    chaser_box_m: Any = (1.6, 1.2, 1.2)
    target_box_m: Any = (3.0, 3.0, 3.0)
    thrust_max_N: float | None = None
    title: str = ""
    status: str = ""
    units: UnitLog | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        t = np.array(self.t, dtype=float).reshape(-1) if np.ndim(self.t) <= 1 else None
        if t is None or t.size < 1:
            raise DimensionError(
                f"ApproachFrames.t: expected a 1-D array of at least one time, got shape "
                f"{np.shape(self.t)}"
            )
        n = t.size
        t = _array(t, (n,), "t")
        if n > 1 and np.any(np.diff(t) < 0.0):
            raise StateError("ApproachFrames.t must be non-decreasing (samples in time order)")
        s(self, "t", t)
        s(self, "chaser_pos_m", _array(self.chaser_pos_m, (n, 3), "chaser_pos_m"))
        for name in ("chaser_R", "target_R"):
            R = _array(getattr(self, name), (n, 3, 3), name)
            check_rotations(R, f"ApproachFrames.{name}")
            s(self, name, R)
        s(self, "thrust_body_N", _array(self.thrust_body_N, (n, 3), "thrust_body_N",
                                        finite=False))
        if self.chaser_vel_m_s is not None:
            s(self, "chaser_vel_m_s", _array(self.chaser_vel_m_s, (n, 3), "chaser_vel_m_s",
                                             finite=False))
        for name in ("chaser_port", "target_port"):
            p = getattr(self, name)
            if p is not None and not isinstance(p, DockingPort):
                raise ModelParameterError(
                    f"ApproachFrames.{name} must be a DockingPort or None, got "
                    f"{type(p).__name__}"
                )
        if self.keep_out_radius_m is not None:
            s(self, "keep_out_radius_m",
              check_positive(self.keep_out_radius_m, "keep_out_radius_m", "m"))
        if self.cone_half_angle_rad is not None:
            a = check_positive(self.cone_half_angle_rad, "cone_half_angle_rad", "rad")
            if a > math.pi / 2:
                raise ModelParameterError(
                    f"cone_half_angle_rad = {a:g} exceeds pi/2; give the half-angle in radians"
                )
            s(self, "cone_half_angle_rad", a)
        if self.cone_apex_m is not None:
            s(self, "cone_apex_m", as_vector(self.cone_apex_m, 3, "cone_apex_m"))
        if self.cone_axis is not None:
            s(self, "cone_axis", check_unit_vector(self.cone_axis, "cone_axis"))
        if self.cone_half_angle_rad is not None and self.cone_axis is None \
                and self.target_port is None:
            raise ModelParameterError(
                "an approach cone needs its axis: give cone_axis (target body frame) or a "
                "target_port to open it from"
            )
        s(self, "frame", DisplayFrame.parse(self.frame))
        for name in ("chaser_box_m", "target_box_m"):
            box = as_vector(getattr(self, name), 3, name)
            if np.any(box <= 0.0):
                raise ModelParameterError(f"{name} = {box} must be positive edge lengths [m]")
            s(self, name, box)
        if self.thrust_max_N is not None:
            s(self, "thrust_max_N", check_positive(self.thrust_max_N, "thrust_max_N", "N"))
        for name in ("title", "status"):
            if not isinstance(getattr(self, name), str):
                raise ModelParameterError(f"ApproachFrames.{name} must be a string")
        if self.units is not None:
            if not isinstance(self.units, UnitLog):
                raise ModelParameterError(
                    f"ApproachFrames.units must be a UnitLog or None, got "
                    f"{type(self.units).__name__}"
                )
            if self.units.t.shape != (n,):
                raise DimensionError(
                    f"ApproachFrames.units has {self.units.t.size} samples, the approach {n}: "
                    "sample the record at the approach's times (UnitLog.sample)"
                )

    # -- derived series -----------------------------------------------------------------

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def has_cone(self) -> bool:
        """True when an approach cone is to be drawn."""
        return self.cone_half_angle_rad is not None

    @property
    def cone_apex_body_m(self) -> Arr:
        """Cone apex [m], target body frame (the target port's centre by default)."""
        if self.cone_apex_m is not None:
            return np.asarray(self.cone_apex_m)
        if self.target_port is not None:
            return np.asarray(self.target_port.position_m)
        return np.zeros(3)

    @property
    def cone_axis_body(self) -> Arr:
        """Unit cone axis, target body frame (the target port's axis by default)."""
        if self.cone_axis is not None:
            return np.asarray(self.cone_axis)
        if self.target_port is not None:
            return np.asarray(self.target_port.axis)
        return np.array([1.0, 0.0, 0.0])

    def cone_apex(self) -> Arr:
        """Cone apex in the display frame [m], ``(N, 3)`` (it turns with the target)."""
        return np.einsum("nij,j->ni", self.target_R, self.cone_apex_body_m)

    def cone_axis_display(self) -> Arr:
        """Unit cone axis in the display frame, ``(N, 3)``."""
        return np.einsum("nij,j->ni", self.target_R, self.cone_axis_body)

    def chaser_port_pos(self) -> Arr:
        """Chaser port centre in the display frame [m], ``(N, 3)`` (its CM without port)."""
        if self.chaser_port is None:
            return np.array(self.chaser_pos_m)
        r = np.asarray(self.chaser_port.position_m)
        return self.chaser_pos_m + np.einsum("nij,j->ni", self.chaser_R, r)

    def target_port_pos(self) -> Arr:
        """Target port centre in the display frame [m], ``(N, 3)`` (the origin without)."""
        if self.target_port is None:
            return np.zeros((len(self), 3))
        r = np.asarray(self.target_port.position_m)
        return np.einsum("nij,j->ni", self.target_R, r)

    @property
    def port_distance_m(self) -> Arr:
        """Port distance (port centre to port centre) [m] when both ports are known, else
        the range (distance between the centres of mass), ``(N,)``; :attr:`has_ports`
        says which."""
        if self.chaser_port is not None and self.target_port is not None:
            return np.linalg.norm(self.chaser_port_pos() - self.target_port_pos(), axis=1)
        return np.linalg.norm(self.chaser_pos_m, axis=1)

    @property
    def has_ports(self) -> bool:
        """Both ports are known (:attr:`port_distance_m` is port to port)."""
        return self.chaser_port is not None and self.target_port is not None

    @property
    def speed_m_s(self) -> Arr:
        """``|chaser_vel_m_s|`` [m/s] (seen in the display frame), ``(N,)``; from finite
        differences of the positions when no velocity was given (0 for a single sample)."""
        if self.chaser_vel_m_s is not None:
            return np.linalg.norm(self.chaser_vel_m_s, axis=1)
        if len(self) < 2 or self.t[-1] <= self.t[0]:
            return np.zeros(len(self))
        return np.linalg.norm(np.gradient(self.chaser_pos_m, self.t, axis=0), axis=1)

    @property
    def thrust_scale_N(self) -> float:
        """Force [N] drawn with the longest arrow: :attr:`thrust_max_N` or the largest
        finite ``|thrust|`` (1 N when there is none)."""
        if self.thrust_max_N is not None:
            return float(self.thrust_max_N)
        mag = np.linalg.norm(self.thrust_body_N, axis=1)
        mag = mag[np.isfinite(mag)]
        top = float(np.max(mag)) if mag.size else 0.0
        return top if top > 0.0 else 1.0

    def select(self, indices: Any) -> ApproachFrames:
        """The samples at ``indices`` (in time order), everything else unchanged."""
        idx = np.asarray(indices, dtype=np.intp).reshape(-1)
        if idx.size == 0 or np.any(idx < 0) or np.any(idx >= len(self)):
            raise DimensionError(
                f"select: indices must be in [0, {len(self) - 1}], got {idx.tolist()[:8]}..."
            )
        vel = None if self.chaser_vel_m_s is None else self.chaser_vel_m_s[idx]
        return ApproachFrames(
            self.t[idx], self.chaser_pos_m[idx], self.chaser_R[idx], self.target_R[idx],
            self.thrust_body_N[idx], self.chaser_port, self.target_port,
            self.keep_out_radius_m, self.cone_half_angle_rad, self.cone_apex_m,
            self.cone_axis, self.frame, vel, self.chaser_box_m, self.target_box_m,
            self.thrust_scale_N, self.title, self.status,
            None if self.units is None else self.units.sample(self.t[idx]),
        )
