"""Monte-Carlo campaigns of the tumbling-target docking (issue 6): the scenario's
``[dispersion]`` table, the overrides reaching the scenario and the plant, bad keys refused
before any run, and tiny real closed-loop campaigns (NMPC on the truth plant) on the local
pool and a Dask LocalCluster giving identical tables."""

from __future__ import annotations

import importlib.util
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.campaign import NAMED_METRICS, CampaignSpec, run_campaign
from guidance.campaign.docking_run import (
    DockingRun,
    check_campaign,
    docking_campaign,
    override_scenario,
    run_seed,
)
from guidance.cli import main
from guidance.scenario import read_toml

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "docking_tumbling.toml"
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
    the draws are in the file's units (deg/s, kg, m) and reach the loaded spec: the target's
    inertial rate has magnitude tumble_rate_deg_s * pi/180 (loader, equations.md §0 SI)."""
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
    assert "--runs must be >= 1" in capsys.readouterr().err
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
