"""The docking closed loop with a VSCMG chaser commanded at its units (the NMPC on the
VSCMG model): :class:`UnitCommandAdapter`, the truth-plant adapter of
:class:`~guidance.plant.vscmg_unit_truth.VscmgUnitTruthPlant`.

Everything of :class:`~guidance.sim.loop.TruthPlantAdapter` (measurement, success and
safety checks, delta-v, faults, navigation, the log format) with the command ``[phi_c (3)
N, alpha'' (n), Omega' (n) rad/s^2]``: the log's 6-entry command columns (``u_controller``,
``u_command``, ...) hold the thrust and zero torque (no body torque is commanded; a
non-finite command shows NaN there), and the servo accelerations are in the controller's
stats of each row (:func:`guidance.control.vscmg_nmpc.unit_command_stats`; the log keeps
the docking loop's columns, so every reader of a run folder works on it). Pass it to
:func:`~guidance.sim.loop.run_closed_loop` as ``adapter_type``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.plant.vscmg_unit_truth import VscmgUnitTruthPlant
from guidance.sim.loop import DockingChecks, PlantInputs, TruthPlantAdapter
from guidance.sim.protocol import Sample

__all__ = ["UnitCommandAdapter"]


def _thrust_only(u: Arr) -> Arr:
    """``[F, 0, 0, 0]`` of a unit command ``[F, alpha'', Omega']`` (NaN torque if any entry
    is not finite, so the log still shows a bad command)."""
    v = np.asarray(u, dtype=float).reshape(-1)
    return np.concatenate([v[:3], np.zeros(3) if np.all(np.isfinite(v)) else np.full(3, np.nan)])


class UnitCommandAdapter(TruthPlantAdapter):
    """The truth-plant adapter of a VSCMG chaser commanded at its units (module docstring).

    Raises:
        ModelParameterError: not a :class:`VscmgUnitTruthPlant`.
    """

    def __init__(self, plant: VscmgUnitTruthPlant, inputs: PlantInputs | None = None,
                 checks: DockingChecks | None = None) -> None:  # fmt: skip
        if not isinstance(plant, VscmgUnitTruthPlant):
            raise ModelParameterError(
                f"UnitCommandAdapter needs a VscmgUnitTruthPlant, got {type(plant).__name__}"
            )
        super().__init__(plant, inputs, checks)
        self.n = plant.units.n

    @property
    def control_size(self) -> int:  # type: ignore[override]
        """``3 + 2 n``."""
        return 3 + 2 * self.n

    def log_row(self, sample: Sample) -> Arr:
        """The docking row with the thrust and zero torque in the command columns."""
        call = sample.call
        if call is not None:
            call = dataclasses.replace(call, u_controller=_thrust_only(call.u_controller))
        cmd = None if sample.command is None else _thrust_only(sample.command)
        return super().log_row(dataclasses.replace(sample, command=cmd, call=call))

    def header(self) -> dict[str, Any]:
        """The layouts."""
        out = super().header()
        out["control_layout"] = (f"[phi_c (3) N, alpha'' ({self.n}), Omega' ({self.n}) "
                                 "rad/s^2] (log: thrust and zero torque; the accelerations "
                                 "in the stats)")
        return out
