"""Where each docking constraint applies: per-node masks of a sequence of phases.

A docking flown as phases (:class:`~ocp.problems.docking.spec.DockingPhase`) puts its
phases one after the other on the nodes of one grid: phase ``i`` owns the intervals
``k_i .. k_i + N_i - 1`` and the nodes ``k_i .. k_i + N_i`` (``k_i = N_1 + ... +
N_{i-1}``), so a junction node belongs to both neighbours and each constraint holds at a
node when a phase owning it applies the constraint (the state at a junction is the end of
one phase and the start of the next: both constraint sets hold there, as at the switch
node of the two-phase split, :class:`~ocp.problems.docking.spec.PathConstraints`). Two
nodes are exempt, as in the two-phase split: the keep-out zones at node 0 (the given
initial state) and the cone, the line of sight and the attitude-error limit at node ``N``
(the docking point: the ports meet at the cone's apex).

The masks are per-node NLP parameters (``<group>_active``, 0/1), so the same stage
functions serve every phase and the single grid; a hold adds the station and its
tolerances per node (``hold_station`` [m], ``hold_tolerance`` [m, m/s]).
Between the nodes (the CVODES verification) a sample belongs to the phase of its
interval.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dynamics.hints import Arr
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.spec import DockingPhase, PhaseConstraint

#: Mask groups, in declaration order: the phase constraints, then the hold.
GROUPS: tuple[str, ...] = (*(c.value for c in PhaseConstraint), "hold")
#: A boolean sample mask.
Mask = NDArray[np.bool_]
#: Groups not enforced at the docking node ``N``.
NOT_AT_DOCKING = ("cone", "line_of_sight", "attitude_error")


#: Each phase's intervals on a mesh other than the spec's (a refined one), in phase order;
#: ``None``: the phases' own ``N``.
Intervals = Sequence[int] | None


def phase_offsets(phases: Sequence[DockingPhase], intervals: Intervals = None) -> Arr:
    """``k_i``: the first node of each phase, and ``N`` last (``(m + 1,)`` integers);
    ``intervals``: each phase's intervals on a refined mesh (default: its ``N``)."""
    sizes = [p.N for p in phases] if intervals is None else [int(n) for n in intervals]
    if len(sizes) != len(phases) or min(sizes, default=1) < 1:
        raise OcpDefinitionError(f"phase_offsets: need one interval count >= 1 per phase "
                         f"({len(phases)}), got {sizes}")  # fmt: skip
    return np.concatenate([[0], np.cumsum(sizes)]).astype(int)


def _applies(p: DockingPhase, group: str) -> bool:
    if group == "hold":
        return p.hold is not None
    return p.applies(PhaseConstraint(group))


def node_masks(phases: Sequence[DockingPhase], intervals: Intervals = None) -> dict[str, Arr]:
    """Per-node parameters of the whole grid: ``<group>_active`` ``(N + 1, 1)`` for every
    group, ``hold_station`` ``(N + 1, 3)`` and ``hold_tolerance`` ``(N + 1, 2)`` (module
    docstring; a junction between two holds takes the later station); ``intervals``: each
    phase's intervals on a refined mesh."""
    off = phase_offsets(phases, intervals)
    N = int(off[-1])
    out = {f"{g}_active": np.zeros((N + 1, 1)) for g in GROUPS}
    station = np.zeros((N + 1, 3))
    tol = np.ones((N + 1, 2))
    for i, p in enumerate(phases):
        k0, k1 = int(off[i]), int(off[i + 1])
        for g in GROUPS:
            if _applies(p, g):
                out[f"{g}_active"][k0 : k1 + 1] = 1.0
        if p.hold is not None:
            station[k0 : k1 + 1] = p.hold.station_m
            tol[k0 : k1 + 1] = (p.hold.position_tolerance_m, p.hold.velocity_tolerance_m_s)
    out["keep_out_active"][0] = 0.0
    for g in NOT_AT_DOCKING:
        out[f"{g}_active"][N] = 0.0
    out["hold_station"] = station
    out["hold_tolerance"] = tol
    return out


def phase_node_masks(phases: Sequence[DockingPhase], i: int,
                     intervals: Intervals = None) -> dict[str, Arr]:  # fmt: skip
    """The rows of :func:`node_masks` on phase ``i``'s own nodes ``0 .. N_i``
    (``intervals``: each phase's on a refined mesh)."""
    off = phase_offsets(phases, intervals)
    k0, k1 = int(off[i]), int(off[i + 1])
    return {k: v[k0 : k1 + 1] for k, v in node_masks(phases, intervals).items()}


def sample_masks(phases: Sequence[DockingPhase], t: Arr, t_nodes: Arr,
                 intervals: Intervals = None) -> dict[str, Mask]:  # fmt: skip
    """Boolean masks ``(len(t),)`` per group: the sample times ``t`` [s] that lie in a
    phase applying the group (a sample in interval ``k`` belongs to the phase of that
    interval; a node time, to both phases it joins). The groups of
    :data:`NOT_AT_DOCKING` stop at node ``N - 1``, where they last hold. ``intervals``: each
    phase's intervals on the mesh of ``t_nodes`` when it is not the spec's (refined)."""
    off = phase_offsets(phases, intervals)
    tn = np.asarray(t_nodes, dtype=float)
    T = float(tn[-1])
    eps = 1e-9 * max(T, 1.0)
    out: dict[str, Mask] = {}
    for g in GROUPS:
        m = np.zeros(np.asarray(t).size, dtype=bool)
        for i, p in enumerate(phases):
            if _applies(p, g):
                m |= (t >= tn[int(off[i])] - eps) & (t <= tn[int(off[i + 1])] + eps)
        if g in NOT_AT_DOCKING:
            m &= t <= tn[-2] + eps
        out[g] = m
    return out


def sample_stations(phases: Sequence[DockingPhase], t: Arr, t_nodes: Arr,
                    intervals: Intervals = None) -> Arr:  # fmt: skip
    """The hold station ``(len(t), 3)`` [m] of the hold phase each sample lies in (zeros
    outside the holds; ``intervals`` as in :func:`sample_masks`)."""
    off = phase_offsets(phases, intervals)
    tn = np.asarray(t_nodes, dtype=float)
    out = np.zeros((np.asarray(t).size, 3))
    eps = 1e-9 * max(float(tn[-1]), 1.0)
    for i, p in enumerate(phases):
        if p.hold is not None:
            m = (t >= tn[int(off[i])] - eps) & (t <= tn[int(off[i + 1])] + eps)
            out[m] = p.hold.station_m
    return out


__all__ = ["GROUPS", "NOT_AT_DOCKING", "Intervals", "Mask", "node_masks", "phase_node_masks",
           "phase_offsets", "sample_masks", "sample_stations"]  # fmt: skip
