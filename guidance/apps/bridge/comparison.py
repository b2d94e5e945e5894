"""Basilisk's flight against the toolkit's own on the same reference: what the bridge reports.

At the common sample times (the Basilisk recorder's, which the own loop records too):

- the two flights' distance, ``|b_bsk - b_own|`` [m] and the rotation angle of
  ``R_own^T R_bsk`` [rad] (how far apart the two chasers are);
- each flight's tracking errors against the reference (thesis Table 3), side by side;
- with VSCMGs, the singularity measure ``m = det(C C^T)`` of each flight's gimbal angles
  (the measure the docking OCP keeps above its floor), the gimbal-angle and wheel-speed
  differences and each flight's wheel-speed range against the drive's bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynamics.errors import DimensionError
from dynamics.hints import Arr
from guidance.apps.bridge.basilisk_tracker import ERROR_NAMES, BridgeRun
from guidance.apps.bridge.own_loop import OwnLoopRun
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg
from guidance.validation.conventions import attitude_error_angle

__all__ = ["LoopComparison", "VscmgFigures", "compare_loops"]

_UNITS = {"position_error": "m", "velocity_error": "m/s", "attitude_error": "rad",
          "rate_error": "rad/s", "attitude_state": ""}  # fmt: skip


@dataclass(frozen=True)
class VscmgFigures:
    """The units of both flights at the common samples (VSCMG actuation).

    Attributes:
        singularity_basilisk, singularity_own: ``m = det(C C^T)`` per sample (N,).
        gimbal_gap: ``max_i |alpha_i,bsk - alpha_i,own|`` [rad] (N,).
        wheel_speed_gap: ``max_i |gamma'_i,bsk - gamma'_i,own|`` [rad/s] (N,).
        wheel_speed_basilisk, wheel_speed_own: ``(min, max)`` wheel speed [rad/s].
        wheel_speed_bounds: the drive's ``(min, max)`` [rad/s].
    """

    singularity_basilisk: Arr
    singularity_own: Arr
    gimbal_gap: Arr
    wheel_speed_gap: Arr
    wheel_speed_basilisk: tuple[float, float]
    wheel_speed_own: tuple[float, float]
    wheel_speed_bounds: tuple[float, float]

    def summary(self) -> list[str]:
        """Human-readable lines (units included)."""
        wb, wo, lim = self.wheel_speed_basilisk, self.wheel_speed_own, self.wheel_speed_bounds
        return [
            f"singularity measure det(C C^T) min, Basilisk / own loop: "
            f"{float(np.min(self.singularity_basilisk)):.4g} / "
            f"{float(np.min(self.singularity_own)):.4g}; gimbal angles "
            f"{float(np.max(self.gimbal_gap)):.3g} rad and wheel speeds "
            f"{float(np.max(self.wheel_speed_gap)):.3g} rad/s apart at most",
            f"wheel speeds, Basilisk [{wb[0]:.5g}, {wb[1]:.5g}] / own loop "
            f"[{wo[0]:.5g}, {wo[1]:.5g}] rad/s (bounds [{lim[0]:.5g}, {lim[1]:.5g}])",
        ]


@dataclass(frozen=True)
class LoopComparison:
    """Basilisk against the own loop (module docstring); per-sample arrays (N,).

    Attributes:
        t: the common sample times [s].
        position_gap: ``|b_bsk - b_own|`` [m].
        attitude_gap: rotation angle between the two attitudes [rad].
        worst_basilisk, worst_own: each flight's worst tracking errors (``ERROR_NAMES``).
        vscmg: the units' figures with VSCMG actuation, else ``None``.
    """

    t: Arr
    position_gap: Arr
    attitude_gap: Arr
    worst_basilisk: dict[str, float]
    worst_own: dict[str, float]
    vscmg: VscmgFigures | None = None

    def summary(self) -> list[str]:
        """Human-readable lines (units included)."""
        lines = [
            f"Basilisk vs the toolkit's own loop (same tracker and reference, CVODES): "
            f"flights {float(np.max(self.position_gap)):.3g} m and "
            f"{float(np.max(self.attitude_gap)):.3g} rad apart at most",
            "worst errors, Basilisk / own loop: " + ", ".join(
                f"{name} {self.worst_basilisk[name]:.4g} / {self.worst_own[name]:.4g}"
                + (f" {_UNITS[name]}" if _UNITS[name] else "") for name in ERROR_NAMES),
        ]  # fmt: skip
        return lines + (self.vscmg.summary() if self.vscmg is not None else [])


def compare_loops(bsk: BridgeRun, own: OwnLoopRun,
                  vscmg: BridgeVscmg | None = None) -> LoopComparison:  # fmt: skip
    """The :class:`LoopComparison` of a Basilisk run and the own loop on the same samples
    (with ``vscmg``, the units' figures from the Basilisk recorders and the own states).

    Raises:
        DimensionError: the two runs were not sampled at the same times.
    """
    if bsk.t.shape != own.t.shape or not np.allclose(bsk.t, own.t, rtol=0.0, atol=1e-9):
        raise DimensionError(
            f"compare_loops: Basilisk has {bsk.t.size} samples to {bsk.t[-1]:g} s, the own "
            f"loop {own.t.size} to {own.t[-1]:g} s; record both on the same grid"
        )
    pos = np.linalg.norm(bsk.X[:, 0:3] - own.X[:, 0:3], axis=1)
    att = np.asarray(attitude_error_angle(bsk.X[:, 3:7], own.X[:, 3:7]), dtype=float).reshape(-1)
    figures = None
    if vscmg is not None and own.internal is not None:
        n = vscmg.n
        ex = bsk.trajectory.extras
        a_b, w_b = ex["gimbal_angles"], ex["wheel_speeds"]
        a_o, w_o = own.internal[:, :n], own.internal[:, 2 * n :]
        lo, hi = (float(v) for v in vscmg.limits.wheel_speed_bounds_rad_s)
        figures = VscmgFigures(
            singularity_basilisk=vscmg.singularity_of(a_b),
            singularity_own=vscmg.singularity_of(a_o),
            gimbal_gap=np.max(np.abs(a_b - a_o), axis=1),
            wheel_speed_gap=np.max(np.abs(w_b - w_o), axis=1),
            wheel_speed_basilisk=(float(np.min(w_b)), float(np.max(w_b))),
            wheel_speed_own=(float(np.min(w_o)), float(np.max(w_o))),
            wheel_speed_bounds=(lo, hi),
        )  # fmt: skip
    return LoopComparison(bsk.t, pos, att, bsk.worst(), own.worst(), figures)
