"""``arpo solve`` and ``arpo export``: scenario -> optimal trajectory -> verified reference.

- :func:`solve_scenario` (:mod:`.pipeline`): build, solve, CVODES-verify, export
  (NPZ, CSV, CCSDS OEM/AEM, manifest) and plot one scenario, one progress line per phase;
- :mod:`.export_result`: OCP results as :class:`~guidance.reference.Reference` objects
  (docking, transfer, slew) and :func:`convert_result` for ``arpo export``;
- :mod:`.plots`: the figures;
- :mod:`.vscmg_slew`: the checks, reference and figure of a VSCMG slew.
"""

from guidance.apps.solve.export_result import (
    convert_result,
    reference_from_docking_result,
    reference_from_result,
    reference_from_slew_result,
    reference_from_transfer_result,
)
from guidance.apps.solve.pipeline import Check, SolveOutcome, solve_scenario

__all__ = [
    "Check",
    "SolveOutcome",
    "convert_result",
    "reference_from_docking_result",
    "reference_from_result",
    "reference_from_slew_result",
    "reference_from_transfer_result",
    "solve_scenario",
]
