"""Covariance-driven hold of the docking approach: wait outside the keep-out zone while the
navigation estimate is too uncertain, resume when it has shrunk.

:class:`CovarianceHold` watches the 1-sigma of the estimated relative position and target
attitude (``uncertainty() -> (sigma_rho [m], sigma_th_t [rad])``, e.g.
:meth:`guidance.navigation.estimator.NavigationEstimator.uncertainty`). It raises the
hold when either exceeds its threshold and lowers it once both are below
``resume_fraction`` of them (hysteresis, so the noise of a covariance near a threshold does
not chatter). While it is raised, the approach scheduler
(:class:`~guidance.control.phases.ApproachScheduler`, its ``hold_reason``) keeps, or takes
the approach back to, the APPROACH phase: the NMPC flies to the hold point on the port axis,
outside the keep-out zone, with the keep-out enforced; the glide slope starts again from
there once the hold is lowered.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dynamics.errors import ModelParameterError
from guidance.navigation.config import CovarianceHoldSettings

__all__ = ["CovarianceHold"]


class CovarianceHold:
    """The hold decision (module docstring).

    Args:
        settings: thresholds and the resume fraction.
        uncertainty: ``() -> (sigma_rho [m], sigma_th_t [rad])`` of the current estimate.
    """

    def __init__(self, settings: CovarianceHoldSettings,
                 uncertainty: Callable[[], tuple[float, float]]) -> None:
        if not isinstance(settings, CovarianceHoldSettings):
            raise ModelParameterError(
                f"settings must be a CovarianceHoldSettings, got {type(settings).__name__}")
        self.settings = settings
        self.uncertainty = uncertainty
        self.reason: str | None = None
        self.held_s = 0.0
        self.holds = 0
        self._since: float | None = None

    def _exceeded(self, factor: float) -> list[str]:
        sig_p, sig_a = self.uncertainty()
        st, out = self.settings, []
        if st.position_sigma_m is not None and not sig_p <= factor * st.position_sigma_m:
            out.append(f"position 1-sigma {sig_p:.3g} m > {factor * st.position_sigma_m:.3g} m")
        if st.attitude_sigma_rad is not None and not sig_a <= factor * st.attitude_sigma_rad:
            out.append(f"target attitude 1-sigma {math.degrees(sig_a):.3g} deg > "
                       f"{math.degrees(factor * st.attitude_sigma_rad):.3g} deg")
        return out

    def update(self, t: float) -> list[str]:
        """Raise or lower the hold at plant time ``t`` [s]; the events (one when the hold
        starts, one when it ends)."""
        if self.reason is None:
            over = self._exceeded(1.0)
            if not over:
                return []
            self.reason = "; ".join(over)
            self._since = float(t)
            self.holds += 1
            return [f"navigation hold: {self.reason} at t = {t:g} s; holding outside the "
                    "keep-out zone until the estimate converges"]
        if self._exceeded(self.settings.resume_fraction):
            return []
        dt = float(t) - (self._since if self._since is not None else float(t))
        self.held_s += dt
        self.reason, self._since = None, None
        return [f"navigation hold lifted at t = {t:g} s after {dt:g} s: the estimate's "
                f"1-sigma is below {self.settings.resume_fraction:g} of the thresholds"]

    def summary(self, t_end: float) -> dict[str, float | int | bool]:
        """Holds started, total time held until ``t_end`` [s], whether one is active."""
        held = self.held_s + (float(t_end) - self._since if self._since is not None else 0.0)
        return {"holds": self.holds, "held_s": held, "active_at_end": self.reason is not None}
