"""Campaign execution on every back end: identical results, failures recorded, crashes
isolated. The job is a real closed loop: PD regulation of a 6-DOF rigid body
(thesis eqs. 1-6) propagated with CVODES (guidance.apps.campaign.demo)."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from guidance.apps.campaign import (
    CampaignError,
    LocalPoolExecutor,
    RunParams,
    RunResult,
    SerialExecutor,
    run_campaign,
)
from guidance.apps.campaign.demo import PDRegulationRun, demo_spec

SWEEP = {"controller.kp_scale": [0.25, 1.0, 4.0]}
RUNS = 4  # per sweep point: 12 runs
FN = PDRegulationRun(fail_when=(("controller.kp_scale", 4.0),))


def _read(d: Path, name: str) -> str:
    return (d / name).read_text(encoding="utf-8")


def _rows(d: Path) -> dict[int, dict]:
    return {
        int(r["run"]): r
        for r in (json.loads(p.read_text()) for p in sorted((d / "runs").glob("run_*.json")))
    }


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same 12-run campaign on four back ends."""
    spec = demo_spec(21, SWEEP)
    out = {}
    base = tmp_path_factory.mktemp("campaigns")
    backends: dict[str, dict[str, Any]] = {
        "serial": {"executor": SerialExecutor()},
        "local1": {"workers": 1},
        "local2": {"workers": 2},
        "dask2": {"workers": 2, "dask_local": True},
    }
    if importlib.util.find_spec("distributed") is None:  # Dask back end not installed
        del backends["dask2"]
    for name, kwargs in backends.items():
        d = base / name
        run_campaign(spec, FN, d, RUNS, progress=False, plots=(name == "local2"), **kwargs)
        out[name] = d
    return out


def test_local_pool_and_dask_give_identical_summaries(campaigns: dict[str, Path]) -> None:
    """Same seed -> byte-identical summary.csv and stats.csv (sorted by run id) on
    the serial, 1- and 2-process local pool and a 2-process Dask LocalCluster."""
    pytest.importorskip("distributed")
    ref = _read(campaigns["local2"], "summary.csv")
    assert len(ref.splitlines()) == 1 + 12
    for name, d in campaigns.items():
        assert _read(d, "summary.csv") == ref, name
        assert _read(d, "stats.csv") == _read(campaigns["local2"], "stats.csv"), name
    workers = {r["worker"] for r in _rows(campaigns["dask2"]).values()}
    assert all(w.rsplit(":", 1)[1] != str(os.getpid()) for w in workers)  # real processes


def test_run_parameters_equal_regardless_of_back_end(campaigns: dict[str, Path]) -> None:
    """Run i's recorded parameters equal spec.run_params(i) on every back end and worker
    count, whatever the order the runs finished in."""
    spec = demo_spec(21, SWEEP)
    for d in campaigns.values():
        rows = _rows(d)
        assert sorted(rows) == list(range(12))
        for i, r in rows.items():
            assert r["params"] == spec.run_params(i).values
            assert (r["point"], r["replicate"]) == (i % 3, i // 3)


def test_raising_run_is_recorded_failed_and_others_complete(campaigns: dict[str, Path]) -> None:
    """The runs at kp_scale = 4 raise on purpose: recorded failed with error and traceback;
    every other run returns; the campaign goes on."""
    d = campaigns["local2"]
    index = [json.loads(line) for line in _read(d, "index.jsonl").splitlines()]
    assert len(index) == 12 and len({e["run"] for e in index}) == 12
    for e in index:
        row = json.loads(_read(d, e["row"]))
        if row["params"]["controller.kp_scale"] == 4.0:
            assert e["status"] == "failed" and not e["success"]
            assert e["error"].startswith("SolverError: injected failure")
            assert "injected failure" in row["traceback"] and "Traceback" in row["traceback"]
            assert e["log"] is None
        else:
            assert e["status"] == "ok" and e["error"] is None
            with np.load(d / e["log"]) as z:
                assert z["x"].shape == (81, 13) and z["u"].shape == (80, 6)
    summary = json.loads(_read(d, "summary.json"))
    assert summary["failed"] == 4 and summary["ok"] == 8
    assert [f[0] for f in summary["failures"]] == [2, 5, 8, 11]


def test_demo_physics_sweep_effect(campaigns: dict[str, Path]) -> None:
    """PD regulation with errors decaying like exp(-zeta wn t): at kp_scale = 1 every run is
    within 5 cm / 1 deg at t = 40 s; at kp_scale = 0.25 the slow overdamped mode
    (rate ~ wn_t (zeta - sqrt(zeta^2 - k)) ~ 0.033 1/s on 2 m) leaves > 0.1 m: no run succeeds."""
    rows = _rows(campaigns["serial"])
    for r in rows.values():
        kp = r["params"]["controller.kp_scale"]
        if kp == 1.0:
            assert r["success"] and r["metrics"]["terminal_position_error_m"] < 0.05
            assert 0.0 < r["metrics"]["time_to_dock_s"] < 40.0
        elif kp == 0.25:
            assert not r["success"] and r["metrics"]["terminal_position_error_m"] > 0.1
            assert r["metrics"]["time_to_dock_s"] is None  # NaN (never docked) stored as null
    plots = sorted(p.name for p in (campaigns["local2"] / "plots").iterdir())
    assert plots == ["histograms.png", "success_vs_controller.kp_scale.png", "terminal_errors.png"]


# --------------------------------------------------------------------------- worker crash


@dataclass(frozen=True)
class CrashingRun:
    """Kills its own worker process on run ``crash_run`` (like a segfault in a solver)."""

    crash_run: int

    def __call__(self, params: RunParams) -> RunResult:
        if params.run == self.crash_run:
            os._exit(3)
        return RunResult(True, {"value": float(params.run)})


def test_worker_death_is_isolated_and_recorded(tmp_path: Path) -> None:
    """A run that kills its worker breaks the pool: the executor reruns the in-flight runs
    one at a time, records the culprit as failed and completes every other run."""
    spec = demo_spec(1)
    with LocalPoolExecutor(2) as ex:
        s = run_campaign(
            spec, CrashingRun(3), tmp_path, 8, executor=ex, progress=False, plots=False
        )
    assert s.completed == 8 and s.failed == 1 and s.successes == 7
    assert s.failures[0][0] == 3 and "worker process died" in s.failures[0][1]


def test_unpicklable_run_function_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match="cannot be pickled"):
        run_campaign(demo_spec(1), lambda p: RunResult(True), tmp_path, 2, progress=False)


def test_bad_return_value_is_a_failed_run(tmp_path: Path) -> None:
    """A run function returning the wrong type is a failed run with a clear error."""
    s = run_campaign(
        demo_spec(1),
        _returns_dict,  # type: ignore[arg-type]
        tmp_path,
        2,
        executor=SerialExecutor(),
        progress=False,
        plots=False,
    )
    assert s.failed == 2 and "return a RunResult" in s.failures[0][1]


def _returns_dict(params: RunParams) -> dict:
    return {"success": True}


def test_back_end_selection_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    """The Dask back end is optional: without 'distributed' a clear error names the
    package; conflicting options are refused."""
    from guidance.apps.campaign.runner import make_executor

    with pytest.raises(CampaignError, match="either a Dask scheduler address or --dask-local"):
        make_executor(2, "tcp://127.0.0.1:8786", dask_local=True)
    with pytest.raises(CampaignError, match="--workers does not apply"):
        make_executor(2, "tcp://127.0.0.1:8786")
    with pytest.raises(CampaignError, match="workers must be an integer >= 1"):
        make_executor(0)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if not installed
    with pytest.raises(CampaignError, match=r"pip install 'dask\[distributed\]'"):
        make_executor(1, dask_local=True)
    assert isinstance(make_executor(1), LocalPoolExecutor)  # the local pool needs no Dask
