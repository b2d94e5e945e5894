"""The covariance-driven hold of ``arpo track``: leave the reference for a hold point
outside the keep-out zone while the navigation estimate is too uncertain, then dock along
the port axis once it has shrunk.

The decision is the NMPC's, reused: :class:`guidance.control.nav_hold.CovarianceHold`
(``[navigation.hold]`` thresholds on the 1-sigma of the estimated relative position and
target attitude, with its hysteresis). What the tracker
(:class:`~guidance.apps.missions.track.ReferenceTrackingController`) does with it, sample
by sample:

* raised while the reference at the sample keeps the chaser's centre of mass outside the
  keep-out sphere (``|rho_r| >= R``, the approach before its final phase): nothing
  changes; the hold only guards the entry into the zone;
* raised while the reference is inside the sphere (its final phase, or the docked pose
  after its end): the tracker LEAVES the reference for the pose rigidly attached to the
  measured target with the chaser port ``s`` out on the target port axis
  (:func:`~guidance.apps.missions.track.target_hold_sample`), ``s`` moving from the
  chaser's own standoff along the axis at departure to the hold standoff at the approach
  speed (a retreat along the axis, inside the approach cone) and staying there, outside
  the keep-out sphere (the hold point of ``[closed_loop.nmpc] hold_standoff_m``);
* lowered: a glide slope from where ``s`` is, down at the approach speed
  (``approach_speed_m_s``) to 0, then the docked pose on the measured target until the
  success criteria have held; raised again on the way, the retreat starts again from there.

The reference is not rejoined after a departure: the plan was timed for the target's
attitude at its own instants, so a late reference no longer meets the tumbling port.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dynamics.batched import quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.rigid_body import RigidBodyParams
from guidance.apps.missions.track import target_hold_sample
from guidance.control.nav_hold import CovarianceHold
from guidance.control.pd import docking_hold_pose
from guidance.plant import DockingPort, RelativeState
from guidance.reference.protocol import ReferenceSample
from guidance.reference.trajectory import TargetOrbit

__all__ = ["StandoffRamp", "TrackerHold"]


class StandoffRamp:
    """The standoff ``s(t)`` [m]: from ``s0`` at ``t0`` towards ``goal`` at ``speed``
    [m/s], then constant (piecewise linear; its rate is ``+-speed`` until it arrives)."""

    def __init__(self, t0: float, s0: float, goal: float, speed: float) -> None:
        self.t0, self.s0, self.goal, self.speed = float(t0), float(s0), float(goal), float(speed)

    def at(self, t: float) -> tuple[float, float]:
        """``(s [m], s' [m/s])`` at time ``t`` [s]."""
        gap = self.goal - self.s0
        travelled = self.speed * max(0.0, float(t) - self.t0)
        if travelled >= abs(gap):
            return self.goal, 0.0
        sign = math.copysign(1.0, gap)
        return self.s0 + sign * travelled, sign * self.speed


class TrackerHold:
    """The tracker's side of the covariance-driven hold (module docstring).

    Args:
        hold: the hold decision (updated here, once per sample).
        keep_out_radius_m: radius of the keep-out sphere about the target's CM [m].
        hold_standoff_m: the hold point's standoff on the target port axis [m].
        approach_speed_m_s: speed of the retreat and of the glide slope [m/s].
        ports: ``(chaser port, target port)``.
        target: the controller's target mass properties (its tumble's ``Om_t'``).
    """

    def __init__(self, hold: CovarianceHold, keep_out_radius_m: float, hold_standoff_m: float,
                 approach_speed_m_s: float, ports: tuple[DockingPort, DockingPort],
                 target: RigidBodyParams) -> None:  # fmt: skip
        for name, v in (("keep_out_radius_m", keep_out_radius_m),
                        ("hold_standoff_m", hold_standoff_m),
                        ("approach_speed_m_s", approach_speed_m_s)):  # fmt: skip
            if not (math.isfinite(float(v)) and float(v) > 0.0):
                raise ModelParameterError(f"TrackerHold: {name} = {v!r} must be a number > 0")
        self.hold = hold
        self.keep_out_radius_m = float(keep_out_radius_m)
        self.hold_standoff_m = float(hold_standoff_m)
        self.speed = float(approach_speed_m_s)
        self.ports = ports
        self.target = target
        self._docked_cm = np.asarray(docking_hold_pose(*ports, 0.0).position_m, dtype=float)
        self.ramp: StandoffRamp | None = None
        self.departures = 0

    @property
    def departed(self) -> bool:
        """True once the reference has been left (for the rest of the run)."""
        return self.ramp is not None

    def reset(self) -> None:
        """Back on the reference (a new run)."""
        self.ramp = None
        self.departures = 0

    def standoff(self, m: RelativeState) -> float:
        """The chaser's standoff along the target port axis [m] (>= 0): the projection of
        its CM, in target axes, on the axis through the docked CM."""
        R_t = quat_to_rot(np.asarray(m.q_target_to_lvlh, dtype=float))
        c = R_t.T @ np.asarray(m.rho, dtype=float)
        a = np.asarray(self.ports[1].axis, dtype=float)
        return max(0.0, float(a @ (c - self._docked_cm)))

    def reference(self, t: float, m: RelativeState, planned: ReferenceSample,
                  orbit: TargetOrbit) -> tuple[ReferenceSample, list[str]]:  # fmt: skip
        """The sample to track at ``t`` [s] given the planned one, and the events."""
        events = self.hold.update(t)
        raised = self.hold.reason is not None
        if self.ramp is None:
            if not raised:
                return planned, events
            r = orbit.kinematics(float(t))[0][0]
            inside = float(np.linalg.norm(np.asarray(planned.b_r, dtype=float) - r))
            if inside >= self.keep_out_radius_m:
                return planned, events
            s0 = self.standoff(m)
            self.ramp = StandoffRamp(t, s0, self.hold_standoff_m, self.speed)
            self.departures += 1
            events.append(
                f"navigation hold: leaving the reference at t = {t:g} s (its CM {inside:.2f} m "
                f"from the target, inside the {self.keep_out_radius_m:g} m keep-out sphere): "
                f"along the port axis from {s0:.2f} m to the hold point "
                f"{self.hold_standoff_m:g} m out at {self.speed:g} m/s")
        else:
            s_now, _ = self.ramp.at(t)
            goal = self.hold_standoff_m if raised else 0.0
            if goal != self.ramp.goal:
                self.ramp = StandoffRamp(t, s_now, goal, self.speed)
                events.append(
                    f"navigation hold: back to the hold point from {s_now:.2f} m" if raised
                    else f"navigation hold over: glide slope from {s_now:.2f} m to the port at "
                    f"{self.speed:g} m/s (the reference is not rejoined)")
        s, s_dot = self.ramp.at(t)
        return target_hold_sample(m, orbit, self.target, *self.ports, s, s_dot), events


def tracker_hold(controller: Any, hold: CovarianceHold, keep_out_radius_m: float | None,
                 hold_standoff_m: float, approach_speed_m_s: float) -> TrackerHold | None:
    """Attach a :class:`TrackerHold` to a reference-tracking controller (its
    ``nav_hold``); ``None`` (nothing attached) without a keep-out radius or for another
    controller."""
    if keep_out_radius_m is None or not hasattr(controller, "nav_hold"):
        return None
    th = TrackerHold(hold, keep_out_radius_m, hold_standoff_m, approach_speed_m_s,
                     controller.ports, controller.target)  # fmt: skip
    controller.nav_hold = th
    return th
