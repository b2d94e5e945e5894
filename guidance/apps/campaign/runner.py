"""Run a campaign end to end: folder, executor, progress, persistence, summary, plots.

:func:`run_campaign` is what ``arpo campaign`` calls. It is idempotent: calling it again
with the same spec and folder resumes (finished runs are skipped), and asking for more
runs extends the campaign (run indices and parameters of the first runs do not change).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from guidance.apps.campaign.dispersion import CampaignSpec, RunParams
from guidance.apps.campaign.executor import (
    CampaignError,
    DaskExecutor,
    Executor,
    LocalPoolExecutor,
    RunFunction,
    RunOutcome,
    check_picklable,
)
from guidance.apps.campaign.store import MANIFEST_NAME, CampaignStore, read_rows
from guidance.apps.campaign.summary import CampaignSummary, summarize_rows, write_tables

__all__ = ["ProgressPrinter", "make_executor", "run_campaign", "summarize_campaign"]


def _fmt_duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")


class ProgressPrinter:
    """Line-based progress on a stream (stderr): done/total, ok, failed, running, rate, ETA.

    On a terminal the line is redrawn in place (at most 5 times a second); otherwise a new
    line is printed at most every ``interval_s`` seconds, and always at the end.
    """

    def __init__(
        self,
        total: int,
        already_done: int = 0,
        stream: IO[str] | None = None,
        interval_s: float | None = None,
        label: str = "campaign",
    ) -> None:
        self.total = total
        self.done = already_done
        self.ok = 0
        self.failed = 0
        self.running = 0
        self.queued = 0
        self.workers: int | None = None
        self._before = already_done
        self._stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self._interval = interval_s if interval_s is not None else (0.2 if self._tty else 5.0)
        self._t0 = time.monotonic()
        self._last = -math.inf
        self._label = label

    def line(self) -> str:
        """The current progress text."""
        elapsed = time.monotonic() - self._t0
        new = self.done - self._before
        rate = new / elapsed * 60.0 if elapsed > 0 and new else math.nan
        eta = (self.total - self.done) * elapsed / new if new else math.inf
        pct = 100.0 * self.done / self.total if self.total else 100.0
        rate_txt = f"{rate:.1f} runs/min" if math.isfinite(rate) else "- runs/min"
        return (
            f"[{self._label}] {self.done}/{self.total} ({pct:.0f}%) ok {self.ok} failed "
            f"{self.failed} running {self.running}"
            + (f" queued {self.queued}" if self.queued else "")
            + f" | {rate_txt} | elapsed "
            f"{_fmt_duration(elapsed)} ETA {_fmt_duration(eta)}"
        )

    def update(self, outcome: RunOutcome | None = None, running: int | None = None) -> None:
        """Count one finished run (if given) and maybe print."""
        if outcome is not None:
            self.done += 1
            if outcome.status == "ok":
                self.ok += 1
            else:
                self.failed += 1
        if running is not None:
            # submitted ahead of the workers is not running: at most one run per worker
            cap = running if self.workers is None else min(running, self.workers)
            self.running, self.queued = cap, running - cap
        now = time.monotonic()
        if now - self._last >= self._interval:
            self._emit()
            self._last = now

    def restart_clock(self) -> None:
        """Measure rate and ETA from now (e.g. once the workers are up)."""
        self._t0 = time.monotonic()

    def message(self, text: str) -> None:
        """Print a line of text (ends a redrawn progress line first)."""
        if self._tty:
            self._stream.write("\n")
        self._stream.write(f"[{self._label}] {text}\n")
        self._stream.flush()

    def _emit(self) -> None:
        if self._tty:
            self._stream.write("\r\x1b[K" + self.line())
        else:
            self._stream.write(self.line() + "\n")
        self._stream.flush()

    def close(self) -> None:
        """Print the final line."""
        self._emit()
        if self._tty:
            self._stream.write("\n")
        self._stream.flush()


def make_executor(
    workers: int | None = None, scheduler: str | None = None, dask_local: bool = False
) -> Executor:
    """The executor the CLI options ask for: a Dask cluster at ``scheduler``, a Dask
    ``LocalCluster`` of ``workers`` (``dask_local``), or the local process pool (default)."""
    if scheduler is not None and dask_local:
        raise CampaignError("give either a Dask scheduler address or --dask-local, not both")
    if scheduler is not None:
        if workers is not None:
            raise CampaignError(
                "--workers does not apply to an existing Dask scheduler (its workers are set "
                "when the cluster is started)"
            )
        return DaskExecutor(scheduler)
    if dask_local:
        return DaskExecutor.local(workers)
    return LocalPoolExecutor(workers)


def run_campaign(
    spec: CampaignSpec,
    run_fn: RunFunction,
    out_dir: str | os.PathLike[str],
    runs: int,
    workers: int | None = None,
    scheduler: str | None = None,
    dask_local: bool = False,
    progress: bool = True,
    *,
    retry_failed: bool = False,
    plots: bool = True,
    executor: Executor | None = None,
    progress_stream: IO[str] | None = None,
) -> CampaignSummary:
    """Run (or resume) the campaign ``spec`` with ``runs`` replicates per sweep point.

    Args:
        spec: what varies (dispersions, sweep, seed).
        run_fn: ``run_fn(RunParams) -> RunResult``, picklable (see
            ``guidance.apps.campaign.executor``: build CasADi objects inside the run).
        out_dir: campaign folder, created or resumed (``guidance.apps.campaign.store``).
        runs: replicates per sweep point ``R``; the campaign has ``R P`` runs.
        workers: local processes (default: cores), or Dask LocalCluster workers.
        scheduler: address of a Dask scheduler to run on instead.
        dask_local: start a Dask ``LocalCluster`` of ``workers`` processes.
        progress: print progress lines on stderr.
        retry_failed: redo runs recorded as failed (default: keep them).
        plots: write the PNG plots.
        executor: an executor to use instead of the three options above (not closed here).
        progress_stream: where progress goes (default ``sys.stderr``).

    Returns:
        The summary of runs ``0 .. R P - 1`` (``summary.csv``, ``stats.csv``,
        ``summary.json`` and the plots are written to ``out_dir``).

    Raises:
        CampaignError: the folder holds another campaign, is in use, the back end is
            unavailable, or ``run_fn`` cannot be pickled.
        KeyboardInterrupt: after recording every run that finished (rerun to resume).
    """
    total = spec.total_runs(runs)
    own = executor is None
    if own and scheduler is None and not dask_local:
        check_picklable(run_fn)
    info: dict[str, Any] = {"runs_per_point": runs, "total_runs": total}
    store = CampaignStore.open(out_dir, spec, run_fn, info)
    printer: ProgressPrinter | None = None
    try:
        if store.repaired and progress:
            for msg in store.repaired:
                ProgressPrinter(total, stream=progress_stream).message(f"resume: {msg}")
        if retry_failed:
            store.forget(r for r, e in store.entries.items() if e.status != "ok")
        pending = [i for i in range(total) if i not in store.entries]
        if progress:
            printer = ProgressPrinter(
                total, total - len(pending), stream=progress_stream, label=spec.name
            )
            if len(pending) < total:
                printer.message(f"resuming: {total - len(pending)} of {total} runs already done")
        if pending:
            ex = executor if executor is not None else make_executor(workers, scheduler, dask_local)
            try:
                if printer is not None:
                    printer.message(f"running {len(pending)} runs on {ex.describe()}")
                    printer.workers = ex.workers
                    printer.restart_clock()

                def tasks() -> Iterator[RunParams]:
                    for i in pending:
                        yield spec.run_params(i)

                for outcome in ex.map_unordered(run_fn, tasks()):
                    store.record(outcome)
                    if printer is not None:
                        printer.update(outcome, ex.running)
            except KeyboardInterrupt:
                if printer is not None:
                    printer.message(
                        f"interrupted: {len(store.entries)} runs recorded in {store.root}; "
                        "run the same command again to resume"
                    )
                raise
            finally:
                if own:
                    ex.close()
        if printer is not None:
            printer.close()
        return _finish(store.root, spec, total, store.rows(range(total)), plots)
    finally:
        store.close()


def _finish(
    root: Path, spec: CampaignSpec, total: int, rows: list[dict[str, Any]], plots: bool
) -> CampaignSummary:
    summary = summarize_rows(
        rows, total, sweep_keys=spec.sweep.keys, name=spec.name, n_points=spec.n_points
    )
    write_tables(summary, rows, root, param_keys=[*spec.sweep.keys, *sorted(spec.parameters)])
    if plots:
        from guidance.apps.campaign.plots import plot_campaign

        plot_campaign(summary, rows, root / "plots")
    return summary


def summarize_campaign(out_dir: str | os.PathLike[str], plots: bool = True) -> CampaignSummary:
    """Summarise a campaign folder again (tables and plots), without running anything.

    Uses the spec and the run count of the folder's manifest (last start).
    """
    import json

    root = Path(out_dir)
    try:
        manifest = json.loads((root / MANIFEST_NAME).read_text(encoding="utf-8"))
        d = manifest["spec"]
        spec = CampaignSpec(
            seed=d["seed"],
            parameters=d["parameters"],
            sweep=d["sweep"],
            common_random_numbers=d["common_random_numbers"],
            name=d["name"],
            context=d["context"],
        )
        runs = int(manifest["history"][-1]["runs_per_point"])
    except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
        raise CampaignError(f"{root}: not a campaign folder ({exc})") from exc
    total = spec.total_runs(runs)
    rows = [r for r in read_rows(root) if int(r["run"]) < total]
    return _finish(root, spec, total, rows, plots)
