"""Validation suite: the project's models against Basilisk and against closed forms.

``run_validation(out_dir)`` runs every registered case and writes ``validation.md`` with
per-case setup, compared quantities, worst differences, tolerances and their reasons, the
convention table, and a PNG of the differences per case. Cases needing Basilisk (PyPI
``bsk``, optional extra ``validation``) are skipped when it is not installed.

Modules: ``registry`` (case/result types, ``register``), ``conventions`` (Basilisk <->
project state mapping), ``basilisk_sim`` (Basilisk builders), ``cases_basilisk``,
``cases_actuators`` (reaction wheels and VSCMGs: ``cases_wheels``, ``cases_vscmg``, on
``actuator_mapping``, ``actuator_basilisk``, ``actuator_setup``), ``cases_analytic``,
``report``, ``runner``.
"""

from guidance.validation.conventions import CONVERSIONS, basilisk_to_ours, ours_to_basilisk
from guidance.validation.registry import (
    Case,
    CaseResult,
    Comparison,
    Series,
    Status,
    all_cases,
    get_case,
    register,
)
from guidance.validation.report import ValidationReport
from guidance.validation.runner import run_case, run_validation

__all__ = [
    "CONVERSIONS",
    "Case",
    "CaseResult",
    "Comparison",
    "Series",
    "Status",
    "ValidationReport",
    "all_cases",
    "basilisk_to_ours",
    "get_case",
    "ours_to_basilisk",
    "register",
    "run_case",
    "run_validation",
]
