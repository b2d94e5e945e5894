"""Campaign executors: run many independent jobs, yield each outcome as it finishes.

One interface, three back ends:

- :class:`LocalPoolExecutor` (default): ``concurrent.futures.ProcessPoolExecutor`` with the
  ``spawn`` (default) or ``forkserver`` start method, never ``fork`` (CasADi and threads do
  not survive a fork reliably);
- :class:`DaskExecutor`: a Dask ``distributed`` cluster, an existing scheduler
  (``DaskExecutor("tcp://host:8786")``) or a ``LocalCluster`` it starts itself
  (``DaskExecutor.local(n_workers)``); ``distributed`` is imported only here, lazily;
- :class:`SerialExecutor`: in this process, one run after the other (debugging, tests).

The run function contract. ``run_fn(params: RunParams) -> RunResult`` is sent to the
workers by pickling, so it must be a module-level function, or an instance of a
module-level class (a frozen dataclass holding the run's configuration is the natural
choice). CasADi ``Function``/``Opti`` objects cannot be pickled: the run function builds
its models, integrators and solvers *inside* the worker, on each call (or caches them in a
module-level dictionary of that worker process). For a remote Dask cluster the project must
be importable on the workers (same version installed there). A *script* that starts a
local pool must guard its entry point with ``if __name__ == "__main__":`` (spawned workers
import the main module; without the guard each would start a campaign of its own).

A run that raises is not an error of the campaign: :func:`execute_run` turns the exception
into a failed :class:`RunOutcome` (type, message, traceback summary) in the worker. A worker
process that dies (segfault, out of memory) breaks a process pool; the local executor then
starts a new pool and reruns the runs that were in flight *one at a time*, so the run that
kills its worker is identified and recorded as failed while the others complete.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import pickle
import socket
import time
import traceback
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ArpoError
from guidance.apps.campaign.dispersion import RunParams

__all__ = [
    "CampaignError",
    "DaskExecutor",
    "Executor",
    "LocalPoolExecutor",
    "RunFunction",
    "RunOutcome",
    "RunResult",
    "SerialExecutor",
    "execute_run",
]

#: Number of traceback lines kept in a failed run's record.
TRACEBACK_LINES = 30


class CampaignError(ArpoError, RuntimeError):
    """A campaign cannot run: back end unavailable, folder inconsistent, bad run function."""


@dataclass(frozen=True)
class RunResult:
    """What a run function returns (plain, picklable data).

    Attributes:
        success: the run met its success criterion (docked, converged ...).
        metrics: scalar results by name (numbers, booleans, short strings); the names the
            summary knows are listed in ``guidance.apps.campaign.summary.NAMED_METRICS``
            (e.g. ``delta_v_m_s``, ``time_to_dock_s``, ``terminal_position_error_m``).
        arrays: the run's log, saved as the run's NPZ file (numeric arrays only).
    """

    success: bool
    metrics: Mapping[str, Any] = field(default_factory=dict)
    arrays: Mapping[str, Any] = field(default_factory=dict)


#: The run function type.
RunFunction = Callable[[RunParams], RunResult]


@dataclass(frozen=True)
class RunOutcome:
    """One finished run as the executor reports it.

    Attributes:
        params: the run's parameters.
        status: ``"ok"`` (the function returned a valid ``RunResult``) or ``"failed"``.
        result: the result when ``status == "ok"``.
        error: ``"ExceptionType: message"`` when failed.
        traceback: the last lines of the traceback when failed (``""`` if none).
        duration_s: wall time of the run in the worker [s].
        worker: ``host:pid`` of the worker process.
    """

    params: RunParams
    status: str
    result: RunResult | None = None
    error: str | None = None
    traceback: str = ""
    duration_s: float = 0.0
    worker: str = ""


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _check_result(res: Any) -> RunResult:
    if not isinstance(res, RunResult):
        raise TypeError(f"the run function returned {type(res).__name__}; return a RunResult")
    if not isinstance(res.success, bool | np.bool_):
        raise TypeError(f"RunResult.success must be a bool, got {res.success!r}")
    metrics: dict[str, Any] = {}
    for k, v in res.metrics.items():
        if not isinstance(k, str):
            raise TypeError(f"RunResult.metrics: key {k!r} is not a string")
        if isinstance(v, bool | np.bool_):
            metrics[k] = bool(v)
        elif isinstance(v, int | np.integer):
            metrics[k] = int(v)
        elif isinstance(v, float | np.floating):
            metrics[k] = float(v)
        elif isinstance(v, str):
            metrics[k] = v
        else:
            raise TypeError(
                f"RunResult.metrics[{k!r}] = {v!r}: use a number, a bool or a string "
                "(arrays go into RunResult.arrays)"
            )
    arrays: dict[str, np.ndarray] = {}
    for k, v in res.arrays.items():
        a = np.asarray(v)
        if not isinstance(k, str) or a.dtype.kind not in "biufcUS":
            raise TypeError(f"RunResult.arrays[{k!r}]: numeric or string arrays only")
        arrays[k] = a
    return RunResult(bool(res.success), metrics, arrays)


def failed_outcome(
    params: RunParams, exc: BaseException, duration_s: float = 0.0, worker: str = ""
) -> RunOutcome:
    """A failed outcome recording ``exc`` (type, message and traceback summary)."""
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
    lines = "".join(tb).rstrip().splitlines()[-TRACEBACK_LINES:]
    return RunOutcome(
        params,
        "failed",
        error=f"{type(exc).__name__}: {exc}",
        traceback="\n".join(lines),
        duration_s=duration_s,
        worker=worker,
    )


def execute_run(run_fn: RunFunction, params: RunParams) -> RunOutcome:
    """Call ``run_fn(params)`` and wrap the result, or the exception it raised (in a worker)."""
    t0 = time.perf_counter()
    try:
        res = _check_result(run_fn(params))
    except Exception as exc:
        return failed_outcome(params, exc, time.perf_counter() - t0, _worker_id())
    return RunOutcome(params, "ok", res, duration_s=time.perf_counter() - t0, worker=_worker_id())


class Executor(ABC):
    """Runs jobs and yields their outcomes as they finish (a context manager)."""

    #: Short name of the back end ("local", "dask", "serial").
    backend: str = ""

    @property
    @abstractmethod
    def workers(self) -> int:
        """Number of runs that can execute at once."""

    @property
    def running(self) -> int:
        """Runs submitted and not yet reported."""
        return getattr(self, "_running", 0)

    @abstractmethod
    def map_unordered(
        self, run_fn: RunFunction, tasks: Iterable[RunParams]
    ) -> Iterator[RunOutcome]:
        """Run ``run_fn`` on every task; yield each outcome when it finishes (any order).

        At most ``max_in_flight`` tasks are submitted ahead, so an interruption loses only
        the runs that were executing, and the lowest run indices go first.
        """

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the workers (idempotent)."""

    def describe(self) -> str:
        """One line naming the back end and its size."""
        return f"{self.backend} ({self.workers} workers)"

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Runs every job in this process, in order (no pickling, easy debugging)."""

    backend = "serial"

    @property
    def workers(self) -> int:
        return 1

    def map_unordered(
        self, run_fn: RunFunction, tasks: Iterable[RunParams]
    ) -> Iterator[RunOutcome]:
        for p in tasks:
            self._running = 1
            out = execute_run(run_fn, p)
            self._running = 0
            yield out


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"workers must be an integer >= 1, got {workers!r}")
    return workers


def check_picklable(run_fn: Any) -> None:
    """Raise ``CampaignError`` with the fix if ``run_fn`` cannot be sent to a worker."""
    try:
        pickle.dumps(run_fn)
    except Exception as exc:
        raise CampaignError(
            f"the run function {run_fn!r} cannot be pickled for the worker processes ({exc}); "
            "define it at module level (or as an instance of a module-level class) and build "
            "CasADi objects inside the run, not before"
        ) from exc


def _one_engine_thread() -> None:
    """Worker start-up: one thread per NLP (``ARPO_THREADS``, unless the user set it): the
    pool's processes already occupy the cores."""
    os.environ.setdefault("ARPO_THREADS", "1")


class LocalPoolExecutor(Executor):
    """A pool of local worker processes (``spawn`` or ``forkserver``).

    Args:
        workers: number of processes (default: ``os.cpu_count()``).
        start_method: ``"spawn"`` (default, portable) or ``"forkserver"`` (POSIX; faster
            start of later workers).
        max_in_flight: tasks submitted ahead (default ``2 * workers``).
    """

    backend = "local"

    def __init__(
        self,
        workers: int | None = None,
        start_method: str = "spawn",
        max_in_flight: int | None = None,
    ) -> None:
        self._workers = _check_workers(workers)
        if start_method not in ("spawn", "forkserver"):
            raise CampaignError(
                f"start_method = {start_method!r}: use 'spawn' or 'forkserver' (fork is unsafe "
                "with CasADi and threads)"
            )
        self._ctx = multiprocessing.get_context(start_method)
        self._window = max_in_flight or 2 * self._workers
        self._pool: cf.ProcessPoolExecutor | None = None
        self._running = 0

    @property
    def workers(self) -> int:
        return self._workers

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(self._workers, mp_context=self._ctx,
                                                initializer=_one_engine_thread)  # fmt: skip
        return self._pool

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map_unordered(
        self, run_fn: RunFunction, tasks: Iterable[RunParams]
    ) -> Iterator[RunOutcome]:
        todo = iter(tasks)
        unsent: deque[RunParams] = deque()  # refused by a pool that had just broken
        suspects: deque[RunParams] = deque()  # in flight when a worker died
        isolated: RunParams | None = None  # a suspect running alone
        in_flight: dict[cf.Future[RunOutcome], RunParams] = {}

        def submit(p: RunParams) -> bool:
            try:
                fut = self._new_pool().submit(execute_run, run_fn, p)
            except BrokenProcessPool:
                unsent.appendleft(p)
                return False
            in_flight[fut] = p
            return True

        try:
            while True:
                broken = False
                if isolated is None and suspects and not in_flight:
                    isolated = suspects.popleft()
                    if not submit(isolated):
                        unsent.popleft()
                        suspects.appendleft(isolated)
                        isolated = None
                        broken = True
                elif isolated is None and not suspects:
                    while len(in_flight) < self._window:
                        p_next = unsent.popleft() if unsent else next(todo, None)
                        if p_next is None:
                            break
                        if not submit(p_next):
                            broken = True
                            break
                if not broken:
                    if not in_flight:
                        return
                    self._running = len(in_flight)
                    done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
                    for fut in done:
                        p = in_flight.pop(fut)
                        alone = p is isolated
                        if alone:
                            isolated = None
                        self._running = len(in_flight)
                        try:
                            outcome = fut.result()
                        except BrokenProcessPool as exc:
                            broken = True
                            if alone:
                                yield failed_outcome(
                                    p,
                                    CampaignError(
                                        f"the worker process died during the run ({exc})"
                                    ),
                                )
                            else:
                                suspects.append(p)
                            continue
                        except Exception as exc:  # pickling errors and the like
                            outcome = failed_outcome(p, exc)
                        yield outcome
                if broken:  # every future of a broken pool fails: all become suspects
                    suspects.extend(in_flight.values())
                    in_flight.clear()
                    self._drop_pool()
        finally:
            self._running = 0
            for fut in in_flight:
                fut.cancel()

    def close(self) -> None:
        self._drop_pool()

    def describe(self) -> str:
        return f"local process pool ({self._workers} workers, {self._ctx.get_start_method()})"


class DaskExecutor(Executor):
    """Runs on a Dask ``distributed`` cluster.

    Args:
        scheduler: address of a running scheduler (``"tcp://10.0.0.5:8786"``), or None with
            ``client`` given.
        client: an existing ``distributed.Client`` (not closed by :meth:`close`).
        max_in_flight: tasks submitted ahead (default ``2 *`` the cluster's threads).

    ``DaskExecutor.local(n)`` starts a ``LocalCluster`` on the loopback interface (no
    dashboard) and shuts it down on :meth:`close`. Needs ``dask[distributed]``.
    """

    backend = "dask"

    def __init__(
        self,
        scheduler: str | None = None,
        *,
        client: Any = None,
        max_in_flight: int | None = None,
        _cluster: Any = None,
    ) -> None:
        distributed = _import_distributed()
        self._cluster = _cluster
        self._own_client = client is None
        if client is None:
            if scheduler is None:
                raise CampaignError("DaskExecutor needs a scheduler address or a client")
            try:
                client = distributed.Client(scheduler, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise CampaignError(
                    f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}"
                ) from exc
        self._client = client
        self._window = max_in_flight
        self._running = 0

    @classmethod
    def local(
        cls, n_workers: int | None = None, processes: bool = True, threads_per_worker: int = 1
    ) -> DaskExecutor:
        """Start a ``LocalCluster`` of ``n_workers`` (default: cores) and connect to it.

        ``processes=False`` runs the workers as threads of this process (fast start; only
        for run functions that release the GIL or for tests).
        """
        distributed = _import_distributed()
        n = _check_workers(n_workers)
        cluster = distributed.LocalCluster(
            n_workers=n,
            threads_per_worker=threads_per_worker,
            processes=processes,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=40,  # logging.ERROR
        )
        client = distributed.Client(cluster)
        return cls(client=client, max_in_flight=None, _cluster=cluster)

    @property
    def client(self) -> Any:
        """The ``distributed.Client``."""
        return self._client

    @property
    def workers(self) -> int:
        try:
            return max(1, int(sum(self._client.nthreads().values())))
        except Exception:  # pragma: no cover - scheduler gone
            return 1

    def map_unordered(
        self, run_fn: RunFunction, tasks: Iterable[RunParams]
    ) -> Iterator[RunOutcome]:
        distributed = _import_distributed()
        window = self._window or 2 * self.workers
        todo = iter(tasks)
        by_key: dict[str, RunParams] = {}
        futures: dict[str, Any] = {}
        ac = distributed.as_completed()
        token = f"{os.getpid()}-{time.time_ns()}"

        def submit() -> bool:
            p = next(todo, None)
            if p is None:
                return False
            key = f"arpo-run-{p.run}-{token}"
            fut = self._client.submit(execute_run, run_fn, p, key=key, pure=False, retries=0)
            by_key[key] = p
            futures[key] = fut
            ac.add(fut)
            return True

        try:
            for _ in range(window):
                if not submit():
                    break
            self._running = len(futures)
            for fut in ac:
                p = by_key.pop(fut.key)
                futures.pop(fut.key, None)
                try:
                    outcome = fut.result()
                except Exception as exc:  # KilledWorker, CancelledError, pickling errors
                    outcome = failed_outcome(p, exc)
                fut.release()
                submit()
                self._running = len(futures)
                yield outcome
        finally:
            self._running = 0
            if futures:
                self._client.cancel(list(futures.values()))

    def close(self) -> None:
        if self._own_client or self._cluster is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def describe(self) -> str:
        kind = "Dask LocalCluster" if self._cluster is not None else "Dask cluster"
        addr = getattr(self._client, "scheduler", None)
        where = f" at {addr.address}" if addr is not None and hasattr(addr, "address") else ""
        return f"{kind}{where} ({self.workers} worker threads)"


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise CampaignError(
            "the Dask back end needs the 'distributed' package: pip install 'dask[distributed]'"
            " (the local process pool works without it)"
        ) from exc
    return distributed
