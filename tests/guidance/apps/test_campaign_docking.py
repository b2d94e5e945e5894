"""Monte-Carlo campaigns of the tumbling-target docking: the scenario's
``[dispersion]`` table, the overrides reaching the scenario and the plant, bad keys refused
before any run, and tiny real closed-loop campaigns (NMPC on the truth plant) on the local
pool and a Dask LocalCluster giving identical tables."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.campaign import NAMED_METRICS, CampaignSpec, run_campaign
from guidance.apps.campaign.docking_run import (
    DockingRun,
    docking_campaign,
    override_scenario,
    run_seed,
)
from guidance.apps.cli import main
from guidance.scenario import read_toml
from guidance.scenario.closed_loop import closed_loop_config

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
RAW = read_toml(SCENARIO)


# ------------------------------------------------------------------ a minimal TOML writer
def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping) and "dist" not in v


def _toml(table: Mapping[str, Any], prefix: str = "") -> str:
    """TOML text of a parsed scenario table (tables, arrays, scalars, inline tables)."""
    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in table.items() if not _is_table(v)]
    out = ([f"[{prefix}]"] if prefix and lines else []) + lines
    for k, v in table.items():
        if _is_table(v):
            sub = f"{prefix}.{k}" if prefix else k
            out.append(_toml(v, sub) if v else f"[{sub}]")
    return "\n".join(out) + "\n"


def _write(tmp: Path, table: Mapping[str, Any], name: str = "s.toml") -> Path:
    p = tmp / name
    p.write_text(_toml(table), encoding="utf-8")
    return p


def _with_dispersion(dispersion: Mapping[str, Any] | None) -> dict[str, Any]:
    raw = {k: v for k, v in RAW.items() if k != "dispersion"}
    if dispersion is not None:
        raw["dispersion"] = dict(dispersion)
    return raw


# ------------------------------------------------------------------ fast tests
def test_toml_writer_round_trips_the_shipped_scenario(tmp_path: Path) -> None:
    """The test helper writes back the same table (so the CLI tests read what they mean)."""
    assert read_toml(_write(tmp_path, RAW)) == RAW


def test_shipped_dispersion_table_is_valid_and_reaches_the_scenario() -> None:
    """scenarios/docking_tumbling.toml [dispersion]: every key names a scenario entry,
    the draws are in the file's units (deg/s, kg, m) and reach the loaded spec and the
    closed-loop models: the target's inertial rate has magnitude tumble_rate_deg_s * pi/180
    (loader, equations.md §0 SI), the sensor sigma in rad, the mismatch factors as drawn."""
    spec, fn = docking_campaign(SCENARIO)
    assert spec.name == "docking_tumbling" and spec.parameters
    assert "dispersion" not in fn.scenario and spec.context["scenario"] == fn.scenario
    for i in (0, 1, 7):
        p = spec.run_params(i)
        sc = fn.scenario_for(p)
        if "target.tumble_rate_deg_s" in p.values:
            w = np.asarray(sc.spec.target_state.omega_body_rad_s, dtype=float)
            assert np.linalg.norm(w) == pytest.approx(
                math.radians(float(p["target.tumble_rate_deg_s"])), rel=1e-12
            )
        if "chaser.mass_kg" in p.values:
            assert sc.spec.chaser.mass_kg == pytest.approx(float(p["chaser.mass_kg"]))
        for j in range(3):
            key = f"chaser.position_lvlh_m.{j}"
            if key in p.values:
                pos = np.asarray(sc.spec.chaser_state.position_lvlh_m, dtype=float)
                assert pos[j] == pytest.approx(float(p[key]))
        # the [closed_loop] draws reach the closed loop's sensor and mismatch models
        cl = closed_loop_config(sc)
        key = "closed_loop.sensors.attitude_sigma_deg"
        assert np.allclose(cl.sensors.attitude_sigma_rad, math.radians(float(p[key])))
        key = "closed_loop.mismatch.chaser_inertia_factor.1"
        assert np.asarray(cl.mismatch.chaser_inertia_factor)[1] == pytest.approx(float(p[key]))
        key = "closed_loop.mismatch.chaser_mass_factor"
        assert cl.mismatch.chaser_mass_factor == pytest.approx(float(p[key]))


def test_indexed_override_sets_one_component_only() -> None:
    """A last path part that is an integer sets one array component; the rest is a copy."""
    out = override_scenario(RAW, {"chaser.position_lvlh_m.1": -20.0, "chaser.mass_kg": 190.0})
    assert out["chaser"]["position_lvlh_m"] == [10.0, -20.0, 5.0]
    assert out["chaser"]["mass_kg"] == 190.0
    assert RAW["chaser"]["position_lvlh_m"] == [10.0, -60.0, 5.0]  # base untouched


@pytest.mark.parametrize(
    ("key", "match"),
    [
        ("target.tumble_rate", r"'target.tumble_rate'.*no entry 'tumble_rate' under target"),
        ("chaser.position_lvlh_m.3", r"has 3 components \(0 \.\. 2\)"),
        ("chaser.mass_kg.0", r"'chaser.mass_kg' is not an array"),
        ("chasr.mass_kg.0", r"no entry 'chasr' under <top>"),
    ],
)
def test_bad_dispersion_key_is_refused_before_any_run(
    tmp_path: Path, key: str, match: str
) -> None:
    """A dotted path that names no scenario entry: ScenarioError naming the key, raised by
    docking_campaign (the CLI's first step) before a folder or a run exists."""
    bad = {"seed": 1, "parameters": {key: {"dist": "uniform", "low": 0.0, "high": 1.0}}}
    with pytest.raises(ScenarioError, match=match):
        docking_campaign(_with_dispersion(bad))
    out = tmp_path / "camp"
    assert main(["campaign", str(_write(tmp_path, _with_dispersion(bad))), "--runs", "3",
                 "--out", str(out), "--no-progress"]) == 2  # fmt: skip
    assert not out.exists()


def test_invalid_swept_value_is_refused_before_any_run() -> None:
    """check_campaign loads every sweep point: a negative mass is named with its key."""
    bad = {"seed": 1, "sweep": {"chaser.mass_kg": [200.0, -1.0]}}
    with pytest.raises(ScenarioError, match=r"\[chaser\] mass_kg"):
        docking_campaign(_with_dispersion(bad))


def test_cli_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """No [dispersion] table, --runs 0, and --scheduler with --dask-local: exit status 2."""
    plain = _write(tmp_path, _with_dispersion(None))
    assert main(["campaign", str(plain), "--runs", "2", "--out", str(tmp_path / "a")]) == 2
    assert "no [dispersion] table" in capsys.readouterr().err
    assert main(["campaign", str(SCENARIO), "--runs", "0", "--out", str(tmp_path / "b")]) == 2
    assert "--runs 0: expected an integer in [1, " in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["campaign", str(SCENARIO), "--runs", "2", "--out", str(tmp_path / "c"),
              "--scheduler", "tcp://127.0.0.1:1", "--dask-local"])  # fmt: skip
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_run_seed_depends_on_campaign_seed_and_stream_only() -> None:
    """The closed loop's noise seed: same (seed, replicate) -> same seed at every sweep
    point (common random numbers), different replicates -> different seeds."""
    spec = CampaignSpec(seed=5, sweep={"chaser.mass_kg": [190.0, 210.0]})
    s = [run_seed(spec.run_params(i)) for i in range(6)]
    assert s[0] == s[1] and s[2] == s[3] and s[4] == s[5]
    assert len({s[0], s[2], s[4]}) == 3
    assert all(0 <= v < 2**31 for v in s)


def test_docking_run_is_picklable_plain_data() -> None:
    """The run function crosses process boundaries (local pool, Dask)."""
    import pickle

    fn = DockingRun(RAW, "x.toml", "nmpc", 30.0)
    back = pickle.loads(pickle.dumps(fn))
    assert back == fn and repr(back) == repr(fn) and "sha256:" in repr(fn)
    with pytest.raises(ScenarioError, match="mode 'pd'"):
        DockingRun(RAW, mode="pd")
    with pytest.raises(ScenarioError, match="must be > 0"):
        DockingRun(RAW, t_final_s=0.0)


# ------------------------------------------------------------------ real closed-loop runs
#: A reduced campaign: 2 runs of the shipped docking's closed loop cut to T_SHORT seconds
#: (a few seconds of compute each), dispersing the tumble and the starting position.
T_SHORT = 12.0
SMALL = {
    "seed": 11,
    "parameters": {
        "target.tumble_rate_deg_s": {"dist": "normal", "mean": 2.3, "std": 0.3, "low": 1.0},
        "chaser.position_lvlh_m.1": {"dist": "uniform", "low": -25.0, "high": -20.0},
        "chaser.mass_kg": {"dist": "uniform", "low": 190.0, "high": 210.0},
    },
}
#: Columns of summary.csv that are wall-clock measurements (differ from run to run).
TIMING = ("solve_time_", "setup_time_s", "wall_time_s")


def _deterministic(csv_text: str) -> list[list[str]]:
    import csv
    import io

    rows = list(csv.reader(io.StringIO(csv_text)))
    keep = [j for j, h in enumerate(rows[0]) if not any(t in h for t in TIMING)]
    return [[r[j] for j in keep] for r in rows]


@pytest.fixture(scope="module")
def small_campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path, Any, Any]:
    base = tmp_path_factory.mktemp("docking")
    path = _write(base, _with_dispersion(SMALL), "small.toml")
    spec, fn = docking_campaign(path, t_final_s=T_SHORT)
    out = base / "local"
    summary = run_campaign(spec, fn, out, 2, workers=2, progress=False, plots=True)
    return summary, out, spec, fn


@pytest.mark.slow
def test_tiny_docking_campaign_reports_the_named_metrics(
    small_campaign: tuple[Any, Path, Any, Any],
) -> None:
    """Two real closed-loop runs (NMPC on the truth plant, cut at 12 s) on the local pool:
    both return, the summary has the delta-v, terminal errors, solve-time and fallback
    statistics; the saved trajectory starts at the drawn position (|rho(0)| = |(10, y, 5)|
    with y the run's draw) and its cumulative delta-v ends at the run's delta_v_m_s."""
    summary, out, spec, _ = small_campaign
    assert summary.completed == 2 and summary.failed == 0, summary.failures
    for name in ("delta_v_m_s", "terminal_position_error_m", "terminal_velocity_error_m_s",
                 "terminal_attitude_error_deg", "terminal_rate_error_deg_s",
                 "solve_time_mean_s", "solve_time_median_s", "solve_time_p95_s",
                 "solve_time_max_s", "fallback_count"):  # fmt: skip
        assert name in summary.metrics and name in NAMED_METRICS
        assert summary.metrics[name].count == 2
    assert summary.fallback_total is not None
    # |phi| <= 5 sqrt(3) N (5 N per body axis), m >= 190 kg: dv <= 5 sqrt(3) T / 190
    assert 0.0 < summary.metrics["delta_v_m_s"].max <= 5.0 * math.sqrt(3.0) * T_SHORT / 190.0
    assert summary.metrics["solve_time_max_s"].max > 0.0
    assert (out / "summary.csv").exists() and (out / "stats.csv").exists()
    assert (out / "plots" / "histograms.png").exists()
    for i in range(2):
        p = spec.run_params(i)
        row = json.loads((out / "runs" / f"run_{i:06d}.json").read_text())
        assert row["params"] == pytest.approx(p.values)
        assert row["metrics"]["seed"] == run_seed(p)
        log = np.load(out / "runs" / f"run_{i:06d}.npz")
        y = float(p["chaser.position_lvlh_m.1"])
        assert log["range_m"][0] == pytest.approx(math.hypot(10.0, y, 5.0), rel=1e-9)
        assert log["t"][-1] <= T_SHORT + 1e-9
        assert log["delta_v_m_s"][-1] == pytest.approx(row["metrics"]["delta_v_m_s"])


@pytest.mark.slow
def test_tiny_docking_campaign_on_dask_gives_identical_summary(
    small_campaign: tuple[Any, Path, Any, Any], tmp_path: Path
) -> None:
    """The same campaign on a 2-worker Dask LocalCluster: summary.csv identical to the
    local pool's except the wall-clock solve-time columns (same seeds, same runs)."""
    pytest.importorskip("distributed")
    _, out, spec, fn = small_campaign
    run_campaign(spec, fn, tmp_path / "dask", 2, workers=2, dask_local=True, progress=False,
                 plots=False)  # fmt: skip
    ref = _deterministic((out / "summary.csv").read_text())
    got = _deterministic((tmp_path / "dask" / "summary.csv").read_text())
    assert len(ref) == 3 and got == ref


@pytest.mark.slow
def test_cli_prints_the_summary_of_a_finished_campaign(
    small_campaign: tuple[Any, Path, Any, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    """`arpo campaign` on the finished folder with the same scenario file and options:
    nothing to rerun (resume), exit 0, the summary printed with the Wilson interval, the
    metric table, fallbacks, the undocked runs and the written files."""
    _, out, _, fn = small_campaign
    code = main(["campaign", fn.source, "--runs", "2", "--out", str(out), "--t-final",
                 str(T_SHORT), "--no-progress"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert "2/2 runs finished" in text and "95% Wilson CI" in text
    for name in ("delta_v_m_s", "terminal_position_error_m", "solve_time_p95_s"):
        assert name in text
    assert "fallbacks:" in text and "runs that did not dock (2): 0, 1" in text
    assert f"wrote {out / 'plots' / 'histograms.png'}" in text
