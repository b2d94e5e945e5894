"""The inertia-ratio MHE in the closed loop (``[navigation] mode = "mhe"``).

:class:`InertiaTracker` collects one target attitude per relative-sensor period (slot
``s`` at ``t_s = s T``, ``T`` the sensor's period): the measured one, ``q_st ⊗ q_tc``
(star tracker and pose), when the EKF accepted that sample, else the EKF's estimate at
that time as a weight-0 filler (a dropout, an outage, a gated-out outlier). The samples
are re-expressed in the frame of LVLH at ``t = 0`` (inertial up to a constant rotation
for a circular orbit: ``q_I0 = q_z(n t) ⊗ q_L``), in which the target's motion is
torque-free (the gravity-gradient moment neglected, as in the EKF).

Every ``every`` slots, once ``window + 1`` are there, it solves the window ending at the
latest slot with the one :class:`~guidance.navigation.mhe.InertiaMhe` NLP built at
construction: warm-started from the previous solution shifted to the new window's start
and its multipliers; the arrival cost on the log ratios is the estimate of the window that
ended where this one starts (the information of the samples before the window, none of
them counted twice), or the nominal ratios with ``prior_sigma_log`` before there is one.
An observable estimate (the log-ratio 1-sigma of the window's information plus its arrival
cost below ``observable_sigma``; the first prior alone, ``prior_sigma_log``, is wider) is
what the estimator hands to the EKF's target model; an unobservable one (a spin about a
principal axis: thesis eq. 6 has no Euler term for any inertia, the windows add no
information and the sigma stays the prior's) is reported, not used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dynamics.batched import quat_mul
from dynamics.errors import ArpoError, ModelParameterError
from dynamics.hints import Arr
from guidance.navigation.config import MheSettings
from guidance.navigation.mhe import InertiaEstimate, InertiaMhe

__all__ = ["MHE_COLUMNS", "InertiaTracker"]

#: Columns of one solve's row (:meth:`InertiaTracker.table`).
MHE_COLUMNS = ("t_s", "ratio_1", "ratio_2", "sigma_log_1", "sigma_log_2", "observable",
               "samples", "iterations", "solve_time_s", "window_sigma_log_1",
               "window_sigma_log_2")


def _lvlh0(q_l: Arr, t: float, n: float) -> Arr:
    """``q_z(n t) ⊗ q_L``: body -> LVLH at ``t`` re-expressed in LVLH at 0 [s, rad/s]."""
    a = 0.5 * n * t
    return quat_mul(np.array([math.cos(a), 0.0, 0.0, math.sin(a)]), np.asarray(q_l, float))


class InertiaTracker:
    """The windowed MHE of the loop (module docstring).

    Args:
        settings: window, cadence, observability threshold, first prior.
        period_s: the relative sensor's period ``T`` [s] (the window's sample time).
        sigma_rad: the sensor's attitude noise (1 sigma) [rad].
        mean_motion_rad_s: the target orbit's mean motion [rad/s].
        nominal_ratios: ``(J_1 / J_3, J_2 / J_3)`` of the nominal (controller) inertia.
    """

    def __init__(self, settings: MheSettings, period_s: float, sigma_rad: float,
                 mean_motion_rad_s: float, nominal_ratios: tuple[float, float]) -> None:
        self.settings = settings
        self.n = float(mean_motion_rad_s)
        self.nominal = (float(nominal_ratios[0]), float(nominal_ratios[1]))
        self.mhe = InertiaMhe(window=settings.window, dt=float(period_s),
                              sigma_rad=float(sigma_rad),
                              observable_sigma=settings.observable_sigma)
        self._q: dict[int, Arr] = {}
        self._w: dict[int, float] = {}
        self._last: tuple[int, InertiaEstimate, Arr] | None = None  # (start, est, samples)
        self._by_end: dict[int, InertiaEstimate] = {}
        self.latest: InertiaEstimate | None = None
        self.used: InertiaEstimate | None = None
        self.rows: list[list[float]] = []
        self.failures: list[str] = []

    def record(self, slot: int, t: float, q_lvlh: Arr, measured: bool) -> None:
        """The target attitude (body -> LVLH) of ``slot`` at plant time ``t`` [s]: a
        measurement (``measured``) replaces a filler, never the reverse."""
        if not measured and self._w.get(slot, 0.0) > 0.0:
            return
        self._q[slot] = _lvlh0(q_lvlh, t, self.n)
        self._w[slot] = 1.0 if measured else 0.0

    def maybe_solve(self, slot_end: int, t: float) -> InertiaEstimate | None:
        """Solve the window ending at ``slot_end`` when it is due (module docstring);
        the new estimate if it is observable, else ``None``. A failed solve is counted
        (:attr:`failures`) and skipped."""
        K, st = self.settings.window, self.settings
        start = slot_end - K
        if start < 0 or any(s not in self._q for s in range(start, slot_end + 1)):
            return None
        if self._last is not None and slot_end - (self._last[0] + K) < st.every:
            return None
        q = np.array([self._q[s] for s in range(start, slot_end + 1)])
        w = np.array([self._w[s] for s in range(start, slot_end + 1)])
        if w[0] == 0.0 or np.count_nonzero(w) < max(3, (K + 1) // 2):
            return None  # anchor missing or mostly fillers: wait for a better window
        prior = self._by_end.get(start)
        if prior is not None and all(math.isfinite(v) for v in prior.sigma_log_total):
            ratios, sig = prior.ratios, prior.sigma_log_total
        else:
            ratios, sig = self.nominal, (st.prior_sigma_log, st.prior_sigma_log)
        guess = lam = None
        if self._last is not None:
            s0, est0, q0 = self._last
            guess = self.mhe.shifted_guess(est0, q0, q, start - s0)
            lam = est0.lam_x
        try:
            est = self.mhe.estimate(q, ratios, sig, weights=w, guess=guess, lam_x=lam)
        except ArpoError as exc:
            self.failures.append(f"t = {t:g} s: {exc}")
            return None
        self._last = (start, est, q)
        self._by_end[slot_end] = est
        for old in [s for s in self._q if s < start]:
            self._q.pop(old)
            self._w.pop(old)
        for old in [s for s in self._by_end if s < start]:
            self._by_end.pop(old)
        self.latest = est
        ok = self.observable(est)
        self.rows.append([t, *est.ratios, *est.sigma_log_total, float(ok),
                          float(np.count_nonzero(w)), float(est.iterations), est.solve_time_s,
                          *est.sigma_log_ratios])
        if ok:
            self.used = est
            return est
        return None

    def observable(self, est: InertiaEstimate) -> bool:
        """The ratios' 1-sigma (window and arrival cost) below ``observable_sigma``."""
        return max(est.sigma_log_total) < self.settings.observable_sigma

    def table(self) -> Arr:
        """One row per solve (:data:`MHE_COLUMNS`)."""
        return np.array(self.rows) if self.rows else np.zeros((0, len(MHE_COLUMNS)))

    def summary(self, truth_ratios: tuple[float, float] | None = None) -> dict[str, Any]:
        """The MHE's figures: solves, how many were observable, the last estimate, its
        error against ``truth_ratios`` when known, solve times, and a one-line report."""
        tab = self.table()
        out: dict[str, Any] = {"solves": int(tab.shape[0]), "failed_solves": len(self.failures),
                               "nominal_ratios": list(self.nominal)}
        if tab.shape[0] == 0:
            out["observable"] = False
            out["report"] = ("inertia ratios: no MHE window solved (fewer than "
                             f"{self.settings.window + 1} relative-sensor samples)")
            return out
        times = tab[:, 8]
        est = self.latest
        if est is None:  # pragma: no cover - rows exist only with an estimate
            return out
        out.update({
            "observable_solves": int(np.sum(tab[:, 5] > 0.5)),
            "observable": self.observable(est),
            "ratios": list(est.ratios),
            "sigma_log_ratios": [float(v) for v in est.sigma_log_total],
            "window_sigma_log_ratios": [float(v) for v in est.sigma_log_ratios],
            "used_ratios": list(self.used.ratios) if self.used is not None else None,
            "solve_time_median_ms": float(1e3 * np.median(times)),
            "solve_time_p95_ms": float(1e3 * np.percentile(times, 95)),
            "iterations_median": float(np.median(tab[:, 7])),
        })
        sig = ", ".join(f"{100 * s:.3g} %" if math.isfinite(s) else "inf"
                        for s in est.sigma_log_total)
        if truth_ratios is not None:
            err = [100.0 * (e / t - 1.0) for e, t in zip(est.ratios, truth_ratios, strict=True)]
            out["truth_ratios"] = list(truth_ratios)
            out["ratio_errors_percent"] = err
        if self.observable(est):
            out["report"] = (f"inertia ratios observable: J1/J3 = {est.ratios[0]:.4g}, "
                             f"J2/J3 = {est.ratios[1]:.4g} (1-sigma {sig}); the EKF's target "
                             "model uses them")
        else:
            out["report"] = (
                f"inertia ratios unobservable (log-ratio 1-sigma {sig} > "
                f"{100 * self.settings.observable_sigma:g} %: a spin about a principal axis "
                "carries no information on them); the EKF keeps "
                + ("the last observable estimate" if self.used is not None
                   else "the nominal inertia"))
        return out


def principal_ratios(inertia_kgm2: Arr) -> tuple[float, float]:
    """``(J_1 / J_3, J_2 / J_3)`` of a diagonal inertia [kg m^2].

    Raises:
        ModelParameterError: the inertia is not diagonal (the MHE estimates principal
            moments in the body axes).
    """
    J = np.asarray(inertia_kgm2, dtype=float)
    if J.shape != (3, 3) or np.max(np.abs(J - np.diag(np.diag(J)))) > 1e-9 * np.max(np.abs(J)):
        raise ModelParameterError(
            f"[navigation] mode = \"mhe\" estimates the target's principal-moment ratios in "
            f"its body axes; the target inertia must be diagonal, got {J.tolist()} kg m^2 "
            "(give [target] inertia_kgm2 as 3 principal moments, or use mode = \"ekf\")")
    return float(J[0, 0] / J[2, 2]), float(J[1, 1] / J[2, 2])
