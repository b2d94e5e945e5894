"""Build versus load of a scenario's NLP solver: is a serialised solver worth caching?

Run: ``python benchmarks/bench_build_cache.py [scenarios/min_time_slew.toml ...]``.

For each scenario's NLP(s) (the shipped slew and CW transfer by default; the docking
scenario takes ~2 min) it times, in one process: the Python graph construction of the
transcription, ``casadi.nlpsol`` (the derivative generation), ``Function.serialize`` and
``Function.deserialize`` of the solver, and the instructions of its functions. Printed:
seconds, the ratio load / nlpsol (what a cache hit would replace) and the measured
deserialisation cost per instruction, which :data:`ocp.nlp_cache.LOAD_S_PER_INSTRUCTION`
estimates (a solver is cached only when its load would take less than
:data:`ocp.nlp_cache.STORE_IF_LOAD_BELOW` of its ``nlpsol``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as ca

import ocp.transcription as tr
from guidance.apps.solve.pipeline import build_problem
from guidance.scenario import load_scenario
from ocp.cache import caching
from ocp.nlp_cache import derivative_instructions

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [ROOT / "scenarios" / "min_time_slew.toml", ROOT / "scenarios" / "cw_transfer.toml"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path, default=DEFAULT)
    args = ap.parse_args()
    graph: dict[int, float] = {}
    original = tr.TranscribedOcp._build_nlp

    def timed(self: tr.TranscribedOcp) -> None:
        t0 = time.perf_counter()
        original(self)
        graph[id(self)] = time.perf_counter() - t0

    tr.TranscribedOcp._build_nlp = timed  # type: ignore[method-assign]
    print(f"{'NLP':<24} {'graph s':>8} {'nlpsol s':>9} {'M instr':>8} {'MB':>6} "
          f"{'save s':>7} {'load s':>7} {'load/nlpsol':>11} {'us/instr':>9}")  # fmt: skip
    for path in args.scenarios:
        with caching(False):
            problem = build_problem(load_scenario(path))
        for nlp in (problem.nlp, getattr(problem, "homotopy_nlp", None)):
            if nlp is None:
                continue
            solver = nlp._solver
            n = derivative_instructions(solver)
            t0 = time.perf_counter()
            text = solver.serialize()
            save = time.perf_counter() - t0
            t0 = time.perf_counter()
            ca.Function.deserialize(text)
            load = time.perf_counter() - t0
            g, build = graph[id(nlp)], nlp.build_report.seconds
            print(f"{solver.name():<24} {g:8.2f} {nlp.build_report.seconds:9.2f} {n / 1e6:8.2f} "
                  f"{len(text) / 1e6:6.0f} {save:7.2f} {load:7.2f} {load / build:11.2f} "
                  f"{1e6 * load / n:9.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
