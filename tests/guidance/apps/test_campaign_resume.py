"""Nothing lost: a campaign killed with SIGKILL resumes, every run exactly once, no file
corrupt; torn index lines, stale temporaries and corrupt logs are repaired; a folder of
another campaign is refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from guidance.apps.campaign import CampaignError, CampaignStore, SerialExecutor, run_campaign
from guidance.apps.campaign.demo import PDRegulationRun, demo_spec

REPO = Path(__file__).resolve().parents[3]


def _index_lines(d: Path) -> list[str]:
    p = d / "index.jsonl"
    return p.read_text(encoding="utf-8").splitlines() if p.exists() else []


def _check_folder(d: Path, total: int) -> list[dict]:
    """Every index line parses, every run 0..total-1 appears exactly once in the index and
    in summary.csv, every row JSON parses and every NPZ loads; no temporaries are left."""
    entries = [json.loads(line) for line in _index_lines(d)]
    runs = [e["run"] for e in entries]
    assert sorted(runs) == list(range(total))  # exactly once each
    csv_lines = (d / "summary.csv").read_text().splitlines()
    csv_runs = [int(line.split(",", 1)[0]) for line in csv_lines[1:]]
    assert csv_runs == list(range(total))
    for e in entries:
        row = json.loads((d / e["row"]).read_text())
        assert row["run"] == e["run"]
        if e["log"] is not None:
            with np.load(d / e["log"]) as z:
                assert np.all(np.isfinite(z["x"])) and z["t"].shape == (81,)
    json.loads((d / "manifest.json").read_text())
    json.loads((d / "summary.json").read_text())
    leftovers = [
        p.name
        for p in (*d.iterdir(), *(d / "runs").iterdir())
        if p.name.startswith(".") and p.name != ".lock"
    ]
    assert leftovers == []
    return entries


def test_sigkill_then_resume_loses_nothing(tmp_path: Path) -> None:
    """Start an 80-run campaign (2 worker processes) in its own process group,
    SIGKILL the whole group once runs are being recorded, run the same command again: it
    completes, every run exactly once, no corrupt file, and summary.csv is identical to an
    uninterrupted campaign's."""
    d = tmp_path / "killed"
    total = 80
    cmd = [
        sys.executable,
        "-m",
        "guidance.apps.campaign.demo",
        "--out",
        str(d),
        "--runs",
        str(total),
        "--workers",
        "2",
        "--no-plots",
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    log = tmp_path / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen(
            cmd, cwd=REPO, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=err
        )
    try:
        deadline = time.monotonic() + 120.0
        while len(_index_lines(d)) < 5:
            if proc.poll() is not None:
                pytest.fail(f"campaign exited before the kill: {log.read_text()}")
            if time.monotonic() > deadline:
                pytest.fail("no run recorded within 120 s")
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)  # parent and pool workers
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    before = len(_index_lines(d))
    assert 5 <= before < total, before

    spec, fn = demo_spec(7), PDRegulationRun()  # what the demo's main runs
    s = run_campaign(spec, fn, d, total, workers=2, progress=False, plots=False)
    assert s.completed == total and s.missing == ()
    _check_folder(d, total)

    ref = tmp_path / "reference"
    run_campaign(spec, fn, ref, total, executor=SerialExecutor(), progress=False, plots=False)
    assert (d / "summary.csv").read_text() == (ref / "summary.csv").read_text()
    assert (d / "stats.csv").read_text() == (ref / "stats.csv").read_text()


def test_torn_line_stale_temporary_and_corrupt_log_are_repaired(tmp_path: Path) -> None:
    """A torn last index line is ignored, a left-over temporary removed and a run whose NPZ
    no longer reads is redone; afterwards each run appears exactly once."""
    spec, fn = demo_spec(3), PDRegulationRun()
    run_campaign(spec, fn, tmp_path, 6, executor=SerialExecutor(), progress=False, plots=False)
    # corrupt run 2's log, tear the index after run 4, leave a temporary behind
    (tmp_path / "runs" / "run_000002.npz").write_bytes(b"PK\x03\x04 truncated")
    lines = _index_lines(tmp_path)
    torn = "\n".join(lines[:5]) + "\n" + lines[5][: len(lines[5]) // 2]
    (tmp_path / "index.jsonl").write_text(torn)
    (tmp_path / "runs" / ".run_000005.json.abc123.json").write_text('{"half')
    with CampaignStore.open(tmp_path, spec, fn, {}) as store:
        assert sorted(store.entries) == [0, 1, 3, 4]
        msgs = " | ".join(store.repaired)
        assert "torn last index line" in msgs and "run 2 will be redone" in msgs
        assert "stale temporary" in msgs
    s = run_campaign(spec, fn, tmp_path, 6, executor=SerialExecutor(), progress=False, plots=False)
    assert s.completed == 6
    _check_folder(tmp_path, 6)
    with zipfile.ZipFile(tmp_path / "runs" / "run_000002.npz") as zf:
        assert zf.testzip() is None


def test_resume_skips_finished_runs_and_extends(tmp_path: Path) -> None:
    """Re-running does no work; asking for more runs only adds the new indices."""
    spec, fn = demo_spec(4), PDRegulationRun()
    run_campaign(spec, fn, tmp_path, 3, executor=SerialExecutor(), progress=False, plots=False)
    first = _index_lines(tmp_path)
    run_campaign(spec, fn, tmp_path, 3, executor=SerialExecutor(), progress=False, plots=False)
    assert _index_lines(tmp_path) == first
    s = run_campaign(spec, fn, tmp_path, 5, executor=SerialExecutor(), progress=False, plots=False)
    assert _index_lines(tmp_path)[:3] == first and s.completed == 5
    _check_folder(tmp_path, 5)
    history = json.loads((tmp_path / "manifest.json").read_text())["history"]
    assert [h["runs_per_point"] for h in history] == [3, 3, 5]


def test_retry_failed_redoes_only_failed_runs(tmp_path: Path) -> None:
    sweep = {"controller.kp_scale": [1.0, 4.0]}
    spec = demo_spec(4, sweep)
    fail = PDRegulationRun(fail_when=(("controller.kp_scale", 4.0),))
    s = run_campaign(
        spec, fail, tmp_path, 2, executor=SerialExecutor(), progress=False, plots=False
    )
    assert s.failed == 2
    s = run_campaign(
        spec,
        fail,
        tmp_path,
        2,
        executor=SerialExecutor(),
        progress=False,
        plots=False,
        retry_failed=True,
    )
    assert s.failed == 2  # deterministic failure: failed again, still once per run
    _check_folder(tmp_path, 4)


def test_folder_of_another_campaign_is_refused(tmp_path: Path) -> None:
    """Resuming with a changed spec or run function names every difference."""
    fn = PDRegulationRun()
    run_campaign(
        demo_spec(4), fn, tmp_path, 1, executor=SerialExecutor(), progress=False, plots=False
    )
    other = demo_spec(4).to_dict()
    other["parameters"]["chaser.mass_kg"]["high"] = 130.0
    from guidance.apps.campaign import CampaignSpec

    changed = CampaignSpec(seed=4, parameters=other["parameters"], name=other["name"])
    with pytest.raises(
        CampaignError,
        match=r"parameters\.chaser\.mass_kg\.high: 120\.0 in the "
        r"folder, 130\.0 now",
    ):
        run_campaign(changed, fn, tmp_path, 1, executor=SerialExecutor(), progress=False)
    with pytest.raises(CampaignError, match=r"spec\.seed: 4 in the folder, 5 now"):
        run_campaign(demo_spec(5), fn, tmp_path, 1, executor=SerialExecutor(), progress=False)
    with pytest.raises(CampaignError, match=r"run_function: .*t_final_s=40\.0.* in the folder"):
        run_campaign(
            demo_spec(4),
            PDRegulationRun(t_final_s=30.0),
            tmp_path,
            1,
            executor=SerialExecutor(),
            progress=False,
        )


def test_one_process_per_folder(tmp_path: Path) -> None:
    spec, fn = demo_spec(4), PDRegulationRun()
    with (
        CampaignStore.open(tmp_path, spec, fn, {}),
        pytest.raises(CampaignError, match="another campaign process"),
    ):
        CampaignStore.open(tmp_path, spec, fn, {})
