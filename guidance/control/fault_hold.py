"""Fault-tolerant safe hold: retreat out of the keep-out sphere and hold, with a stuck or
failed thruster.

With the force of body axis ``i`` stuck at ``F`` (``F = 0``: failed off) the force the
chaser can produce is ``F e_i + f_j e_j + f_k e_k`` (``e`` the body axes in LVLH): its
component along ``e_i`` is always ``F``, so the chaser can never be at rest when
``F != 0`` and has no authority along ``e_i`` when ``F = 0``. The attitude is therefore
made to serve the translation (thrust-vector steering by attitude):

1. a PD law in LVLH (Clohessy-Wiltshire terms cancelled, as in
   :class:`guidance.control.pd.PDRegulator`) gives the wanted force ``d``; a bias ``b`` is
   added, ``v = d + b``;
2. the stuck axis is turned to the direction ``u`` nearest its present one with
   ``u . v = |F|`` (``u`` at the angle ``acos(|F| / |v|)`` from ``v``; perpendicular to
   ``v`` when ``F = 0``), so the healthy axes make up ``v - F e_i``, which is
   perpendicular to ``e_i``: the applied force is ``v`` once the attitude has followed;
3. the bias: while the chaser backs out (RETREAT) it points outward, ``b = |F| g`` (the
   stuck force helps the retreat); once out (HOLD) it turns at a rate ``W`` in a plane,
   ``b = 1.2 |F| (cos(phi) p + sin(phi) q)``, so the stuck force turns with it (a spin of
   the chaser about the axis ``n = p x q``) and averages out: the chaser circles the hold
   point with a radius ``1.2 |F| / (m W^2)`` (``W`` chosen for ``ripple_m``, ramped up
   within the torque limit).

In HOLD, while the chaser closes on the target so fast that it could not stop outside the
sphere with half the healthy axes' acceleration (``r - v_r^2 / a < R + exit_margin_m``,
``v_r`` the range rate), the PD is replaced by full braking against the velocity, the
stuck force steered along it (``b = |F| d / |d|``), until the chaser has stopped
(below 0.05 m/s).

The attitude law is a rate-limited slew (rate command ``min(k |theta|,
sqrt(alpha |theta|), w_max)`` towards the wanted direction plus the spin rate, then
``tau = J k_w (w_cmd - w) + w x J w``, clipped to the torque limits), so it neither
overshoots nor saturates into a tumble.

Where it goes: RETREAT while the chaser is inside the keep-out sphere (it can only be
there inside the approach corridor, on the port axis): the goal slides out along the
target's rotating port axis at ``retreat_speed_m_s`` (so the chaser stays in the corridor)
until the chaser is ``exit_margin_m`` outside the sphere; then HOLD at a point fixed in
LVLH on the chaser's direction from the target, ``keep_out_radius_m + clearance_m`` out
(or where it is, if farther). The law needs no solver, so a solver failure or deadline
miss cannot stop it.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.batched import quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import check_fields, check_nonnegative
from guidance.control.base import MEASUREMENT_SIZE, ControlDecision, ControlStatus
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState
from guidance.plant.thruster_health import ThrusterHealth

__all__ = ["FaultHold", "FaultHoldConfig", "HoldMode"]

#: Speed [m/s] below which a braking chaser counts as stopped (the PD takes over again).
_STOPPED_M_S = 0.05


class HoldMode(enum.Enum):
    """What :class:`FaultHold` is doing."""

    RETREAT = "retreat"
    """Backing out of the keep-out sphere along the rotating port axis."""
    HOLD = "hold"
    """Holding a point fixed in LVLH outside the keep-out sphere."""


@dataclass(frozen=True)
class FaultHoldConfig:
    """Settings of :class:`FaultHold`.

    Attributes:
        keep_out_radius_m: radius of the keep-out sphere about the target's CM [m].
        clearance_m: the hold point lies this far outside the sphere [m].
        exit_margin_m: the retreat ends this far outside the sphere [m].
        retreat_speed_m_s: speed of the retreat goal along the port axis [m/s].
        position_frequency_rad_s: natural frequency of the position PD [rad/s]
            (critically damped).
        attitude_gain_1_s: slew-rate gain ``k`` [1/s] (rate command ``k |theta|``).
        rate_gain_1_s: rate-loop gain ``k_w`` [1/s].
        max_slew_rate_rad_s: largest slew rate commanded [rad/s].
        ripple_m: radius of the circle the stuck force leaves in HOLD [m].
        max_spin_rate_rad_s: largest spin rate ``W`` [rad/s].
    """

    keep_out_radius_m: float
    clearance_m: float = 4.0
    exit_margin_m: float = 1.0
    retreat_speed_m_s: float = 0.1
    position_frequency_rad_s: float = 0.08
    attitude_gain_1_s: float = 0.3
    rate_gain_1_s: float = 0.6
    max_slew_rate_rad_s: float = 0.15
    ripple_m: float = 0.3
    max_spin_rate_rad_s: float = 0.3

    def __post_init__(self) -> None:
        check_fields(self, positive={
            "keep_out_radius_m": "m", "clearance_m": "m", "retreat_speed_m_s": "m/s",
            "position_frequency_rad_s": "rad/s", "attitude_gain_1_s": "1/s",
            "rate_gain_1_s": "1/s", "max_slew_rate_rad_s": "rad/s", "ripple_m": "m",
            "max_spin_rate_rad_s": "rad/s"}, nonnegative={"exit_margin_m": "m"})  # fmt: skip
        if self.exit_margin_m >= self.clearance_m:
            raise ModelParameterError(
                f"FaultHoldConfig.exit_margin_m = {self.exit_margin_m:g} m must be below "
                f"clearance_m = {self.clearance_m:g} m (the retreat ends before the hold point)"
            )


def _unit(v: Arr) -> Arr | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-12 else v / n


def _perpendicular(v: Arr) -> Arr:
    """A unit vector perpendicular to the unit vector ``v``."""
    a = np.eye(3)[int(np.argmin(np.abs(v)))]
    w = np.cross(v, a)
    return w / np.linalg.norm(w)


def steer_direction(c: Arr, v: Arr, force_N: float) -> Arr:
    """The unit direction ``u`` of the stuck force nearest ``c`` with ``u . v = |F|``
    (module docstring, step 2; ``u = v / |v|`` when ``|v| <= |F|``, ``u . v = 0`` when
    ``F = 0``). ``c``, ``v`` in one frame."""
    vh = _unit(v)
    if vh is None:
        return c
    cos_t = min(1.0, abs(force_N) / float(np.linalg.norm(v)))
    w = c - float(c @ vh) * vh
    wh = _unit(w)
    if wh is None:
        wh = _perpendicular(vh)
    return cos_t * vh + math.sqrt(max(0.0, 1.0 - cos_t * cos_t)) * wh


class FaultHold:
    """Retreat and hold with a stuck or failed thruster (module docstring); a
    :class:`~guidance.control.base.Controller` once :meth:`set_health` has given it the
    fault.

    Args:
        chaser: the controller's chaser mass properties.
        port_target: the target's docking port (the corridor's axis).
        config: :class:`FaultHoldConfig`.
        mean_motion_rad_s: the controller's mean motion of the target orbit [rad/s].
        sample_time: design period [s] or ``None``.
    """

    measurement_size = MEASUREMENT_SIZE

    def __init__(self, chaser: RigidBodyParams, port_target: DockingPort,
                 config: FaultHoldConfig, mean_motion_rad_s: float = 0.0,
                 sample_time: float | None = None) -> None:  # fmt: skip
        if not isinstance(chaser, RigidBodyParams):
            raise ModelParameterError(
                f"FaultHold.chaser must be RigidBodyParams, got {type(chaser).__name__}")
        if not isinstance(config, FaultHoldConfig):
            raise ModelParameterError(
                f"FaultHold.config must be a FaultHoldConfig, got {type(config).__name__}")
        self.chaser = chaser
        self.port = port_target
        self.config = config
        self.n = check_nonnegative(mean_motion_rad_s, "mean_motion_rad_s", "rad/s")
        self.sample_time = sample_time
        self.J = np.asarray(chaser.inertia_kgm2, dtype=float)
        self.health: ThrusterHealth | None = None
        self.mode = HoldMode.HOLD
        self._t0 = 0.0
        self._s0 = 0.0
        self._hold_point: Arr | None = None
        self._spin: tuple[Arr, Arr, float, float] | None = None  # p, q, W, t0
        self._phi = 0.0
        self._t_last: float | None = None
        self._brake = False

    # ------------------------------------------------------------------ set-up
    def set_health(self, health: ThrusterHealth) -> None:
        """The thruster health to fly with (its bounds clip every command)."""
        self.health = health

    @property
    def hold_radius_m(self) -> float:
        """Distance of the hold point from the target's CM [m] (at least)."""
        return self.config.keep_out_radius_m + self.config.clearance_m

    def _stuck(self) -> tuple[int, float] | None:
        h = self.health
        return None if h is None or not h.stuck else (h.stuck[0].axis, h.stuck[0].force_N)

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Choose RETREAT or HOLD from the chaser's range (module docstring)."""
        m = measurement
        rho = np.asarray(m.rho, dtype=float)
        r = float(np.linalg.norm(rho))
        cfg = self.config
        self._t0, self._t_last, self._spin, self._phi = float(t0), None, None, 0.0
        self._brake = False
        if r < cfg.keep_out_radius_m + cfg.exit_margin_m:
            R_t = quat_to_rot(np.asarray(m.q_target_to_lvlh, dtype=float))
            rel = R_t.T @ rho - np.asarray(self.port.position_m)
            self._s0 = max(float(rel @ np.asarray(self.port.axis)), 0.0)
            self.mode = HoldMode.RETREAT
            self._hold_point = None
        else:
            self._enter_hold(rho)

    def _enter_hold(self, rho: Arr) -> Arr:
        self.mode = HoldMode.HOLD
        r = float(np.linalg.norm(rho))
        rh = _unit(rho)
        point = rho.copy() if rh is None or r >= self.hold_radius_m else rh * self.hold_radius_m
        self._hold_point = point
        return point

    # ------------------------------------------------------------------ the law
    def _goal(self, t: float, m: RelativeState) -> tuple[Arr, Arr, Arr, Arr]:
        """``(rho_r, rho_r', rho_r'', g)``: goal position, velocity, acceleration (LVLH)
        and the outward direction of the bias."""
        w_lvlh = np.array([0.0, 0.0, self.n])
        if self.mode is HoldMode.HOLD and self._hold_point is not None:
            z = np.zeros(3)
            g = _unit(self._hold_point)
            return self._hold_point, z, z.copy(), g if g is not None else np.array([1.0, 0, 0])
        R_t = quat_to_rot(np.asarray(m.q_target_to_lvlh, dtype=float))
        w = R_t @ np.asarray(m.Om_target, dtype=float) - w_lvlh
        a_l = R_t @ np.asarray(self.port.axis, dtype=float)
        s = self._s0 + self.config.retreat_speed_m_s * max(t - self._t0, 0.0)
        rho_r = R_t @ np.asarray(self.port.position_m, dtype=float) + s * a_l
        v_s = self.config.retreat_speed_m_s * a_l
        rho_r_dot = np.cross(w, rho_r) + v_s
        rho_r_ddot = np.cross(w, np.cross(w, rho_r)) + 2.0 * np.cross(w, v_s)
        return rho_r, rho_r_dot, rho_r_ddot, a_l

    def _braking(self) -> float:
        """The smallest healthy-axis acceleration [m/s^2] (the braking the two healthy
        axes give in any direction perpendicular to the stuck one; 0.01 m/s^2 without a
        declared limit)."""
        h = self.health
        if h is None:
            return 0.01
        stuck = {s.axis for s in h.stuck}
        lim = [min(-float(h.force_lower_N[k]), float(h.force_upper_N[k])) for k in range(3)
               if k not in stuck]  # fmt: skip
        a = min(lim) / self.chaser.mass_kg if lim else 0.0
        return a if math.isfinite(a) and a > 0.0 else 0.01

    def _must_brake(self, rho: Arr, rho_dot: Arr) -> bool:
        """True while the chaser closes on the target so fast that, braking radially at
        half :meth:`_braking`, it would come within ``exit_margin_m`` of the sphere."""
        r = float(np.linalg.norm(rho))
        v_r = float(rho @ rho_dot) / r if r > 0.0 else 0.0
        if v_r >= 0.0:
            return False
        reach = r - v_r * v_r / self._braking()  # v^2 / (2 a) at a = braking / 2
        return reach < self.config.keep_out_radius_m + self.config.exit_margin_m

    def _spin_bias(self, t: float, c: Arr, R: Arr, i: int, force_N: float) -> tuple[Arr, Arr]:
        """``(b, w_spin)`` of HOLD (module docstring, step 3), LVLH: stuck axis ``i`` at
        ``force_N``, its present direction ``c``, the attitude ``R`` (body -> LVLH)."""
        if force_N == 0.0:
            return np.zeros(3), np.zeros(3)
        if self._spin is None:
            others = [k for k in range(3) if k != i]
            s = max(others, key=lambda k: self.J[k, k])
            n_s = R[:, s]
            p = c
            q = np.cross(n_s, p)
            W = min(self.config.max_spin_rate_rad_s, math.sqrt(
                1.2 * abs(force_N) / (self.chaser.mass_kg * self.config.ripple_m)))
            self._spin = (p, q, W, float(t))
            self._phi = 0.0
        p, q, W, t0 = self._spin
        h = self.health
        tau_max = float(np.min(h.torque_upper_Nm)) if h is not None else math.inf
        J_max = float(np.max(np.diag(self.J)))
        ramp = 2.0 * J_max * W / tau_max if math.isfinite(tau_max) and tau_max > 0 else 0.0
        rate = W * min(1.0, (t - t0) / ramp) if ramp > 0 else W
        if self._t_last is not None:
            self._phi += rate * max(t - self._t_last, 0.0)
        b = 1.2 * abs(force_N) * (math.cos(self._phi) * p + math.sin(self._phi) * q)
        return b, rate * np.cross(p, q)

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """The command for ``[t, t + h)`` (module docstring)."""
        m = measurement
        cfg = self.config
        rho = np.asarray(m.rho, dtype=float)
        rho_dot = np.asarray(m.rho_dot, dtype=float)
        events: list[str] = []
        if self.mode is HoldMode.RETREAT and float(np.linalg.norm(rho)) >= (
                cfg.keep_out_radius_m + cfg.exit_margin_m):
            point = self._enter_hold(rho)
            events.append(f"fault hold: out of the keep-out sphere at range "
                          f"{np.linalg.norm(rho):.2f} m; holding at "
                          f"{np.round(point, 2).tolist()} m (LVLH)")  # fmt: skip
        n = self.n
        rho_r, rho_r_dot, rho_r_ddot, g = self._goal(t, m)
        wn = cfg.position_frequency_rad_s
        e, e_dot = rho - rho_r, rho_dot - rho_r_dot
        cw = np.array([3.0 * n * n * rho[0] + 2.0 * n * rho_dot[1], -2.0 * n * rho_dot[0],
                       -n * n * rho[2]])
        mass = self.chaser.mass_kg
        d = mass * (rho_r_ddot - wn * wn * e - 2.0 * wn * e_dot - cw)
        R = quat_to_rot(np.asarray(m.q_chaser_to_lvlh, dtype=float))
        stuck = self._stuck()
        w_ff = np.zeros(3)
        speed = float(np.linalg.norm(rho_dot))
        self._brake = self.mode is HoldMode.HOLD and speed > _STOPPED_M_S and (
            self._brake or self._must_brake(rho, rho_dot))
        brake = self._brake
        if brake:  # full braking against the velocity (module docstring)
            d = -mass * self._braking() * rho_dot / speed
        if stuck is None:
            v = d
            c = u = None
        else:
            i, F = stuck
            c = R[:, i] * (1.0 if F >= 0.0 else -1.0)
            if self.mode is HoldMode.RETREAT:
                b = abs(F) * g
            elif brake:
                b = abs(F) * d / float(np.linalg.norm(d))
            else:
                b, w_ff = self._spin_bias(t, c, R, i, F)
            v = d + b
            u = steer_direction(c, v, F)
        self._t_last = float(t)
        f_body = R.T @ v
        tau = self._torque(m, R, c, u, w_ff)
        u_cmd = np.concatenate([f_body, tau])
        if self.health is not None:
            u_cmd = self.health.clip(u_cmd)
        stats = {"fault_hold_mode": float(list(HoldMode).index(self.mode)),
                 "position_error_m": float(np.linalg.norm(e)),
                 "fault_hold_braking": float(brake)}  # fmt: skip
        return ControlDecision(u_cmd, ControlStatus.FALLBACK_SAFE, stats, events)

    def _torque(self, m: RelativeState, R: Arr, c: Arr | None, u: Arr | None,
                w_ff: Arr) -> Arr:  # fmt: skip
        """Rate-limited slew of the stuck axis from ``c`` to ``u`` plus the spin ``w_ff``
        (LVLH), as a body torque [N m]."""
        cfg = self.config
        J = self.J
        Om = np.asarray(m.Om_chaser, dtype=float)
        w_cmd_l = w_ff + np.array([0.0, 0.0, self.n])
        if c is not None and u is not None:
            k = np.cross(c, u)
            s = float(np.linalg.norm(k))
            ang = math.atan2(s, float(c @ u))
            axis = k / s if s > 1e-12 else (_perpendicular(c) if ang > 1.0 else np.zeros(3))
            h = self.health
            tau_max = float(np.min(h.torque_upper_Nm)) if h is not None else math.inf
            alpha = tau_max / float(np.max(np.diag(J))) if math.isfinite(tau_max) else 1.0
            rate = min(cfg.attitude_gain_1_s * ang, math.sqrt(alpha * ang),
                       cfg.max_slew_rate_rad_s)  # fmt: skip
            w_cmd_l = w_cmd_l + rate * axis
        w_cmd = R.T @ w_cmd_l
        return J @ (cfg.rate_gain_1_s * (w_cmd - Om)) + np.cross(Om, J @ Om)

    def describe(self) -> str:
        """The hold in words (for the event log)."""
        if self.mode is HoldMode.RETREAT:
            return (f"retreat along the target port axis at {self.config.retreat_speed_m_s:g} "
                    f"m/s out of the {self.config.keep_out_radius_m:g} m keep-out sphere, then "
                    f"hold {self.hold_radius_m:g} m out")  # fmt: skip
        hp: Any = self._hold_point
        return f"hold at {np.round(hp, 2).tolist()} m (LVLH, range {np.linalg.norm(hp):.2f} m)"
