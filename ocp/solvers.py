"""Typed solver configuration for the transcribed NLP (IPOPT, fatrop, SQP with a QP solver).

A :class:`SolverConfig` is a frozen, validated value: its option names are checked against
the CasADi 3.8 plugin when it is constructed (an unknown name raises
:class:`~ocp.errors.SolverOptionError` naming it), so a typo fails at the call site rather
than deep inside a solve. Build one with the factories::

    SolverConfig.ipopt(options={"max_iter": 200})          # default solver, MUMPS
    SolverConfig.fatrop()                                  # structure detection 'auto'
    SolverConfig.sqp(qpsol=QpSolver.HPIPM)                 # sqpmethod + structured QP
    QpConfig.hpipm({"iter_max": 40})                       # a QP solver on its own (RTI)

``options`` are the solver's own options (IPOPT's ``tol``, fatrop's ``mu_init``,
sqpmethod's ``max_iter``); ``plugin_options`` are CasADi's ``nlpsol`` options common to
every plugin (``print_time``, ``bound_consistency``, ...). Defaults are quiet and tight
(IPOPT: ``print_level 0``, ``tol 1e-8``, ``sb yes``, MUMPS; ``print_time False``).

Why these choices (see ``docs/performance-notes.md`` of the project's shared notes): the NLP
is built once in SX and solved many times; fatrop and HPIPM exploit the stage structure
that :mod:`ocp.transcription` lays out (variables and constraints in stage order, the gap
``x_{k+1} - F(x_k, u_k)`` first in each stage); qpOASES is dense-active-set and becomes
unusable for N >= 40, so it is offered only for small problems.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache
from typing import Any

import casadi as ca

from ocp.errors import SolverOptionError


class SolverKind(Enum):
    """NLP solver plugin (CasADi ``nlpsol`` plugin name as value)."""

    IPOPT = "ipopt"
    FATROP = "fatrop"
    SQP = "sqpmethod"


class QpSolver(Enum):
    """QP solver (CasADi ``conic`` plugin name as value) used by :attr:`SolverKind.SQP`."""

    HPIPM = "hpipm"
    QPOASES = "qpoases"
    OSQP = "osqp"
    QRQP = "qrqp"


#: IPOPT defaults: quiet, tight, MUMPS (the only linear solver shipped with CasADi wheels).
IPOPT_DEFAULTS: Mapping[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-8,
    "linear_solver": "mumps",
}

#: fatrop defaults: quiet, same tolerance as IPOPT.
FATROP_DEFAULTS: Mapping[str, Any] = {"print_level": 0, "tol": 1e-8}

#: sqpmethod defaults: quiet, exact Hessian, converged to the same tolerances.
SQP_DEFAULTS: Mapping[str, Any] = {
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "max_iter": 50,
    "tol_pr": 1e-8,
    "tol_du": 1e-8,
}

#: Quiet defaults for each QP solver (inside ``qpsol_options``).
#: HPIPM: ``error_on_fail`` off because HPIPM reports "max iterations" on QPs without any
#: inequality (its complementarity measure is undefined) although the step it returns is
#: exact; sqpmethod's own convergence test decides success.
QP_DEFAULTS: Mapping[QpSolver, Mapping[str, Any]] = {
    QpSolver.HPIPM: {"error_on_fail": False},
    QpSolver.QPOASES: {"printLevel": "none"},
    QpSolver.OSQP: {"osqp": {"verbose": False}},
    QpSolver.QRQP: {"print_iter": False, "print_header": False},
}

#: Options of HPIPM's own dictionary (casadi 3.8 ``hpipm_interface.cpp``); the interface
#: rejects any other name without saying which, so they are checked here.
HPIPM_OPTIONS = frozenset(
    {
        "mode", "mu0", "alpha_min", "res_g_max", "res_b_max", "res_d_max", "res_m_max",
        "iter_max", "stat_max", "pred_corr", "cond_pred_corr", "itref_pred_max",
        "itref_corr_max", "reg_prim", "lq_fact", "lam_min", "t_min", "warm_start",
        "abs_form", "comp_dual_sol", "comp_res_exit",
    }
)  # fmt: skip

#: Plugin-level defaults common to every solver.
PLUGIN_DEFAULTS: Mapping[str, Any] = {"print_time": False}

_UNKNOWN_PATTERNS = (
    re.compile(r"Unknown option: (\S+)"),
    re.compile(r"No such IPOPT option: (\S+)"),
    re.compile(r"Fatrop option not supported: (\S+)"),
    re.compile(r"Not recognised"),
    re.compile(r"Unknown option\."),
    re.compile(r"type mismatch"),
    re.compile(r"Unknown option for structure_detection"),
)


def _merge(base: Mapping[str, Any], extra: Mapping[str, Any] | None) -> dict[str, Any]:
    out = dict(base)
    for key, value in (extra or {}).items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _freeze(value: Any) -> Any:
    if isinstance(value, Mapping):
        return tuple(sorted((k, _freeze(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


@dataclass(frozen=True)
class SolverConfig:
    """Which NLP solver to use and how; validated against the CasADi plugin on construction.

    Attributes:
        kind: the NLP solver plugin.
        options: the solver's own options (IPOPT / fatrop / sqpmethod names), merged over
            the module defaults by the factories.
        plugin_options: CasADi ``nlpsol`` options shared by all plugins (``print_time``,
            ``bound_consistency``, ``calc_lam_p`` ...).
        qpsol: QP solver for :attr:`SolverKind.SQP` (``None`` otherwise).
        qpsol_options: options of that QP solver (its CasADi ``conic`` options).
        jit: just-in-time compile the NLP functions with the system C compiler. Costs
            seconds to minutes of build time; keep off in tests.
        jit_flags: compiler flags when ``jit`` is on.
    """

    kind: SolverKind = SolverKind.IPOPT
    options: Mapping[str, Any] = field(default_factory=lambda: dict(IPOPT_DEFAULTS))
    plugin_options: Mapping[str, Any] = field(default_factory=lambda: dict(PLUGIN_DEFAULTS))
    qpsol: QpSolver | None = None
    qpsol_options: Mapping[str, Any] = field(default_factory=dict)
    jit: bool = False
    jit_flags: tuple[str, ...] = ("-O2",)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, SolverKind):
            raise SolverOptionError(
                f"kind = {self.kind!r} is not a SolverKind; use one of "
                f"{[k.name for k in SolverKind]} (e.g. SolverKind.IPOPT)"
            )
        if self.kind is SolverKind.SQP:
            if not isinstance(self.qpsol, QpSolver):
                raise SolverOptionError(
                    f"qpsol = {self.qpsol!r}: SolverKind.SQP needs a QpSolver, one of "
                    f"{[q.name for q in QpSolver]} (QpSolver.HPIPM is the fast structured one)"
                )
        elif self.qpsol is not None:
            raise SolverOptionError(
                f"qpsol = {self.qpsol!r} is only used with SolverKind.SQP, not {self.kind.name}"
            )
        for label, opts in (
            ("options", self.options),
            ("plugin_options", self.plugin_options),
            ("qpsol_options", self.qpsol_options),
        ):
            if not isinstance(opts, Mapping):
                raise SolverOptionError(f"{label} must be a mapping, got {type(opts).__name__}")
        for reserved in ("ipopt", "fatrop", "qpsol", "qpsol_options", "structure_detection"):
            if reserved in self.plugin_options:
                raise SolverOptionError(
                    f"plugin_options['{reserved}'] is set by SolverConfig itself; pass the "
                    f"solver's own options as `options=` (and the QP solver as `qpsol=`)"
                )
        if self.qpsol is QpSolver.HPIPM:
            unknown = set(dict(self.qpsol_options).get("hpipm", {})) - HPIPM_OPTIONS
            if unknown:
                raise SolverOptionError(
                    f"unknown HPIPM option(s) {sorted(unknown)} in qpsol_options['hpipm']; "
                    f"valid: {sorted(HPIPM_OPTIONS)}"
                )
        _validate_cached(self._key())

    # ----------------------------------------------------------------- factories
    @classmethod
    def ipopt(
        cls,
        options: Mapping[str, Any] | None = None,
        *,
        plugin_options: Mapping[str, Any] | None = None,
        jit: bool = False,
    ) -> SolverConfig:
        """IPOPT (interior point, MUMPS) with :data:`IPOPT_DEFAULTS` overridden by ``options``."""
        return cls(
            kind=SolverKind.IPOPT,
            options=_merge(IPOPT_DEFAULTS, options),
            plugin_options=_merge(PLUGIN_DEFAULTS, plugin_options),
            jit=jit,
        )

    @classmethod
    def fatrop(
        cls,
        options: Mapping[str, Any] | None = None,
        *,
        plugin_options: Mapping[str, Any] | None = None,
        jit: bool = False,
    ) -> SolverConfig:
        """fatrop (structure-exploiting interior point) with automatic structure detection.

        The transcription orders the NLP per stage and sets the ``equality`` flags that
        CasADi 3.8's ``structure_detection='auto'`` requires.
        """
        return cls(
            kind=SolverKind.FATROP,
            options=_merge(FATROP_DEFAULTS, options),
            plugin_options=_merge(PLUGIN_DEFAULTS, plugin_options),
            jit=jit,
        )

    @classmethod
    def sqp(
        cls,
        qpsol: QpSolver = QpSolver.HPIPM,
        options: Mapping[str, Any] | None = None,
        *,
        qpsol_options: Mapping[str, Any] | None = None,
        plugin_options: Mapping[str, Any] | None = None,
        jit: bool = False,
    ) -> SolverConfig:
        """CasADi ``sqpmethod`` with the given QP solver (HPIPM by default).

        HPIPM detects the stage structure from the constraint Jacobian. qpOASES is dense
        and only suitable for small problems (orders of magnitude slower at N >= 40).
        """
        return cls(
            kind=SolverKind.SQP,
            options=_merge(SQP_DEFAULTS, options),
            plugin_options=_merge(PLUGIN_DEFAULTS, plugin_options),
            qpsol=qpsol,
            qpsol_options=_merge(QP_DEFAULTS.get(qpsol, {}), qpsol_options),
            jit=jit,
        )

    # ----------------------------------------------------------------- assembly
    @property
    def plugin(self) -> str:
        """CasADi plugin name passed to ``casadi.nlpsol``."""
        return self.kind.value

    def nlpsol_options(self, equality: list[bool] | None = None) -> dict[str, Any]:
        """The full option dict for ``casadi.nlpsol``.

        ``equality`` (one flag per constraint row, ``lbg == ubg``) is needed by fatrop's
        structure detection; the transcription passes it.
        """
        opts: dict[str, Any] = {k: _plain(v) for k, v in self.plugin_options.items()}
        own = {k: _plain(v) for k, v in self.options.items()}
        if self.kind is SolverKind.IPOPT:
            opts["ipopt"] = own
        elif self.kind is SolverKind.FATROP:
            opts["fatrop"] = own
            opts["structure_detection"] = "auto" if equality is not None else "none"
            if equality is not None:
                opts["equality"] = [bool(e) for e in equality]
        else:
            opts.update(own)
            opts["qpsol"] = self.qpsol.value if self.qpsol else "qrqp"
            opts["qpsol_options"] = {k: _plain(v) for k, v in self.qpsol_options.items()}
        if self.jit:
            opts["jit"] = True
            opts["compiler"] = "shell"
            opts["jit_options"] = {"flags": list(self.jit_flags), "verbose": False}
        return opts

    def warm_variant(self) -> SolverConfig:
        """The same configuration tuned for a start from a previous primal-dual solution.

        For IPOPT this sets ``warm_start_init_point`` and small bound pushes and a small
        initial barrier (so the multipliers given are actually used); the other solvers take
        the initial multipliers as given and need no change.
        """
        if self.kind is not SolverKind.IPOPT:
            return self
        warm = {
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-9,
            "warm_start_bound_frac": 1e-9,
            "warm_start_slack_bound_push": 1e-9,
            "warm_start_slack_bound_frac": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-6,
        }
        return SolverConfig(
            kind=self.kind,
            options=_merge(warm, self.options),
            plugin_options=self.plugin_options,
            jit=self.jit,
            jit_flags=self.jit_flags,
        )

    def _key(self) -> tuple[Any, ...]:
        return (
            self.kind,
            _freeze(self.options),
            _freeze(self.plugin_options),
            self.qpsol,
            _freeze(self.qpsol_options),
        )


def _plain(value: Any) -> Any:
    """Convert frozen/Mapping values to plain dicts CasADi accepts."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


@lru_cache(maxsize=64)
def _validate_cached(key: tuple[Any, ...]) -> None:
    kind, options, plugin_options, qpsol, qpsol_options = key
    cfg_opts: dict[str, Any] = _plain(dict(plugin_options))
    own = _plain(dict(options))
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": ca.sumsqr(x), "g": x[0] + x[1]}
    if kind is SolverKind.IPOPT:
        cfg_opts["ipopt"] = own
    elif kind is SolverKind.FATROP:
        cfg_opts["fatrop"] = own
        cfg_opts["structure_detection"] = "none"
    else:
        cfg_opts.update(own)
        cfg_opts["qpsol"] = qpsol.value
        cfg_opts["qpsol_options"] = _plain(dict(qpsol_options))
    try:
        solver = ca.nlpsol("option_check", kind.value, nlp, cfg_opts)
        if kind is SolverKind.FATROP:
            # fatrop checks its own option names only when it solves.
            solver(x0=[1.0, 1.0], lbg=1.0, ubg=1.0)
    except RuntimeError as exc:
        _raise_if_option_error(exc, kind, qpsol)


def _raise_if_option_error(exc: RuntimeError, kind: SolverKind, qpsol: QpSolver | None) -> None:
    text = str(exc)
    for pattern in _UNKNOWN_PATTERNS:
        match = pattern.search(text)
        if match:
            name = match.group(1) if match.groups() else "(see message)"
            where = kind.value + (f" + {qpsol.value}" if qpsol else "")
            hint = _suggestions(text)
            raise SolverOptionError(
                f"solver option {name!r} is not accepted by {where}: "
                f"{match.group(0)}.{hint} Check the option's name and type in the "
                f"plugin's documentation (casadi.doc_nlpsol('{kind.value}'))."
            ) from exc
    # Any other failure of the tiny check problem is not an option problem: the real
    # build reports it with full context.


def _suggestions(text: str) -> str:
    names = re.findall(r'> "(\w+)"', text)
    if not names:
        return ""
    return " Did you mean one of " + ", ".join(names[:5]) + "?"


@dataclass(frozen=True)
class QpConfig:
    """A QP solver on its own (CasADi ``conic``), e.g. the QP of a real-time iteration;
    validated on construction like the QP of :meth:`SolverConfig.sqp` (an unknown option
    name raises :class:`~ocp.errors.SolverOptionError`).

    Attributes:
        solver: the QP solver plugin.
        options: its CasADi ``conic`` options, as for ``SolverConfig.qpsol_options`` (for
            HPIPM its own options sit under ``"hpipm"`` and are checked by name).
    """

    solver: QpSolver = QpSolver.HPIPM
    options: Mapping[str, Any] = field(default_factory=lambda: dict(QP_DEFAULTS[QpSolver.HPIPM]))

    def __post_init__(self) -> None:
        if not isinstance(self.solver, QpSolver):
            raise SolverOptionError(
                f"solver = {self.solver!r} is not a QpSolver; use one of "
                f"{[q.name for q in QpSolver]} (e.g. QpSolver.HPIPM)"
            )
        if not isinstance(self.options, Mapping):
            raise SolverOptionError(
                f"options must be a mapping, got {type(self.options).__name__}"
            )
        # the same check as the QP of an sqpmethod (a structured test problem: HPIPM
        # cannot be built on a problem without stages)
        SolverConfig(kind=SolverKind.SQP, options=dict(SQP_DEFAULTS), qpsol=self.solver,
                     qpsol_options=self.options)  # fmt: skip

    @classmethod
    def hpipm(cls, options: Mapping[str, Any] | None = None) -> QpConfig:
        """HPIPM with its own ``options`` (``mode``, ``iter_max``, ``res_g_max`` ...)."""
        own = {"hpipm": dict(options or {})}
        return cls(QpSolver.HPIPM, _merge(QP_DEFAULTS[QpSolver.HPIPM], own))

    def conic_options(self) -> dict[str, Any]:
        """The option dict for ``casadi.conic``."""
        return {k: _plain(v) for k, v in self.options.items()}


__all__ = [
    "FATROP_DEFAULTS",
    "IPOPT_DEFAULTS",
    "QpConfig",
    "QpSolver",
    "SQP_DEFAULTS",
    "SolverConfig",
    "SolverKind",
]
