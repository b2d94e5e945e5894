"""Solver configuration: defaults, pass-through, and unknown options rejected by name.

Option names are checked against the CasADi 3.8 plugins (nlpsol 'ipopt', 'fatrop',
'sqpmethod' and conic 'hpipm', 'osqp', ...) when the SolverConfig is built.
"""

from __future__ import annotations

import pytest

from ocp.errors import SolverOptionError
from ocp.solvers import IPOPT_DEFAULTS, QpSolver, SolverConfig, SolverKind


def test_ipopt_defaults_are_quiet_and_tight() -> None:
    """IPOPT default: MUMPS, print_level 0, tol 1e-8, sb yes, print_time False."""
    opts = SolverConfig.ipopt().nlpsol_options()
    assert opts["ipopt"]["linear_solver"] == "mumps"
    assert opts["ipopt"]["print_level"] == 0
    assert opts["ipopt"]["tol"] == 1e-8
    assert opts["ipopt"]["sb"] == "yes"
    assert opts["print_time"] is False
    assert SolverConfig().kind is SolverKind.IPOPT
    assert dict(SolverConfig().options) == dict(IPOPT_DEFAULTS)


def test_options_pass_through_and_merge() -> None:
    """User options override defaults and reach the plugin's dictionary."""
    cfg = SolverConfig.ipopt({"max_iter": 7, "tol": 1e-10}, plugin_options={"print_time": True})
    opts = cfg.nlpsol_options()
    assert opts["ipopt"]["max_iter"] == 7 and opts["ipopt"]["tol"] == 1e-10
    assert opts["ipopt"]["print_level"] == 0
    assert opts["print_time"] is True
    fat = SolverConfig.fatrop({"max_iter": 30}).nlpsol_options([True, False])
    assert fat["structure_detection"] == "auto" and fat["equality"] == [True, False]
    assert fat["fatrop"]["max_iter"] == 30
    sqp = SolverConfig.sqp(QpSolver.HPIPM, {"max_iter": 3}).nlpsol_options()
    assert sqp["qpsol"] == "hpipm" and sqp["max_iter"] == 3


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: SolverConfig.ipopt({"max_iterations": 10}), "max_iterations"),
        (lambda: SolverConfig.ipopt(plugin_options={"print_tiem": False}), "print_tiem"),
        (lambda: SolverConfig.fatrop({"warm_start_init_point": True}), "warm_start_init_point"),
        (lambda: SolverConfig.sqp(QpSolver.HPIPM, {"max_iterations": 5}), "max_iterations"),
        (lambda: SolverConfig.sqp(QpSolver.HPIPM, qpsol_options={"hpipm": {"itermax": 5}}),
         "itermax"),
        (lambda: SolverConfig.sqp(QpSolver.QRQP, qpsol_options={"print_iterations": False}),
         "print_iterations"),
    ],
    ids=["ipopt", "nlpsol-common", "fatrop", "sqpmethod", "hpipm", "qrqp"],
)
def test_unknown_option_rejected_by_name(make, name: str) -> None:
    """A misspelt option raises SolverOptionError (a ValueError) naming it."""
    with pytest.raises(SolverOptionError, match=name):
        make()
    with pytest.raises(ValueError):
        make()


def test_inconsistent_configs_rejected() -> None:
    """SQP needs a QP solver; a QP solver needs SQP; reserved plugin options are refused."""
    with pytest.raises(SolverOptionError, match="needs a QpSolver"):
        SolverConfig(kind=SolverKind.SQP, options={})
    with pytest.raises(SolverOptionError, match="only used with SolverKind.SQP"):
        SolverConfig(kind=SolverKind.IPOPT, qpsol=QpSolver.OSQP)
    with pytest.raises(SolverOptionError, match="set by SolverConfig itself"):
        SolverConfig.ipopt(plugin_options={"ipopt": {"tol": 1e-3}})
    with pytest.raises(SolverOptionError, match="not a SolverKind"):
        SolverConfig(kind="ipopt")  # type: ignore[arg-type]


def test_warm_variant_sets_ipopt_warm_start() -> None:
    """The warm-start variant of IPOPT uses the given multipliers; others are unchanged."""
    warm = SolverConfig.ipopt({"max_iter": 9}).warm_variant()
    assert warm.options["warm_start_init_point"] == "yes"
    assert warm.options["max_iter"] == 9
    fat = SolverConfig.fatrop()
    assert fat.warm_variant() is fat
