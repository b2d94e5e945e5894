"""Solver warnings go to the run's log file, one summary line to the console
(guidance.apps.solve.solver_log).

The warnings are real: an IPOPT solve of a one-variable NLP whose constraint ``sqrt(x)`` is
NaN at the start ``x0 = -1`` makes CasADi print ``nlp_g failed: NaN detected`` from C++
on file descriptor 2, which a ``sys.stderr`` redirect would not catch.
"""

from __future__ import annotations

import os
from pathlib import Path

import casadi as ca
import pytest

from guidance.apps.solve.solver_log import SolverLog, capture_solver_output


def _nan_solve() -> None:
    x = ca.SX.sym("x")
    solver = ca.nlpsol("nan_nlp", "ipopt", {"x": x, "f": (x - 4.0) ** 2, "g": ca.sqrt(x)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 5,
                        "ipopt.sb": "yes"})  # fmt: skip
    solver(x0=-1.0, lbg=0.0, ubg=10.0)


def test_casadi_warnings_are_counted_and_written_not_printed(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    log = SolverLog(tmp_path / "solver.log")
    with capture_solver_output(log, "solve"):
        _nan_solve()
        os.write(2, b"plain line from C\n")  # not a warning: passed on
    cap = capfd.readouterr()
    assert "NaN detected" not in cap.err and "WARNING" not in cap.err
    assert cap.err.strip() == "plain line from C"
    assert log.warnings >= 1
    assert log.warnings == sum("WARNING" in ln for ln in log.lines)
    path = log.write()
    assert path == tmp_path / "solver.log"
    text = path.read_text().splitlines()
    assert len(text) == len(log.lines) == log.warnings + 1
    assert all(ln.startswith("[solve] ") for ln in text)
    assert any("NaN detected for output g" in ln for ln in text)
    plural = "s" if log.warnings > 1 else ""
    assert log.summary() == f"{log.warnings} solver warning{plural}, see {path}"
    entry = log.as_dict()
    assert entry == {"warnings": log.warnings, "lines": log.warnings + 1, "file": "solver.log"}
    assert all(type(entry[k]) is int for k in ("warnings", "lines"))


def test_nothing_captured_writes_no_file(tmp_path: Path) -> None:
    log = SolverLog(tmp_path / "solver.log")
    with capture_solver_output(log, "build"):
        pass
    assert log.write() is None and not (tmp_path / "solver.log").exists()
    assert log.summary() is None
    assert log.as_dict() == {"warnings": 0, "lines": 0, "file": None}
