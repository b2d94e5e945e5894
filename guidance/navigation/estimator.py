"""The navigation layer in the closed loop: sensors -> (fault hook) -> MEKF -> estimate.

:class:`NavigationEstimator` is what the truth-plant adapter of :mod:`guidance.sim.loop`
calls at every loop sample ``k`` (time ``t_k``) when navigation is on:

1. :meth:`measure`: the sensors of :mod:`guidance.navigation.sensors` on the TRUE relative
   state (a :class:`~guidance.plant.state.RelativeState` view, which the loop's
   ``measurement_hook`` may then alter: faults act before the estimator);
2. :meth:`estimate`: the MEKF (:mod:`guidance.navigation.ekf`) predicts from ``t_{k-1}`` to
   ``t_k`` with the gyro sample of ``t_{k-1}`` and the command applied over the step
   (:meth:`record_command`), updates with the star tracker, and with the relative sensor's
   sample when it arrives; a sample taken at ``t_j`` that arrives ``L`` samples later
   (latency) is processed at its own time: the filter goes back to its stored estimate at
   ``t_j``, updates, and re-predicts to ``t_k`` with the stored inputs and star-tracker
   samples. Missing samples (NaN fields: off-rate, dropout, a fault) mean predict only.
   Returns the estimate as a :class:`RelativeState` (``Om_chaser`` = gyro - estimated
   bias), what the controller is fed;
3. logs one row per sample against the truth (errors, 1-sigma, NEES, NIS; :data:`COLUMNS`),
   written by :meth:`write_csv` (atomically) and summarised by :meth:`summary`.

With ``mode = "mhe"`` an :class:`~guidance.navigation.mhe_loop.InertiaTracker` also takes
one target attitude per relative-sensor period (the accepted measurements) and, when its
inertia ratios are observable, the EKF predicts the tumble with them
(:meth:`MultiplicativeEkf.set_target_inertia_scale`) and so does the NMPC
(:meth:`target_inertia_kgm2`); :meth:`summary` carries its observability report.
:meth:`uncertainty` gives the 1-sigma the covariance-driven hold
(:mod:`guidance.control.nav_hold`) watches.

NEES ``e^T P^-1 e`` with ``e = x_true ⊟ x_hat`` (18 dof) and NIS (6 dof for a pose, 3 for
range and bearing) are the consistency statistics of Bar-Shalom, Li & Kirubarajan (2001),
§5.4.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.batched import quat_conj, quat_log, quat_mul, quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.gravity import EARTH
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from guidance.io.atomic import atomic_open
from guidance.navigation.config import NavigationConfig, NavigationMode, PoseKind
from guidance.navigation.ekf import MultiplicativeEkf, UpdateOutcome, chi2_gate
from guidance.navigation.mhe_loop import InertiaTracker, principal_ratios
from guidance.navigation.models import DX, ERROR_SIZE, STATE_SIZE, NavigationModel, X, boxminus
from guidance.navigation.sensors import NavigationSensors, bearing_point, range_bearing
from guidance.plant.state import RelativeState

__all__ = ["COLUMNS", "ERROR_NAMES", "POSE_STATUS", "NavigationEstimator"]

#: Error-state component names (:data:`guidance.navigation.models.DX` order).
ERROR_NAMES = tuple(f"{b}_{c}" for b in ("rho", "v", "th_t", "Om_t", "th_c", "b_g")
                    for c in "xyz")
#: ``pose_status`` codes of a logged row.
POSE_STATUS = {"none": 0, "accepted": 1, "rejected": 2, "dropout": 3}
#: Columns of ``navigation.csv`` (SI: m, m/s, rad, rad/s).
COLUMNS = (("k", "t_s", "nees", "nis", "nis_dof", "pose_status")
           + tuple(f"err_{n}" for n in ERROR_NAMES) + tuple(f"sigma_{n}" for n in ERROR_NAMES))


def _finite(a: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(a, dtype=float))))


class NavigationEstimator:
    """Sensors and MEKF of one closed-loop run (module docstring).

    Args:
        config: the navigation settings.
        model: the filter's models (nominal mass properties, mean motion).
        sample_time_s: the loop's sample time [s].
        seed: the sensors' noise seed.
    """

    def __init__(self, config: NavigationConfig, model: NavigationModel,
                 sample_time_s: float, seed: int | None) -> None:
        self.config = config
        self.dt = float(sample_time_s)
        self.sensors = NavigationSensors(config, self.dt, seed)
        self.latency = config.pose.latency_samples(self.dt)
        self.ekf = MultiplicativeEkf(model, config.estimator, config.gyro)
        self.k_last: int | None = None
        self._history: dict[int, tuple[Arr, Arr]] = {}
        self._star: dict[int, Arr | None] = {}
        self._inputs: dict[int, Arr] = {}
        self._pending: list[tuple[int, Arr, Arr | None]] = []
        self._gyro = np.zeros(3)
        self._bias_true = np.zeros(3)
        self.rows: list[Arr] = []
        self.updates = {"accepted": 0, "rejected": 0, "dropouts": 0, "reinitialized": 0}
        self._rejects = 0
        self._last_reject: tuple[float, Arr, Arr | None] | None = None
        self.tracker: InertiaTracker | None = None
        self.truth_ratios: tuple[float, float] | None = None
        if config.mode is NavigationMode.MHE:
            J = np.asarray(model.target.inertia_kgm2, dtype=float)
            self._nominal_j = np.diag(J).copy()
            self.tracker = InertiaTracker(
                config.mhe, self.sensors.period * self.dt, config.pose.attitude_sigma_rad,
                model.mean_motion_rad_s, principal_ratios(J))

    @classmethod
    def for_plant(cls, config: NavigationConfig, plant: Any, sample_time_s: float,
                  seed: int | None) -> NavigationEstimator:
        """An estimator for a :class:`~guidance.plant.TruthPlant`: the NOMINAL (controller)
        mass properties, the mean motion of the target's current orbit radius."""
        params = plant.controller_params()
        r = float(np.linalg.norm(plant.state.target.b))
        mu = getattr(plant.config.central_body, "mu", EARTH.mu)
        n = math.sqrt(mu / r**3)
        chaser = RigidBodyParams(params.chaser.mass_kg, params.chaser.inertia_kgm2)
        target = RigidBodyParams(params.target.mass_kg, params.target.inertia_kgm2)
        model = NavigationModel(n, chaser, target, config.estimator.n_substeps)
        est = cls(config, model, sample_time_s, seed)
        if est.tracker is not None:  # logged against, never used by the estimator
            est.truth_ratios = principal_ratios(plant.config.target.inertia_kgm2)
        return est

    # ------------------------------------------------------------------ loop API
    def measure(self, k: int, truth: RelativeState) -> RelativeState:
        """The sensors' outputs at sample ``k`` (before any fault hook)."""
        self._bias_true = self.sensors.bias.copy()
        return self.sensors.measure(k, truth)

    def record_command(self, u: Arr) -> None:
        """The command ``[phi_c, tau_c]`` (chaser axes, N and N m, after the flight
        software's limits) applied from the last estimated sample to the next."""
        if self.k_last is None:
            return
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.size != 6:
            raise ModelParameterError(f"record_command: u must have 6 entries, got {u.size}")
        self._inputs[self.k_last] = np.concatenate([self._gyro, np.where(np.isfinite(u), u,
                                                                         0.0)])

    def estimate(self, k: int, raw: RelativeState, truth: RelativeState) -> RelativeState:
        """Process the (possibly faulted) sensor view ``raw`` of sample ``k``; the estimate
        at ``t_k`` (``truth`` is only logged against)."""
        q_raw = np.asarray(raw.q_chaser_to_lvlh, dtype=float)
        q_st = q_raw / np.linalg.norm(q_raw) if _finite(q_raw) else None
        if _finite(raw.Om_chaser):
            self._gyro = np.asarray(raw.Om_chaser, dtype=float).copy()
        pose = self._decode(raw, q_st)
        status = "none"
        if pose is None and k % self.sensors.period == 0:
            status = "dropout"
            self.updates["dropouts"] += 1
        if self.k_last is None:
            if pose is None or q_st is None:
                return raw  # nothing to start from yet: the loop's guard sees the NaN
            self._initialize(pose, q_st)
            pose = None  # the first sample is the prior, not also an update
        else:
            for i in range(self.k_last + 1, k + 1):
                u = self._inputs.get(i - 1, np.concatenate([self._gyro, np.zeros(6)]))
                self._inputs[i - 1] = u
                self.ekf.predict(u, self.dt)
                if i < k:
                    self._star[i] = None
                    self._history[i] = (self.ekf.x.copy(), self.ekf.P.copy())
            self._star[k] = q_st
            if q_st is not None:
                self.ekf.update_star(q_st, self.config.star_tracker.sigma_rad)
        self._history[k] = (self.ekf.x.copy(), self.ekf.P.copy())
        self.k_last = k
        outcome: UpdateOutcome | None = None
        if pose is not None:
            self._pending.append((k, pose[0], pose[1]))
        due = [p for p in self._pending if p[0] <= k - self.latency]
        self._pending = [p for p in self._pending if p[0] > k - self.latency]
        for j, r_c, q_tc in due:
            outcome = self._reprocess(j, k, r_c, q_tc)
            status = "accepted" if outcome.accepted else "rejected"
            self.updates[status] += 1
            self._rejects = 0 if outcome.accepted else self._rejects + 1
            n_re = self.config.estimator.reinitialize_after
            previous, self._last_reject = self._last_reject, (
                None if outcome.accepted else self._in_lvlh(j, r_c, q_tc))
            if (n_re and self._rejects >= n_re and self._star.get(j) is not None
                    and self._agrees(previous, self._last_reject)):
                self._reinitialize(j, k, (r_c, q_tc))
                status = "accepted"
            if self.tracker is not None and outcome.accepted and q_tc is not None:
                q_st_j = self._star.get(j)
                if q_st_j is not None:
                    self.tracker.record(j // self.sensors.period, float(raw.t) - (k - j) * self.dt,
                                        quat_mul(q_st_j, q_tc), measured=True)
        if self.tracker is not None:
            self._track(k, float(raw.t))
        for old in [i for i in self._history if i < k - self.latency - 1]:
            self._history.pop(old)
            self._star.pop(old, None)
            self._inputs.pop(old, None)
        self._log(k, truth, outcome, status)
        return self.current(float(raw.t))

    def _in_lvlh(self, j: int, r_c: Arr,
                 q_tc: Arr | None) -> tuple[float, Arr, Arr | None] | None:
        """``(t_j, rho, q_t)`` of a relative-sensor sample of ``t_j`` in LVLH (with the
        star tracker's attitude then), ``None`` without it."""
        q_st = self._star.get(j)
        if q_st is None:
            return None
        p = r_c if self.config.pose.kind is PoseKind.POSE else _point(r_c)
        q_t = quat_mul(q_st, q_tc) if q_tc is not None else None
        return j * self.dt, -quat_to_rot(q_st) @ p, q_t

    def _agrees(self, a: tuple[float, Arr, Arr | None] | None,
                b: tuple[float, Arr, Arr | None] | None) -> bool:
        """Whether two consecutive gated-out samples agree with each other: the change of
        the relative position less the estimated velocity times their interval, and the
        target's rotation between them less its estimated rate, within the gate (6 dof:
        twice the sensor's noise plus the interval times the velocity and rate
        covariances). Samples that agree are a track the estimate has lost (restart from
        them); a burst of outliers, which scatter, is not."""
        if a is None or b is None:
            return False
        dt = b[0] - a[0]
        P, x, p = self.ekf.P, self.ekf.x, self.config.pose
        sig = self.sensors.pose_sigma_m(float(np.linalg.norm(b[1])))
        if p.kind is PoseKind.RANGE_BEARING:
            sig = max(sig, p.bearing_sigma_rad * float(np.linalg.norm(b[1])))
        d = b[1] - a[1] - x[X["v"]] * dt
        nis = float(d @ np.linalg.solve(2.0 * sig**2 * np.eye(3) + dt**2 * P[DX["v"], DX["v"]],
                                        d))  # fmt: skip
        if a[2] is not None and b[2] is not None:
            q_a, q_b = a[2], b[2]
            w_L = np.array([0.0, 0.0, self.ekf.model.mean_motion_rad_s])
            w = x[X["Om_t"]] - quat_to_rot(q_a).T @ w_L  # the target's rate w.r.t. LVLH
            e = quat_log(quat_mul(quat_conj(q_a), q_b)) - w * dt
            S = 2.0 * p.attitude_sigma_rad**2 * np.eye(3) + dt**2 * P[DX["Om_t"], DX["Om_t"]]
            nis += float(e @ np.linalg.solve(S, e))
        return nis <= chi2_gate(self.config.estimator.gate_probability, 6)

    def _reinitialize(self, j: int, k: int, pose: tuple[Arr, Arr | None]) -> None:
        """Restart the filter from the relative-sensor sample of ``t_j`` (and the star
        tracker's then), as at the first sample, and re-predict to ``t_k``: after
        ``reinitialize_after`` consecutive samples gated out, the last two agreeing with
        each other (:meth:`_agrees`), the estimate, not the sensor, is taken to be
        wrong."""
        q_st = self._star[j]
        if q_st is None:  # pragma: no cover - checked by the caller
            return
        self._initialize(pose, q_st)
        self._replay(j, k)
        self._rejects = 0
        self.updates["reinitialized"] += 1

    def _track(self, k: int, t: float) -> None:
        """The MHE's filler of this sample's slot and, when due, its solve (ending at the
        newest slot whose sample has arrived); an observable estimate rescales the EKF's
        target inertia."""
        tracker, period = self.tracker, self.sensors.period
        if tracker is None:  # pragma: no cover - called in mhe mode only
            return
        j = k - self.latency
        if j < 0 or j % period:
            return
        x_j = self._history.get(j, (self.ekf.x, None))[0]
        slot = j // period
        tracker.record(slot, t - self.latency * self.dt, x_j[X["q_t"]], measured=False)
        est = tracker.maybe_solve(slot, t)
        if est is not None:
            J3 = self._nominal_j[2]
            J = np.array([est.ratios[0] * J3, est.ratios[1] * J3, J3])
            self.ekf.set_target_inertia_scale(J / self._nominal_j)

    def target_inertia_kgm2(self) -> Arr:
        """The target inertia the filter predicts the tumble with [kg m^2] (3x3, target
        body axes): the nominal one, its principal moments scaled by the EKF's
        :attr:`~guidance.navigation.ekf.MultiplicativeEkf.target_inertia_scale` (``D J_0
        D``, ``D = diag(sqrt(s))``: in ``mode = "mhe"`` the MHE's ratios once they are
        observable). What the NMPC's tumble prediction is set to
        (:attr:`guidance.control.nmpc.NmpcDockingController.target_inertia`)."""
        d = np.sqrt(self.ekf.target_inertia_scale)
        J0 = np.asarray(self.ekf.model.target.inertia_kgm2, dtype=float)
        return d[:, None] * J0 * d[None, :]

    def uncertainty(self) -> tuple[float, float]:
        """``(sqrt(trace P_rho) [m], sqrt(trace P_th_t) [rad])``: the 1-sigma of the
        estimated relative position and target attitude now."""
        P = self.ekf.P
        return (float(math.sqrt(np.trace(P[DX["rho"], DX["rho"]]))),
                float(math.sqrt(np.trace(P[DX["th_t"], DX["th_t"]]))))

    def current(self, t: float) -> RelativeState:
        """The estimate as a :class:`RelativeState` at time ``t`` [s]."""
        x = self.ekf.x
        return RelativeState(t, x[X["rho"]].copy(), x[X["v"]].copy(), x[X["q_c"]].copy(),
                             x[X["q_t"]].copy(), self._gyro - x[X["b_g"]],
                             x[X["Om_t"]].copy())

    # ------------------------------------------------------------------ internals
    def _decode(self, raw: RelativeState, q_st: Arr | None) -> tuple[Arr, Arr | None] | None:
        """``(r_c or z_rb, q_tc)`` of the relative sensor, ``None`` if it gave nothing."""
        if q_st is None or not _finite(raw.rho):
            return None
        r_c = -quat_to_rot(q_st).T @ np.asarray(raw.rho, dtype=float)
        if self.config.pose.kind is PoseKind.RANGE_BEARING:
            return range_bearing(r_c), None
        if not _finite(raw.q_target_to_lvlh):
            return None
        q_t = np.asarray(raw.q_target_to_lvlh, dtype=float)
        return r_c, quat_mul(quat_conj(q_st), q_t / np.linalg.norm(q_t))

    def _initialize(self, pose: tuple[Arr, Arr | None], q_st: Arr) -> None:
        x0 = np.zeros(STATE_SIZE)
        r_c = pose[0] if self.config.pose.kind is PoseKind.POSE else _point(pose[0])
        x0[X["rho"]] = -quat_to_rot(q_st) @ r_c
        x0[X["q_c"]] = q_st
        q_tc = pose[1]
        x0[X["q_t"]] = quat_mul(q_st, q_tc) if q_tc is not None else [1.0, 0.0, 0.0, 0.0]
        P0 = self.ekf.initial_covariance()
        p = self.config.pose
        sig_p = self.sensors.pose_sigma_m(float(np.linalg.norm(r_c)))
        if p.kind is PoseKind.RANGE_BEARING:
            sig_p = max(sig_p, p.bearing_sigma_rad * float(np.linalg.norm(r_c)))
        P0[DX["rho"], DX["rho"]] = np.eye(3) * max(sig_p, 1e-6) ** 2 * 4.0
        P0[DX["th_c"], DX["th_c"]] = np.eye(3) * self.config.star_tracker.sigma_rad**2 * 4.0
        if q_tc is not None:
            P0[DX["th_t"], DX["th_t"]] = np.eye(3) * p.attitude_sigma_rad**2 * 4.0
        else:  # range and bearing: the target's attitude is unknown and stays unobserved
            P0[DX["th_t"], DX["th_t"]] = np.eye(3) * (math.pi / 2.0) ** 2
        self.ekf.initialize(x0, P0)

    def _replay(self, j: int, k: int) -> None:
        """Store the filter at sample ``j``, then predict it to sample ``k`` through the
        star-tracker samples of ``j + 1 .. k``, storing each."""
        self._history[j] = (self.ekf.x.copy(), self.ekf.P.copy())
        for i in range(j + 1, k + 1):
            self.ekf.predict(self._inputs[i - 1], self.dt)
            q = self._star.get(i)
            if q is not None:
                self.ekf.update_star(q, self.config.star_tracker.sigma_rad)
            self._history[i] = (self.ekf.x.copy(), self.ekf.P.copy())

    def _update_pose(self, r_c: Arr, q_tc: Arr | None) -> UpdateOutcome:
        p = self.config.pose
        if p.kind is PoseKind.RANGE_BEARING:
            return self.ekf.update_range_bearing(r_c, self.sensors.pose_sigma_m(r_c[0]),
                                                 p.bearing_sigma_rad)
        sigma = self.sensors.pose_sigma_m(float(np.linalg.norm(r_c)))
        if q_tc is None:  # pragma: no cover - _decode gives an attitude in pose mode
            raise ModelParameterError("a pose update needs the target attitude")
        return self.ekf.update_pose(r_c, q_tc, sigma, p.attitude_sigma_rad)

    def _reprocess(self, j: int, k: int, r_c: Arr, q_tc: Arr | None) -> UpdateOutcome:
        """Update at ``t_j`` with a sample taken then, re-predict to ``t_k``."""
        if j == k:
            out = self._update_pose(r_c, q_tc)
            self._history[k] = (self.ekf.x.copy(), self.ekf.P.copy())
            return out
        x, P = self._history[j]
        self.ekf.x, self.ekf.P = x.copy(), P.copy()
        out = self._update_pose(r_c, q_tc)
        self._replay(j, k)
        return out

    def truth_state(self, truth: RelativeState) -> Arr:
        """The TRUE nominal state (20) at the current sample (the gyro bias in effect)."""
        x = np.empty(STATE_SIZE)
        x[X["rho"]] = truth.rho
        x[X["v"]] = truth.rho_dot
        x[X["q_t"]] = truth.q_target_to_lvlh
        x[X["Om_t"]] = truth.Om_target
        x[X["q_c"]] = truth.q_chaser_to_lvlh
        x[X["b_g"]] = self._bias_true
        return x

    def _log(self, k: int, truth: RelativeState, out: UpdateOutcome | None,
             status: str) -> None:
        e = boxminus(self.truth_state(truth), self.ekf.x)
        try:
            nees = float(e @ np.linalg.solve(self.ekf.P, e))
        except np.linalg.LinAlgError:  # pragma: no cover - P stays positive definite
            nees = math.nan
        row = np.concatenate([
            [k, float(truth.t), nees, out.nis if out else math.nan,
             out.dof if out else math.nan, POSE_STATUS[status]], e, self.ekf.sigma])
        self.rows.append(row)

    # ------------------------------------------------------------------ outputs
    def table(self) -> Arr:
        """The logged rows (``(n, len(COLUMNS))``)."""
        return np.array(self.rows) if self.rows else np.zeros((0, len(COLUMNS)))

    def write_csv(self, path: Path) -> Path:
        """``navigation.csv`` (header :data:`COLUMNS`), written atomically."""
        with atomic_open(Path(path), "w") as fh:
            fh.write(",".join(COLUMNS) + "\n")
            for row in self.rows:
                fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
        return Path(path)

    def summary(self) -> dict[str, Any]:
        """Consistency and accuracy figures of the run: mean NEES (18 dof), mean NIS of the
        accepted relative-sensor updates (the gated-out ones are counted, not averaged),
        update counts, final estimation errors (SI)."""
        tab = self.table()
        if tab.size == 0:
            return {"samples": 0}
        nis = tab[:, 3][tab[:, 5] == POSE_STATUS["accepted"]]
        last = tab[-1]
        c = {name: i for i, name in enumerate(COLUMNS)}

        def norm(block: str) -> float:
            return float(np.linalg.norm([last[c[f"err_{block}_{a}"]] for a in "xyz"]))

        return {
            "samples": int(tab.shape[0]),
            "nees_mean": float(np.nanmean(tab[:, 2])),
            "nees_dof": ERROR_SIZE,
            "nis_mean": float(np.mean(nis)) if nis.size else math.nan,
            "nis_dof": int(tab[np.isfinite(tab[:, 4]), 4][0]) if nis.size else None,
            "nees_mean_position": _block_nees(tab, "rho"),
            "nees_mean_target_attitude": _block_nees(tab, "th_t"),
            "nees_mean_target_rate": _block_nees(tab, "Om_t"),
            "updates_accepted": self.updates["accepted"],
            "updates_rejected": self.updates["rejected"],
            "dropouts": self.updates["dropouts"],
            "reinitializations": self.updates["reinitialized"],
            "sensor_outliers_injected": self.sensors.counts["outliers"],
            "final_position_error_m": norm("rho"),
            "final_velocity_error_m_s": norm("v"),
            "final_target_attitude_error_deg": math.degrees(norm("th_t")),
            "final_target_rate_error_deg_s": math.degrees(norm("Om_t")),
            "final_chaser_attitude_error_deg": math.degrees(norm("th_c")),
            "pose_outage_samples": self.sensors.counts["outage"],
            "pose_outlier_burst_samples": self.sensors.counts["burst"],
            "mode": self.config.mode.value,
            **({"mhe": self.tracker.summary(self.truth_ratios)}
               if self.tracker is not None else {}),
        }


def _block_nees(tab: Arr, block: str) -> float:
    """Mean over the run of ``sum (e_i / sigma_i)^2`` of a 3-vector block (3 dof; the
    block's cross-correlations ignored: a diagnostic of which part is inconsistent)."""
    i = COLUMNS.index(f"err_{block}_x")
    j = COLUMNS.index(f"sigma_{block}_x")
    z = (tab[:, i:i + 3] / tab[:, j:j + 3]) ** 2
    return float(np.nanmean(np.sum(z, axis=1)))


def _point(z: Arr) -> Arr:
    return bearing_point(z)
