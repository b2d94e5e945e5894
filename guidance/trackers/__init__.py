"""Feedback trackers that follow a reference on SE(3), each with its stated exponential rate.

- :class:`SE3Tracker`: geometric tracking on SE(3) (thesis Table 3 / eq. 9) with exact
  cancellation, inertia-scaled PD on ``(x, x')`` and ``(e_R, omega)``.
- :class:`ReferenceSample`, :class:`ReferenceSource`, :class:`SymbolicReferenceSource`:
  what a tracker needs from a reference.
- :class:`AnalyticReference`: closed-form pose with exact twists (tests, simple references).
- :func:`closed_loop_ode`, :func:`simulate_closed_loop`: continuous-time closed loop.
"""

from guidance.trackers.analysis import (
    AttitudeCertificate,
    attitude_certificate,
    impulse_l1_norms,
    second_order_rate,
)
from guidance.trackers.analytic_reference import AnalyticReference
from guidance.trackers.closed_loop import closed_loop_ode, simulate_closed_loop
from guidance.trackers.reference_protocol import (
    ReferenceSample,
    ReferenceSource,
    SymbolicReferenceSource,
    validate_sample,
)
from guidance.trackers.se3_tracker import (
    LAW_INPUTS,
    ActuatorLimits,
    ConvergenceRates,
    DisturbanceBounds,
    SE3Tracker,
    SE3TrackerGains,
    TranslationErrorFrame,
)

__all__ = [
    "LAW_INPUTS",
    "ActuatorLimits",
    "AnalyticReference",
    "AttitudeCertificate",
    "ConvergenceRates",
    "DisturbanceBounds",
    "ReferenceSample",
    "ReferenceSource",
    "SE3Tracker",
    "SE3TrackerGains",
    "SymbolicReferenceSource",
    "TranslationErrorFrame",
    "attitude_certificate",
    "closed_loop_ode",
    "impulse_l1_norms",
    "second_order_rate",
    "simulate_closed_loop",
    "validate_sample",
]
