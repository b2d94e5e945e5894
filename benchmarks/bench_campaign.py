"""Campaign throughput: local process pool with 1 and 2 workers, and the Dask overhead.

Run: ``python benchmarks/bench_campaign.py [--small 20] [--large 60] [--no-dask]``. The job is
the demo closed loop of ``guidance.apps.campaign.demo`` (PD regulation of a 6-DOF rigid body,
thesis eqs. 1-6, 80 CVODES sample-and-hold intervals, about 20-30 ms of compute), run as a
whole campaign (``run_campaign``: persistence of every run, no plots) into a temporary
folder. Each back end runs two campaign sizes; the slope ``(T_large - T_small) / (N_large
- N_small)`` is the cost per run in steady state and the intercept is the fixed start-up
(spawning workers, importing CasADi, starting a Dask cluster). The serial in-process
executor gives the reference compute cost per run. Prints runs per minute (with and
without start-up), and the Dask overhead per run relative to the local pool with the same
number of worker processes.

On a shared machine the timings move with the load of the other processes; compare ratios
measured in one run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from guidance.apps.campaign import Executor, SerialExecutor, run_campaign
from guidance.apps.campaign.demo import PDRegulationRun, demo_spec
from guidance.apps.campaign.executor import DaskExecutor, LocalPoolExecutor


def _timed(make: Callable[[], Executor], n: int, root: Path, tag: str) -> tuple[float, float]:
    """(wall time of the campaign [s], mean compute time of a run in its worker [s])."""
    t0 = time.perf_counter()
    with make() as ex:
        s = run_campaign(
            demo_spec(99),
            PDRegulationRun(),
            root / tag,
            n,
            executor=ex,
            progress=False,
            plots=False,
        )
    dt = time.perf_counter() - t0
    if s.completed != n:
        raise RuntimeError(f"{tag}: {s.completed}/{n} runs finished")
    return dt, s.compute_time_s / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=20, help="runs of the small campaign")
    ap.add_argument("--large", type=int, default=60, help="runs of the large campaign")
    ap.add_argument("--repeat", type=int, default=2, help="campaigns per size (best is kept)")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask back end")
    args = ap.parse_args()
    n1, n2 = args.small, args.large
    if not 0 < n1 < n2:
        raise SystemExit("need 0 < --small < --large")

    backends: dict[str, Callable[[], Executor]] = {
        "serial (in process)": SerialExecutor,
        "local pool, 1 worker": lambda: LocalPoolExecutor(1),
        "local pool, 2 workers": lambda: LocalPoolExecutor(2),
    }
    if not args.no_dask:
        try:
            import distributed  # noqa: F401
        except ImportError:
            print("distributed not installed: Dask back end skipped")
        else:
            backends["Dask LocalCluster, 2 procs"] = lambda: DaskExecutor.local(2)

    print(f"campaign throughput, demo PD-regulation run, {os.cpu_count()} cores, N = {n1}, {n2}")
    res: dict[str, tuple[float, float, float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        root = Path(tmp)
        for k, (name, make) in enumerate(backends.items()):
            t1 = min(_timed(make, n1, root, f"{k}a{j}")[0] for j in range(args.repeat))
            best = min(_timed(make, n2, root, f"{k}b{j}") for j in range(args.repeat))
            t2, compute = best
            per_run = max((t2 - t1) / (n2 - n1), 1e-9)
            res[name] = (per_run, t1 - n1 * per_run, t2, compute)
    w = max(len(n) for n in res)
    print(
        f"{'back end':<{w}}  {'wall ms/run':>11}  {'worker ms/run':>13}  {'start-up s':>10}  "
        f"{'runs/min':>9}  {'runs/min incl. start':>20}"
    )
    for name, (per_run, startup, t2, compute) in res.items():
        print(
            f"{name:<{w}}  {1e3 * per_run:11.1f}  {1e3 * compute:13.1f}  {startup:10.2f}  "
            f"{60.0 / per_run:9.0f}  {60.0 * n2 / t2:20.0f}"
        )
    base = res["serial (in process)"][0]
    l1, l2 = res["local pool, 1 worker"][0], res["local pool, 2 workers"][0]
    print(f"speed-up 2 workers vs 1: {l1 / l2:.2f}x; 1-worker pool vs in process: {l1 / base:.2f}x")
    dask = res.get("Dask LocalCluster, 2 procs")
    if dask is not None:
        print(
            f"Dask overhead per run vs local pool (2 workers): {1e3 * (dask[0] - l2):+.1f} ms "
            f"({dask[0] / l2:.2f}x); extra start-up "
            f"{dask[1] - res['local pool, 2 workers'][1]:+.2f} s"
        )


if __name__ == "__main__":  # the guard is required: spawned workers import this module
    main()
