"""Configuration of a receding-horizon controller: how each sample's NLP is solved.

:class:`RhcConfig` selects the solve of every sample (:class:`NmpcMode`; the strategies are
in :mod:`ocp.rhc.strategies`) and carries the typed solver configurations
(:class:`ocp.solvers.SolverConfig` for IPOPT / fatrop, :class:`ocp.solvers.QpConfig` for the
QP of the real-time iteration and the SQP), all validated on construction (unknown option
names are rejected). A problem's controller extends it with its own fields (the docking
NMPC's :class:`~ocp.problems.docking.nmpc_types.NmpcConfig`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from ocp.errors import OcpDefinitionError
from ocp.jit import JitOptions
from ocp.solvers import QpConfig, SolverConfig, SolverKind

__all__ = [
    "FATROP_WARM",
    "IPOPT_COLD",
    "IPOPT_WARM",
    "RTI_HPIPM",
    "NmpcMode",
    "QpBackend",
    "RhcConfig",
    "RtiFeedback",
    "SolveStatus",
    "rti_qp",
]


class NmpcMode(Enum):
    """How each sample's NLP is solved (:mod:`ocp.rhc.strategies`)."""

    RTI = "rti"
    SQP = "sqp"
    IPOPT = "ipopt"
    FATROP = "fatrop"


class RtiFeedback(Enum):
    """What the RTI's feedback phase computes once the measurement is known."""

    QP = "qp"  #: solve the prepared QP with the measured initial state (HPIPM)
    SENSITIVITY = "sensitivity"
    """The QP is solved in the PREPARATION for the predicted initial state; the feedback is
    its first-order correction ``du = K (x_meas - x_pred)`` from the Riccati gains of the
    QP with its active set frozen (tangential predictor): microseconds of latency, exact to
    first order while the active set does not change."""


class QpBackend(Enum):
    """Which solver takes the Gauss-Newton QP of the RTI / SQP modes."""

    AUTO = "auto"  #: ``riccati`` where a C compiler exists, else ``hpipm``
    RICCATI = "riccati"
    """The compiled Riccati interior point on the stage blocks
    (:class:`ocp.rhc.riccati_qp.RiccatiQp`), warm-started from the previous QP."""
    HPIPM = "hpipm"  #: HPIPM through ``casadi.conic`` on the sparse QP (``NmpcConfig.qp``)


class SolveStatus(Enum):
    """Outcome of one NMPC solve."""

    CONVERGED = "converged"  #: converged (RTI: the QP was solved)
    MAX_ITER = "max_iter"  #: iteration limit at a usable iterate (a suboptimal plan)
    TIMEOUT = "timeout"  #: deadline exceeded; the plan was not updated
    FAILED = "failed"  #: solver failure or non-finite result; the plan was not updated


#: IPOPT options of the warm-started per-sample solve (``NmpcMode.IPOPT``).
IPOPT_WARM: Mapping[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 100,
    "mu_strategy": "adaptive", "warm_start_init_point": "yes", "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6, "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6, "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6, "linear_solver": "mumps",
}  # fmt: skip
#: IPOPT options of a cold (re-)initialisation.
IPOPT_COLD: Mapping[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-7, "max_iter": 500, "mu_strategy": "adaptive",
    "linear_solver": "mumps",
}  # fmt: skip
#: fatrop options of the warm-started per-sample solve (``NmpcMode.FATROP``): a small
#: initial barrier so the solve starts near the shifted plan (casadi 3.8's fatrop interface
#: has no ``warm_start_init_point`` option: it rejects it at the first solve).
FATROP_WARM: Mapping[str, Any] = {"print_level": 0, "tol": 1e-6, "max_iter": 100, "mu_init": 1e-4}
#: HPIPM settings of the RTI / SQP QP: 'speed_abs' mode (absolute tolerances, no residual
#: recomputation) and moderate tolerances; the RTI only needs a step accurate to the
#: linearisation error.
RTI_HPIPM: Mapping[str, Any] = {
    "mode": "speed_abs",
    "iter_max": 40,
    "res_g_max": 1e-6,
    "res_b_max": 1e-7,
    "res_d_max": 1e-7,
    "res_m_max": 1e-7,
}


def rti_qp(overrides: Mapping[str, Any] | None = None) -> QpConfig:
    """The HPIPM QP of the RTI / SQP: :data:`RTI_HPIPM` overridden by ``overrides``
    (HPIPM's own option names)."""
    return QpConfig.hpipm({**RTI_HPIPM, **dict(overrides or {})})


def _default_solver(mode: NmpcMode) -> SolverConfig | None:
    if mode is NmpcMode.IPOPT:
        return SolverConfig.ipopt(IPOPT_WARM)
    if mode is NmpcMode.FATROP:
        return SolverConfig.fatrop(FATROP_WARM)
    return None


#: The NLP solver each full-solve mode takes.
_KIND = {NmpcMode.IPOPT: SolverKind.IPOPT, NmpcMode.FATROP: SolverKind.FATROP}


@dataclass(frozen=True)
class RhcConfig:
    """Configuration of a :class:`~ocp.rhc.controller.RecedingHorizonController` (SI units).

    Attributes:
        N: horizon intervals (>= 2); the horizon is ``N * sample_time_s``.
        sample_time_s: interval length = controller sample period [s] (zero-order hold).
        n_substeps: RK4 steps per interval in the prediction model (1-2).
        mode: :class:`NmpcMode`.
        sqp_max_iter, sqp_tol: SQP mode: iteration limit and step tolerance (max-norm of
            the step scaled by the controller's nominal state magnitudes and the control
            limits).
        rti_feedback: :class:`RtiFeedback` (RTI mode only).
        qp: the QP solver of the RTI / SQP modes (:func:`rti_qp` by default: HPIPM with
            :data:`RTI_HPIPM`; for the Riccati backend only its ``iter_max`` and
            ``res_g_max`` count).
        qp_backend: :class:`QpBackend` of the RTI / SQP QP.
        solver: the per-sample NLP solver of the IPOPT / fatrop modes (its kind must match
            the mode; ``None``: IPOPT with :data:`IPOPT_WARM` or fatrop with
            :data:`FATROP_WARM`). IPOPT's ``max_cpu_time`` is set to the deadline.
        cold_solver: the IPOPT solve of a (re-)initialisation (:data:`IPOPT_COLD`).
        ipopt_gauss_newton: the per-sample IPOPT solve uses the Gauss-Newton Hessian of the
            least-squares cost (:func:`ocp.rhc.gauss_newton.gauss_newton_hessian`: 0.16 ms
            per evaluation at N = 40 instead of 6.8 ms for the exact SX Hessian, but it
            converges only linearly where the residuals are large: in the closed-loop
            docking case 11 samples hit IPOPT's iteration limit, none with the exact
            Hessian, the default).
        deadline_s: solve-time budget per sample [s] (``None``: the sample time). IPOPT and
            fatrop stop at it (``TIMEOUT``); SQP stops iterating (``MAX_ITER``); an RTI
            over the deadline is reported (``deadline_missed``), its command still used.
        jit: compile the per-stage functions of the RTI/SQP preparation (C compiler
            needed; cached by hash in ``jit_options.cache_dir``).
        jit_options: compiler and cache.
    """

    N: int = 40
    sample_time_s: float = 1.0
    n_substeps: int = 1
    mode: NmpcMode = NmpcMode.RTI
    sqp_max_iter: int = 10
    sqp_tol: float = 1e-4
    rti_feedback: RtiFeedback = RtiFeedback.QP
    qp: QpConfig = field(default_factory=rti_qp)
    qp_backend: QpBackend = QpBackend.AUTO
    solver: SolverConfig | None = None
    cold_solver: SolverConfig = field(default_factory=lambda: SolverConfig.ipopt(IPOPT_COLD))
    ipopt_gauss_newton: bool = False
    deadline_s: float | None = None
    jit: bool = False
    jit_options: JitOptions = field(default_factory=JitOptions)

    def __post_init__(self) -> None:
        if isinstance(self.N, bool) or not isinstance(self.N, (int, np.integer)) or self.N < 2:
            raise OcpDefinitionError(f"{self._name}.N = {self.N!r} must be an integer >= 2")
        h = float(self.sample_time_s)
        if not math.isfinite(h) or h <= 0.0:
            raise OcpDefinitionError(
                f"{self._name}.sample_time_s = {self.sample_time_s!r} s must be finite and > 0"
            )
        object.__setattr__(self, "sample_time_s", h)
        for name in ("n_substeps", "sqp_max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise OcpDefinitionError(f"{self._name}.{name} = {v!r} must be an integer >= 1")
        if not isinstance(self.mode, NmpcMode):
            try:
                object.__setattr__(self, "mode", NmpcMode(str(self.mode).lower()))
            except ValueError:
                raise OcpDefinitionError(
                    f"{self._name}.mode = {self.mode!r} is invalid: use one of "
                    f"{[m.value for m in NmpcMode]}"
                ) from None
        if not isinstance(self.rti_feedback, RtiFeedback):
            try:
                object.__setattr__(self, "rti_feedback", RtiFeedback(str(self.rti_feedback)))
            except ValueError:
                raise OcpDefinitionError(
                    f"{self._name}.rti_feedback = {self.rti_feedback!r} is invalid: use one of "
                    f"{[b.value for b in RtiFeedback]}"
                ) from None
        if not isinstance(self.qp_backend, QpBackend):
            try:
                object.__setattr__(self, "qp_backend", QpBackend(str(self.qp_backend)))
            except ValueError:
                raise OcpDefinitionError(
                    f"{self._name}.qp_backend = {self.qp_backend!r} is invalid: use one of "
                    f"{[b.value for b in QpBackend]}"
                ) from None
        if self.deadline_s is not None and not float(self.deadline_s) > 0.0:
            raise OcpDefinitionError(f"{self._name}.deadline_s = {self.deadline_s!r} must be > 0")
        self._check_solvers()

    def _check_solvers(self) -> None:
        if not isinstance(self.qp, QpConfig):
            raise OcpDefinitionError(
                f"{self._name}.qp must be a QpConfig (e.g. rti_qp({{'iter_max': 20}})), got "
                f"{type(self.qp).__name__}"
            )
        if not isinstance(self.cold_solver, SolverConfig) or (
            self.cold_solver.kind is not SolverKind.IPOPT
        ):
            raise OcpDefinitionError(f"{self._name}.cold_solver must be an IPOPT SolverConfig")
        if self.solver is None:
            return
        kind = _KIND.get(self.mode)
        if kind is None:
            raise OcpDefinitionError(
                f"{self._name}.solver is used by the ipopt and fatrop modes only; mode "
                f"{self.mode.value!r} solves QPs: configure them with `qp=` (rti_qp(...))"
            )
        if not isinstance(self.solver, SolverConfig) or self.solver.kind is not kind:
            raise OcpDefinitionError(
                f"{self._name}.solver must be a SolverConfig of kind {kind.name} for mode "
                f"{self.mode.value!r}, got {self.solver!r}"
            )

    @property
    def _name(self) -> str:
        return type(self).__name__

    @property
    def sample_solver(self) -> SolverConfig | None:
        """The per-sample NLP solver of the IPOPT / fatrop modes: :attr:`solver`, or the
        mode's default (``None`` for the RTI / SQP modes, which solve QPs)."""
        return self.solver if self.solver is not None else _default_solver(self.mode)

    @property
    def horizon_s(self) -> float:
        """``N * sample_time_s`` [s]."""
        return self.N * self.sample_time_s

    @property
    def deadline(self) -> float:
        """The solve-time budget [s]."""
        return float(self.deadline_s) if self.deadline_s is not None else self.sample_time_s
