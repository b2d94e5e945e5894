"""Solver warnings captured into the run's log file instead of flooding the console.

CasADi and IPOPT write their warnings (``CasADi - ... WARNING(...)``, "NaN detected for
output g", restoration messages) from C++ straight to the process's standard error, one
line each: an infeasible docking solve prints hundreds of them. :func:`capture_solver_output`
redirects file descriptor 2 (so the C++ writes are caught too) and ``sys.stderr`` (which
CasADi's Python binding writes its warnings through) into a temporary file for
the duration of a build or solve; afterwards every captured line is appended to the log
file, the lines that are not warnings are passed on to the real standard error, and the
caller prints one summary line (:meth:`SolverLog.summary`).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from guidance.io.atomic import atomic_open

__all__ = ["SOLVER_LOG_NAME", "SolverLog", "capture_solver_output"]

#: Name of the log file in a run folder.
SOLVER_LOG_NAME = "solver.log"
#: A captured line that counts as a solver warning.
_WARNING = re.compile(r"\bWARNING\b|\bWarning\b|\bwarning:")


@dataclass
class SolverLog:
    """What the solver wrote to standard error during the captured phases.

    Attributes:
        path: the log file (``None``: nothing is written to disk).
        lines: every captured line, in order.
        warnings: how many of them are warnings.
    """

    path: Path | None
    lines: list[str] = field(default_factory=list)
    warnings: int = 0

    def summary(self) -> str | None:
        """One console line (``'142 solver warnings, see out/solver.log'``), or ``None``
        when there was no warning."""
        if self.warnings == 0:
            return None
        where = f"see {self.path}" if self.path is not None else "not written to a file"
        return f"{self.warnings} solver warning{'s' if self.warnings != 1 else ''}, {where}"

    def as_dict(self) -> dict[str, object]:
        """Manifest entry: the counts (integers) and the file name (``None`` when nothing
        was captured, so no file is written)."""
        written = self.path is not None and bool(self.lines)
        return {"warnings": int(self.warnings), "lines": int(len(self.lines)),
                "file": self.path.name if written and self.path else None}  # fmt: skip

    def write(self) -> Path | None:
        """Write every captured line to :attr:`path` (atomically); the path, or ``None``
        when there is nothing to write or no path."""
        if self.path is None or not self.lines:
            return None
        with atomic_open(self.path, "w") as fh:
            fh.write("\n".join(self.lines) + "\n")
        return self.path


@contextmanager
def capture_solver_output(log: SolverLog, phase: str) -> Iterator[SolverLog]:
    """Redirect the process's standard error (file descriptor 2) while the block runs;
    append what was written to ``log`` (each line prefixed by ``[phase]``), count the
    warnings, and pass the other lines on to standard error."""
    sys.stderr.flush()
    saved = os.dup(2)
    saved_stream = sys.stderr
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        # CasADi's Python binding writes its messages through sys.stderr, the C++ plugins
        # to the descriptor: both go to the one file (dup'd descriptors share the offset)
        stream = os.fdopen(os.dup(tmp.fileno()), "w", buffering=1, encoding="utf-8",
                           errors="replace")  # fmt: skip
        sys.stderr = stream
        try:
            yield log
        finally:
            stream.flush()
            sys.stderr = saved_stream
            stream.close()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", errors="replace")
            passed = []
            for line in text.splitlines():
                if not line.strip():
                    continue
                log.lines.append(f"[{phase}] {line}")
                if _WARNING.search(line):
                    log.warnings += 1
                else:
                    passed.append(line)
            if passed:
                sys.stderr.write("\n".join(passed) + "\n")
                sys.stderr.flush()
