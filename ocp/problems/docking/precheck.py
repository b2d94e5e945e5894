"""Feasibility pre-checks of a docking specification, before any NLP is built.

Three necessary conditions (:mod:`ocp.problems.bounds`), each refuted in microseconds:

1. *synchronised docked state*: docked, the chaser's centre of mass sits at the point
   ``c = r_t - R* r_c`` fixed in the tumbling target's body; staying there takes the
   acceleration ``|w x (w x c) + dw x c|`` (``w`` the target's rate relative to LVLH,
   ``dw = J_t^-1 (J_t Om_t x Om_t)`` the torque-free Euler term) and the torque
   ``|J_c dOm_c + Om_c x J_c Om_c|`` (Euler's equations at the docked attitude); only for
   the ``synchronised`` terminal set (the others ask for the port state at ``T`` alone);
2. *reach in time*: Clohessy-Wiltshire reachability of the docked point from the initial
   state with the largest thrust acceleration (rest to rest: the bang-bang time
   ``2 sqrt(d / a)``), for some horizon in ``[lower_s, upper_s]``;
3. *final phase*: the chaser's centre of mass leaves the (inflated) keep-out region at the
   phase switch and reaches ``c`` by the end; with the largest thrust acceleration and the
   docked point's speed ``|w| |c|`` at the end, the distance ``s_min (1 + margin) - |c|``
   must be coverable in the final phase's ``f T`` seconds.

The accelerations use the largest the thrust can give in any direction (``|F_max|`` of the
per-axis box or the norm bound, over the chaser's mass) so that only specifications that
no control can satisfy are refused.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.hints import Arr
from ocp.errors import InfeasibleSpecError
from ocp.problems.bounds import (
    HORIZON_MARGIN,
    CwReach,
    first_feasible_horizon_above,
    horizon_window,
    shortest_feasible_horizon,
)
from ocp.problems.docking.envelope import docked_point, docked_point_demand, docking_envelope
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.spec import DockingSpec, LimitKind, TerminalSet

__all__ = [
    "check_closed_loop",
    "check_docking_spec",
    "check_envelope",
    "docked_point_demand",
    "max_thrust_acceleration",
]


def max_thrust_acceleration(spec: DockingSpec) -> float:
    """Largest thrust acceleration in any direction [m/s^2]: ``|F_max| / m`` (the corner of
    a per-axis box, or the norm bound)."""
    F = np.asarray(spec.actuators.thrust_max_N, dtype=float)
    f = float(F[0]) if spec.actuators.thrust_limit is LimitKind.NORM else float(np.linalg.norm(F))
    return f / spec.chaser.mass_kg


def _max_torque(spec: DockingSpec) -> float:
    tau = np.asarray(spec.actuators.torque_max_Nm, dtype=float)
    if spec.actuators.torque_limit is LimitKind.NORM:
        return float(tau[0])
    return float(np.linalg.norm(tau))


def _check_sync(spec: DockingSpec, model: DockingModel, c: Arr, a_max: float) -> None:
    ts = spec.target_state
    acc, torque = docked_point_demand(model, ts.q_lvlh_wxyz, ts.omega_body_rad_s, c)
    rate = math.degrees(float(np.linalg.norm(ts.omega_body_rad_s)))
    orbital = 3.0 * model.mean_motion**2 * float(np.linalg.norm(c))  # CW differential, may help
    if acc > (1.0 + HORIZON_MARGIN) * a_max + orbital:
        need_N = (acc - orbital) / (1.0 + HORIZON_MARGIN) * spec.chaser.mass_kg
        raise InfeasibleSpecError(
            f"[actuators] thrust_max_N = {_fmt(spec.actuators.thrust_max_N)} N cannot follow the "
            f"tumbling port: the docked state ({np.linalg.norm(c):.3g} m from the target's "
            f"centre of mass, [target] tumble {rate:.3g} deg/s, [ports.*] position_m) needs "
            f"{acc:.3g} m/s^2 (|w x (w x c) + dw x c|), the thrust gives at most "
            f"{a_max:.3g} m/s^2 with [chaser] mass_kg = {spec.chaser.mass_kg:g} kg; raise "
            f"[actuators] thrust_max_N above {_per_axis(spec, need_N):.3g} N or slow the tumble",
            keys=("[actuators] thrust_max_N", "[chaser] mass_kg", "[target] tumble_rate_deg_s",
                  "[ports.target] position_m"),
        )  # fmt: skip
    t_max = _max_torque(spec)
    if torque > (1.0 + HORIZON_MARGIN) * t_max:
        need = torque / (1.0 + HORIZON_MARGIN)
        raise InfeasibleSpecError(
            f"[actuators] torque_max_Nm = {_fmt(spec.actuators.torque_max_Nm)} N m cannot "
            f"rotate the chaser with the tumbling target at the docked attitude: Euler's "
            f"equations need {torque:.3g} N m ([target] tumble {rate:.3g} deg/s, [chaser] "
            f"inertia_kgm2), the torque gives at most {t_max:.3g} N m; raise [actuators] "
            f"torque_max_Nm above {_per_axis_torque(spec, need):.3g} N m or slow the tumble",
            keys=("[actuators] torque_max_Nm", "[chaser] inertia_kgm2",
                  "[target] tumble_rate_deg_s"),
        )  # fmt: skip


def _check_final_phase(spec: DockingSpec, model: DockingModel, c: Arr, a_max: float,
                       speed: float) -> None:  # fmt: skip
    ko = spec.constraints.keep_out
    if ko is None or spec.phases:  # phases: each has its own duration bounds
        return
    N = spec.discretisation.N
    f = spec.constraints.final_phase_fraction
    k_s = int(np.clip(round((1.0 - f) * N), 1, max(N - 1, 1)))
    frac = (N - k_s) / N
    _, upper = horizon_window(spec.horizon)
    gap = float(np.min(ko.semi_axes_m)) * (1.0 + ko.margin_fraction) - float(np.linalg.norm(c))
    t_phase = frac * upper
    if gap <= 0.0:
        return
    # the speed at the switch is free, at the end it is the docked point's: the distance
    # covered in t is at most speed t + a t^2 / 2 (ocp.problems.bounds, v0 unbounded)
    reach = speed * t_phase + 0.5 * a_max * t_phase**2
    if gap > (1.0 + HORIZON_MARGIN) * reach:
        g = gap / (1.0 + HORIZON_MARGIN)
        t_need = (math.sqrt(speed**2 + 2.0 * a_max * g) - speed) / a_max
        raise InfeasibleSpecError(
            f"[keep_out] radius_m and [approach_cone] final_phase_fraction = {f:g} leave too "
            f"little time: from the keep-out boundary to the docked point is {gap:.3g} m, "
            f"but the final phase lasts at most {t_phase:.3g} s ({N - k_s} of {N} nodes of "
            f"[horizon] upper_s = {upper:g} s), and the thrust ({a_max:.3g} m/s^2) covers "
            f"at most {reach:.3g} m in it; raise [horizon] upper_s above "
            f"{t_need / frac:.3g} s, raise final_phase_fraction or shrink the keep-out",
            keys=("[keep_out] radius_m", "[approach_cone] final_phase_fraction",
                  "[horizon] upper_s"),
        )  # fmt: skip


def _check_reach(spec: DockingSpec, model: DockingModel, c: Arr, a_max: float,
                 speed: float, window: tuple[float, float], key: str) -> None:  # fmt: skip
    cs = spec.chaser_state
    x0 = np.concatenate([cs.position_lvlh_m, cs.velocity_lvlh_m_s])
    reach = CwReach(model.mean_motion, x0, np.zeros(6), a_max,
                    radius_m=float(np.linalg.norm(c)), speed_m_s=speed)  # fmt: skip
    lower, upper = window
    if shortest_feasible_horizon(reach, lower, upper) is not None:
        return
    d = max(float(np.linalg.norm(cs.position_lvlh_m)) - float(np.linalg.norm(c)), 0.0)
    t_bb = 2.0 * math.sqrt(d / a_max)
    t_ok = first_feasible_horizon_above(reach, upper)
    fix = (f"raise {key} above {t_ok:.3g} s" if math.isfinite(t_ok)
           else f"no horizon up to {1e4 * upper:.3g} s reaches it")  # fmt: skip
    raise InfeasibleSpecError(
        f"{key} = {upper:g} s is shorter than the minimum time to dock: [chaser] "
        f"position_lvlh_m starts {d:.4g} m from the docked point and [actuators] "
        f"thrust_max_N = {_fmt(spec.actuators.thrust_max_N)} N with [chaser] mass_kg = "
        f"{spec.chaser.mass_kg:g} kg gives at most {a_max:.3g} m/s^2 (rest-to-rest "
        f"bang-bang 2 sqrt(d/a) = {t_bb:.4g} s; with the orbital drift the CW bound needs "
        f"{t_ok:.4g} s); {fix}, raise thrust_max_N or start closer",
        keys=(key, "[chaser] position_lvlh_m", "[actuators] thrust_max_N", "[chaser] mass_kg"),
    )


def check_docking_spec(spec: DockingSpec, model: DockingModel) -> None:
    """Refuse ``spec`` with :class:`~ocp.errors.InfeasibleSpecError` when a necessary
    condition of the module docstring fails (microseconds; nothing is built)."""
    c, a_max, speed = _figures(spec, model)
    key = "[horizon] fixed_s" if spec.horizon.fixed_s is not None else "[horizon] upper_s"
    if spec.terminal.set is TerminalSet.SYNCHRONISED:  # staying docked after T, only then
        _check_sync(spec, model, c, a_max)
    _check_reach(spec, model, c, a_max, speed, horizon_window(spec.horizon), key)
    _check_final_phase(spec, model, c, a_max, speed)


def check_closed_loop(spec: DockingSpec, model: DockingModel) -> None:
    """Refuse a closed-loop docking of ``spec`` whose thrust or torque cannot hold the
    synchronised docked state (condition 1 of the module docstring: it could never dock,
    however long it flies) with :class:`~ocp.errors.InfeasibleSpecError`. The simulated
    time is not checked: a run shorter than the time to dock is a valid run that ends
    undocked (exit status 1)."""
    c, a_max, _ = _figures(spec, model)
    _check_sync(spec, model, c, a_max)
    check_envelope(spec, model)


def check_envelope(spec: DockingSpec, model: DockingModel) -> None:
    """Refuse ``spec`` with :class:`~ocp.errors.InfeasibleSpecError` when the chaser's
    body-fixed thrust or torque, per body axis at the docked attitude, cannot hold the
    synchronised docked state (:mod:`ocp.problems.docking.envelope`); the message gives the
    demand, the largest tumble this chaser can dock about the actual and the worst body
    axis, and the fix. About a millisecond; nothing is built."""
    ts = spec.target_state
    env = docking_envelope(model, spec.actuators, ts.q_lvlh_wxyz, ts.omega_body_rad_s,
                           spec.chaser.mass_kg)  # fmt: skip
    if env.feasible:
        return
    rate = math.degrees(env.rate_rad_s)
    axis = ts.omega_body_rad_s / max(env.rate_rad_s, 1e-300)
    limits = (f"this chaser docks tumbles up to {math.degrees(env.max_rate_rad_s):.3g} deg/s "
              f"about this axis and {math.degrees(env.max_rate_worst_rad_s):.3g} deg/s about "
              f"any axis (worst body axis {_fmt(np.round(env.worst_axis, 3) + 0.0)})")  # fmt: skip
    if env.acceleration_ratio >= env.torque_ratio:
        need = env.acceleration_ratio * np.asarray(spec.actuators.thrust_max_N, dtype=float)
        raise InfeasibleSpecError(
            f"[target] tumble_rate_deg_s = {rate:.3g} deg/s about the body axis "
            f"{_fmt(np.round(axis, 3) + 0.0)} is beyond the docking envelope: holding the "
            f"synchronised docked state needs {env.acceleration_m_s2:.3g} m/s^2 "
            f"(|w x (w x c) + dw x c|), {env.acceleration_ratio:.3g} times what [actuators] "
            f"thrust_max_N = {_fmt(spec.actuators.thrust_max_N)} N gives per chaser axis "
            f"with [chaser] mass_kg = {spec.chaser.mass_kg:g} kg; {limits}; slow the tumble "
            f"or raise thrust_max_N to {_fmt(np.round(need, 2))} N",
            keys=("[target] tumble_rate_deg_s", "[actuators] thrust_max_N",
                  "[chaser] mass_kg"),
        )  # fmt: skip
    need = env.torque_ratio * np.asarray(spec.actuators.torque_max_Nm, dtype=float)
    raise InfeasibleSpecError(
        f"[target] tumble_rate_deg_s = {rate:.3g} deg/s about the body axis "
        f"{_fmt(np.round(axis, 3) + 0.0)} is beyond the docking envelope: rotating with the target "
        f"at the docked attitude needs {env.torque_Nm:.3g} N m (Euler's equations), "
        f"{env.torque_ratio:.3g} times what [actuators] torque_max_Nm = "
        f"{_fmt(spec.actuators.torque_max_Nm)} N m gives per chaser axis; {limits}; slow "
        f"the tumble or raise torque_max_Nm to {_fmt(np.round(need, 3))} N m",
        keys=("[target] tumble_rate_deg_s", "[actuators] torque_max_Nm",
              "[chaser] inertia_kgm2"),
    )


def _figures(spec: DockingSpec, model: DockingModel) -> tuple[Arr, float, float]:
    """The docked point ``c`` [m], the largest thrust acceleration [m/s^2] and the docked
    point's largest speed in LVLH ``(|Om_t| + n) |c|`` [m/s]."""
    c = docked_point(model)
    w = float(np.linalg.norm(spec.target_state.omega_body_rad_s)) + model.mean_motion
    return c, max_thrust_acceleration(spec), w * float(np.linalg.norm(c))


def _fmt(v: Arr) -> str:
    arr = np.asarray(v, dtype=float).reshape(-1)
    return f"{arr[0]:g}" if np.ptp(arr) == 0.0 else str([float(f"{x:g}") for x in arr])


def _per_axis(spec: DockingSpec, need_N: float) -> float:
    """The per-axis (or norm) setting whose largest force is ``need_N`` [N]."""
    return need_N if spec.actuators.thrust_limit is LimitKind.NORM else need_N / math.sqrt(3.0)


def _per_axis_torque(spec: DockingSpec, need: float) -> float:
    return need if spec.actuators.torque_limit is LimitKind.NORM else need / math.sqrt(3.0)
