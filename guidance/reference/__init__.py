"""Reference trajectories: what the chaser follows.

- :mod:`.trajectory`: :class:`Reference` (``g_r(t) in SE(3)``, ``xi_r``, feed-forward, C1
  interpolation on SO(3) x R^3) and inertial <-> target-LVLH conversion;
- :mod:`.target_orbit`: :class:`TargetOrbit`, the target's Keplerian orbit (its LVLH frame
  at any time);
- :mod:`.metadata`: :class:`ReferenceMetadata` (names, UTC epoch) written to every export;
- :mod:`.protocol`: what a tracker needs from a reference (typing protocols);
- :mod:`.analytic`: closed-form references with exact twists;
- :mod:`.adapter`: a :class:`Reference` as a tracker's reference source.
"""

from __future__ import annotations

from guidance.reference.adapter import (
    ReferenceAdapter,
    to_tracker_samples,
)
from guidance.reference.analytic import (
    AnalyticReference,
)
from guidance.reference.metadata import ReferenceMetadata, normalize_epoch_utc
from guidance.reference.protocol import (
    ReferenceSource,
    SymbolicReferenceSource,
    validate_sample,
)
from guidance.reference.target_orbit import TargetOrbit
from guidance.reference.trajectory import (
    Consistency,
    Reference,
    ReferenceFrame,
    ReferenceSample,
)

__all__ = [
    "AnalyticReference",
    "Consistency",
    "Reference",
    "ReferenceAdapter",
    "ReferenceFrame",
    "ReferenceMetadata",
    "ReferenceSample",
    "ReferenceSource",
    "SymbolicReferenceSource",
    "TargetOrbit",
    "normalize_epoch_utc",
    "to_tracker_samples",
    "validate_sample",
]
