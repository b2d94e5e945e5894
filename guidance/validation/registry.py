"""Validation cases: result objects and the registry the runner and the report read.

A *case* builds one physical situation, computes it two independent ways (the project's
models against Basilisk, or against a closed form) and returns a :class:`CaseResult`
holding one :class:`Comparison` per compared quantity: the worst difference over time,
the tolerance and why that tolerance, and the difference history for the plot.

Cases live in one module per family (``cases_basilisk``, ``cases_analytic``); each module
calls :func:`register` at import. A later family (reaction wheels, VSCMGs) adds a module
``cases_<family>.py`` with its ``register(Case(...))`` calls and its name to
``CASE_MODULES``; nothing else changes (the report and ``run_validation`` iterate over the
registry).
"""

from __future__ import annotations

import enum
import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr

__all__ = [
    "CASE_MODULES",
    "Case",
    "CaseResult",
    "Comparison",
    "Series",
    "Status",
    "all_cases",
    "get_case",
    "register",
]

#: Modules whose import registers cases, in report order.
CASE_MODULES: tuple[str, ...] = (
    "guidance.validation.cases_basilisk",
    "guidance.validation.cases_actuators",
    "guidance.validation.cases_analytic",
)


class Status(enum.Enum):
    """Outcome of a case or a comparison."""

    PASS = "pass"
    FAIL = "fail"
    SKIPPED = "skipped"
    ERROR = "error"


@dataclass(frozen=True)
class Series:
    """A curve for the report's plot of one comparison (numpy arrays of equal length)."""

    x: Arr
    """Abscissa (time [s] unless ``x_label`` says otherwise)."""
    y: Arr
    """Ordinate (the difference, >= 0)."""
    x_label: str = "time [s]"
    y_label: str = ""
    log_x: bool = False
    """Logarithmic abscissa (the ordinate is always logarithmic)."""
    show_tolerance: bool = True
    """Draw the comparison's tolerance as a horizontal line (off when ``y`` is not the
    compared quantity itself, e.g. errors whose fitted order is compared)."""
    reference_y: Arr | None = None
    """Optional reference curve on the same abscissa (e.g. a bound), drawn dashed."""
    reference_label: str = ""


@dataclass(frozen=True)
class Comparison:
    """One compared quantity of a case.

    ``passed`` is ``worst <= tolerance`` (both finite).
    """

    quantity: str
    """What is compared, e.g. "attitude error angle |log(R_ours^T R_bsk)|"."""
    unit: str
    """Unit of ``worst`` and ``tolerance`` ("rad", "m", "-" ...)."""
    worst: float
    """Worst difference over the run (max over time)."""
    tolerance: float
    """Acceptance threshold of ``worst``."""
    justification: str
    """Why this tolerance (integrator errors, model differences)."""
    series: Series | None = None
    """Difference history for the plot."""
    estimate: float | None = None
    """Integrator-error estimate of the same quantity (e.g. Basilisk step halving), if any."""
    effect: float | None = None
    """Size of the physical effect under test (the difference if it were left out), if any."""

    @property
    def passed(self) -> bool:
        """True when the worst difference is finite and within the tolerance."""
        return math.isfinite(self.worst) and self.worst <= self.tolerance

    @property
    def ratio(self) -> float:
        """``worst / tolerance`` (inf when not finite)."""
        if not math.isfinite(self.worst):
            return math.inf
        return self.worst / self.tolerance


def basilisk_comparisons(
    t: NDArray[np.float64],
    diff: Mapping[str, NDArray[np.float64]],
    estimate: Mapping[str, NDArray[np.float64]],
    tolerances: Mapping[str, tuple[float, str]],
    quantities: Mapping[str, tuple[str, str]],
    effects: Mapping[str, NDArray[np.float64]] | None = None,
) -> list[Comparison]:
    """One :class:`Comparison` per entry of ``tolerances`` for a Basilisk case.

    ``diff[key]`` is the per-sample difference ours vs Basilisk, ``estimate[key]`` the
    difference between Basilisk at steps h and 2h (its RK4 error estimate is that / 15,
    Richardson), ``quantities[key] = (description, unit)`` and ``effects[key]`` the size of
    the physical effect under test (optional).
    """
    out = []
    for key, (tol, why) in tolerances.items():
        quantity, unit = quantities[key]
        eff = None if effects is None or key not in effects else float(np.max(effects[key]))
        out.append(
            Comparison(
                quantity=quantity,
                unit=unit,
                worst=float(np.max(diff[key])),
                tolerance=tol,
                justification=why,
                series=Series(t, diff[key], y_label=f"{key} difference [{unit}]"),
                estimate=float(np.max(estimate[key])) / 15.0,
                effect=eff,
            )
        )
    return out


@dataclass
class CaseResult:
    """Outcome of one case: setup description, comparisons and status."""

    name: str
    """Registry name of the case."""
    title: str
    """Human-readable title."""
    setup: list[str] = field(default_factory=list)
    """Markdown bullet lines describing the setup (both sides, identically built)."""
    comparisons: list[Comparison] = field(default_factory=list)
    """One entry per compared quantity."""
    status: Status = Status.PASS
    """PASS if every comparison passed, FAIL otherwise; SKIPPED/ERROR with ``message``."""
    message: str = ""
    """Reason for SKIPPED or ERROR, or a remark."""
    elapsed_s: float = 0.0
    """Wall-clock time of the case [s]."""
    plot: str | None = None
    """File name of the case's plot (relative to the report folder), once written."""
    group: str = ""
    """Family of the case (copied from its ``Case`` by the runner)."""

    def finalize(self) -> CaseResult:
        """Set ``status`` from the comparisons (PASS only if there is at least one and all
        passed); SKIPPED and ERROR are kept."""
        if self.status in (Status.SKIPPED, Status.ERROR):
            return self
        ok = bool(self.comparisons) and all(c.passed for c in self.comparisons)
        self.status = Status.PASS if ok else Status.FAIL
        return self

    @property
    def worst_ratio(self) -> float:
        """Largest ``worst / tolerance`` over the comparisons (nan if there are none)."""
        if not self.comparisons:
            return math.nan
        return max(c.ratio for c in self.comparisons)


@dataclass(frozen=True)
class Case:
    """A registered validation case.

    ``run(quick)`` returns the result; ``quick=True`` shortens the run (fewer orbits or
    seconds) for the test suite, keeping the same tolerances. ``requires`` names the
    importable modules the case needs (e.g. ``("Basilisk",)``); the runner reports the case
    SKIPPED when one is missing.
    """

    name: str
    title: str
    run: Callable[[bool], CaseResult]
    requires: tuple[str, ...] = ()
    group: str = "analytic"
    """Family shown in the report ("basilisk", "analytic", later "reaction wheels" ...)."""


_REGISTRY: dict[str, Case] = {}


def register(case: Case) -> Case:
    """Add ``case`` to the registry (its name must be new); returns it."""
    if case.name in _REGISTRY:
        raise ModelParameterError(f"validation case {case.name!r} is already registered")
    _REGISTRY[case.name] = case
    return case


def _load() -> None:
    for mod in CASE_MODULES:
        importlib.import_module(mod)


def all_cases() -> list[Case]:
    """Every registered case, in registration (report) order."""
    _load()
    return list(_REGISTRY.values())


def get_case(name: str) -> Case:
    """The case called ``name``; ``ModelParameterError`` listing the valid names otherwise."""
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        valid = ", ".join(_REGISTRY)
        raise ModelParameterError(
            f"unknown validation case {name!r}; valid cases: {valid}"
        ) from None
