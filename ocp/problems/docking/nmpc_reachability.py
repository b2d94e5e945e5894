"""Rough authority check of a docking NMPC configuration before it flies.

Can the thrust hold the chaser synchronised at the docked point and at the hold point, each
rigidly attached to the tumbling target (centripetal + Euler acceleration of that point,
plus the orbital differential acceleration ``3 n^2 |c|`` of Clohessy-Wiltshire), can the
torque rotate it with the target at the docked attitude (Euler's equations,
``J dOm + Om x J Om``), and is the horizon longer than the rest-to-rest (bang-bang) time
of the final approach? Only the docked state is a hard limit: a hold point the thrust
cannot hold is flown as a direct approach (:func:`guidance.control.phases.plan_for_tumble`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.envelope import docked_point_demand
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_stage import MODEL_STATE, NX_MODEL
from ocp.problems.docking.nmpc_types import InfeasibleConfigurationError
from ocp.problems.docking.spec import ActuatorLimits

__all__ = [
    "ReachabilityReport",
    "available_acceleration",
    "check_model_state",
    "check_reachability",
    "hold_point_demand",
]


@dataclass(frozen=True)
class ReachabilityReport:
    """Rough authority check of a docking configuration (:func:`check_reachability`).

    Attributes:
        required_acceleration_m_s2: acceleration to hold the chaser at the hold point
            rigidly attached to the tumbling target [m/s^2].
        available_acceleration_m_s2: smallest per-axis thrust acceleration [m/s^2].
        required_torque_Nm: torque to rotate with the target at the docked attitude [N m].
        available_torque_Nm: smallest per-axis torque [N m].
        final_approach_time_s: rest-to-rest time over the hold standoff with the thrust [s].
        approach_time_s: rest-to-rest time over the current port distance [s].
        horizon_s: the NMPC horizon [s].
        warnings: texts of the non-fatal findings.
    """

    required_acceleration_m_s2: float
    available_acceleration_m_s2: float
    required_torque_Nm: float
    available_torque_Nm: float
    final_approach_time_s: float
    approach_time_s: float
    horizon_s: float
    warnings: tuple[str, ...]


def check_model_state(x: Arr) -> Arr:
    """``x`` as a flat float array of the DockingModel state (circular orbit)."""
    xv = np.asarray(x, dtype=float).reshape(-1)
    if xv.size != NX_MODEL:
        raise OcpDefinitionError(
            f"state: expected the {NX_MODEL} DockingModel entries [{', '.join(MODEL_STATE)}], "
            f"got {xv.size}"
        )
    return xv


def available_acceleration(model: DockingModel, actuators: ActuatorLimits) -> float:
    """The smallest per-axis thrust acceleration with the model's chaser mass [m/s^2]."""
    return float(np.min(actuators.thrust_max_N)) / model.chaser.mass_kg


def hold_point_demand(
    model: DockingModel, q_t: Arr, Om_t: Arr, standoff_m: float
) -> tuple[float, float]:
    """``(acceleration [m/s^2], torque [N m])`` to hold the chaser at the docked attitude
    with its port ``standoff_m`` [m] out on the target port axis, rigidly attached to the
    target at attitude ``q_t`` and inertial rate ``Om_t`` [rad/s]: the docked-point demand
    (:func:`~ocp.problems.docking.envelope.docked_point_demand`) plus the orbital
    differential acceleration ``3 n^2 |c|`` (module docstring)."""
    r_t, a_t, _ = model.target_port
    c = r_t - model.docked_rotation @ model.chaser_port[0] + float(standoff_m) * a_t
    acc, torque = docked_point_demand(model, q_t, Om_t, c)
    return acc + 3.0 * model.mean_motion**2 * float(np.linalg.norm(c)), torque


def check_reachability(
    model: DockingModel,
    actuators: ActuatorLimits,
    horizon_s: float,
    x: Arr,
    hold_standoff_m: float,
    margin: float = 0.5,
) -> ReachabilityReport:
    """Rough authority check at the DockingModel state ``x`` for a hold point
    ``hold_standoff_m`` out on the target port axis [m] (module docstring).

    Raises :class:`InfeasibleConfigurationError` when the thrust (or torque) cannot even
    hold the chaser synchronised at the docked point of the tumbling target, or when the
    horizon ``horizon_s`` [s] is shorter than the rest-to-rest time of the final approach
    (the plan could not stop at the port: it would overshoot). Returns the figures and
    warnings (hold point not holdable, or required > ``margin`` x available; horizon
    shorter than the rest-to-rest time over the current port distance: the terminal cost
    must carry the approach).
    """
    xv = check_model_state(x)
    m = model
    q_t, Om_t = xv[MODEL_STATE["q_t"]], xv[MODEL_STATE["Om_t"]]
    acc, torque = hold_point_demand(m, q_t, Om_t, hold_standoff_m)
    acc_docked = hold_point_demand(m, q_t, Om_t, 0.0)[0]
    a_av = available_acceleration(m, actuators)
    t_av = float(np.min(actuators.torque_max_Nm))
    T = float(horizon_s)
    t_final = 2.0 * math.sqrt(max(hold_standoff_m, 1e-9) / a_av)
    g = m.geometry_function(x=xv)
    D = float(np.linalg.norm(np.asarray(g["d"])))
    t_app = 2.0 * math.sqrt(D / a_av)
    if acc_docked > a_av:
        raise InfeasibleConfigurationError(
            f"the thrust cannot follow the tumbling target: the synchronised docked state "
            f"needs {acc_docked:.3g} m/s^2, the thrust gives at most {a_av:.3g} m/s^2 per "
            f"axis (|Om_t| = {np.linalg.norm(Om_t):.3g} rad/s); raise thrust_max_N or wait "
            "for a slower tumble"
        )
    if torque > t_av:
        raise InfeasibleConfigurationError(
            f"the torque cannot rotate the chaser with the target: {torque:.3g} N m needed, "
            f"{t_av:.3g} N m available per axis; raise torque_max_Nm"
        )
    if T < t_final:
        raise InfeasibleConfigurationError(
            f"horizon N * h = {T:g} s is shorter than the rest-to-rest time {t_final:.3g} s "
            f"of the final approach ({hold_standoff_m:g} m at {a_av:.3g} m/s^2): the plan "
            "could not stop at the port; raise N or the sample time"
        )
    warns: list[str] = []
    if acc > a_av:
        warns.append(f"the hold point {hold_standoff_m:g} m out on the port axis cannot be "
                     f"held: it needs {acc:.3g} m/s^2 of {a_av:.3g} m/s^2 (direct approach "
                     "needed)")  # fmt: skip
    elif acc > margin * a_av:
        warns.append(f"little thrust margin: holding the tumbling hold point needs "
                     f"{acc:.3g} of {a_av:.3g} m/s^2")  # fmt: skip
    if torque > margin * t_av:
        warns.append(f"little torque margin: {torque:.3g} of {t_av:.3g} N m")
    if T < t_app:
        warns.append(f"horizon {T:g} s < rest-to-rest time {t_app:.3g} s over the current "
                     f"port distance {D:.3g} m: the goal lies beyond the horizon and the "
                     "terminal cost carries the approach")  # fmt: skip
    return ReachabilityReport(acc, a_av, torque, t_av, t_final, t_app, T, tuple(warns))
