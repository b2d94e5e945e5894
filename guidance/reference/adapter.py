"""``Reference`` -> tracker adapter: ``guidance.reference.Reference`` as a ``ReferenceSource``.

The trackers (``guidance.control``) ask for one ``trackers.ReferenceSample`` at a time
(``sample_at(t)``): attitude body -> *inertial*, position inertial, body twist and its rate,
feed-forward wrench (equations.md §5, thesis eqs. 7-8). A ``Reference`` samples many times
at once and may be expressed in the target's LVLH frame. :class:`ReferenceAdapter`:

- ``INERTIAL`` references: row 0 of ``Reference.sample(t)``, fields renamed
  (``R -> R_r``, ``b -> b_r``, ``Om -> Om_r``, ``nu -> nu_r``, ``Om_dot -> Om_r_dot``,
  ``nu_dot -> nu_r_dot``, ``force -> force_ff``, ``moment -> moment_ff``);
- ``TARGET_LVLH`` references: sampled in LVLH (where they were designed and interpolated),
  then converted exactly at the sampled instants with ``Reference.to_frame(INERTIAL)``
  (the transport-theorem map of ``guidance.reference``, which needs the reference's
  ``target_orbit``), so the interpolation is the one the reference defines.

Sampling outside the reference's time span raises ``StateError`` (no extrapolation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from guidance.reference.protocol import ReferenceSample
from guidance.reference.trajectory import Reference, ReferenceFrame
from guidance.reference.trajectory import ReferenceSample as BatchSample

__all__ = ["ReferenceAdapter", "to_tracker_samples"]

_SAMPLE_FIELDS = ("R", "b", "Om", "nu", "Om_dot", "nu_dot", "force", "moment")

#: Spacing [s] of the auxiliary second knot used to convert a single LVLH sample (any value
#: works: ``to_frame`` converts knot by knot and the auxiliary knot is dropped).
_AUX_DT = 1e-3


def to_tracker_samples(batch: BatchSample) -> list[ReferenceSample]:
    """One ``trackers.ReferenceSample`` per row of an *inertial* ``Reference.sample`` batch."""
    if batch.frame is not ReferenceFrame.INERTIAL:
        raise ModelParameterError(
            f"to_tracker_samples: the batch is in {batch.frame.name}; the trackers need the "
            "inertial frame (use ReferenceAdapter, which converts)"
        )
    return [
        ReferenceSample(
            R_r=np.array(batch.R[k]),
            b_r=np.array(batch.b[k]),
            Om_r=np.array(batch.Om[k]),
            nu_r=np.array(batch.nu[k]),
            Om_r_dot=np.array(batch.Om_dot[k]),
            nu_r_dot=np.array(batch.nu_dot[k]),
            force_ff=np.array(batch.force[k]),
            moment_ff=np.array(batch.moment[k]),
        )
        for k in range(batch.t.shape[0])
    ]


@dataclass(frozen=True, eq=False)
class ReferenceAdapter:
    """A ``Reference`` seen through the trackers' ``ReferenceSource`` protocol.

    Attributes:
        reference: the reference (``INERTIAL``, or ``TARGET_LVLH`` with a ``target_orbit``).
    """

    reference: Reference

    def __post_init__(self) -> None:
        if not isinstance(self.reference, Reference):
            raise ModelParameterError(
                f"ReferenceAdapter: expected a guidance.reference.Reference, got "
                f"{type(self.reference).__name__}"
            )

    @property
    def t_span(self) -> tuple[float, float]:
        """``(t_0, t_end)`` [s] of the reference."""
        return self.reference.t_span

    def sample_inertial(self, t: ArrayLike) -> BatchSample:
        """The reference at times ``t`` [s] (scalar or 1-D, any order) in the inertial frame.

        A ``TARGET_LVLH`` reference is sampled in LVLH and the samples, as the knots of an
        auxiliary reference, are converted by ``to_frame`` (knot by knot, exact).
        """
        ref = self.reference
        if ref.frame is ReferenceFrame.INERTIAL:
            return ref.sample(t)
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        uniq, inverse = np.unique(ts, return_inverse=True)
        knots_t = uniq
        if uniq.size == 1:  # a reference needs two knots: add one inside the span
            t1 = ref.t_span[1]
            aux = uniq[0] + _AUX_DT if uniq[0] + _AUX_DT <= t1 else uniq[0] - _AUX_DT
            knots_t = np.sort(np.array([uniq[0], aux]))
        batch = ref.sample(knots_t)
        conv = ref.replace(
            t=batch.t,
            R=batch.R,
            b=batch.b,
            Om=batch.Om,
            nu=batch.nu,
            Om_dot=batch.Om_dot,
            nu_dot=batch.nu_dot,
            force=batch.force,
            moment=batch.moment,
        ).to_frame(ReferenceFrame.INERTIAL)
        rows = np.searchsorted(knots_t, uniq)[inverse.reshape(-1)]
        return BatchSample(
            t=ts.copy(),
            frame=ReferenceFrame.INERTIAL,
            **{name: np.asarray(getattr(conv, name))[rows] for name in _SAMPLE_FIELDS},
        )

    def sample_at(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s], inertial (``ReferenceSource`` protocol)."""
        return to_tracker_samples(self.sample_inertial(float(t)))[0]
