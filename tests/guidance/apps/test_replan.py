"""Low-rate re-planning of the minimum-fuel approach (guidance.apps.missions.replan) and the
controller-side impulse rule of ``arpo track``: Bellman's principle on the re-plan, the
latency and the keep-out refusal, a closed loop that follows the newest plan, the keys."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.missions.replan import MinimumFuelReplanner, ReplanSettings
from guidance.apps.missions.run import run_closed_loop_scenario
from guidance.apps.missions.track import solve_docking_reference
from guidance.plant import RelativeState
from guidance.scenario import Scenario, load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config, with_closed_loop_values
from guidance.sim.status import TerminationStatus

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "docking_tumbling.toml"


def _scenario(**closed_loop: Any) -> Scenario:
    """The shipped scenario on N = 20 intervals (the plans of this file), ``[closed_loop]``
    values replaced (dotted keys below the table)."""
    raw = copy.deepcopy(load_scenario(SCENARIO).raw)
    raw["discretisation"]["N"] = 20
    return with_closed_loop_values(scenario_from_dict(raw, "s.toml"), closed_loop)


@pytest.fixture(scope="module")
def first_plan() -> tuple[Scenario, dict[str, Any]]:
    sc = _scenario()
    cfg = closed_loop_config(sc)
    _, info = solve_docking_reference(sc, cfg.track.ocp_limit_fraction, False,
                                      cfg.track.minimum_fuel_time_s, cfg)  # fmt: skip
    assert info["plan"] == "minimum_fuel"
    return sc, info


def _on_plan(rp: MinimumFuelReplanner, t: float) -> RelativeState:
    """The relative state the current plan predicts at ``t`` (its inertial body rates)."""
    x = np.asarray(rp.result.sample([t - rp.t_plan]).states, dtype=float)[0]
    sl = rp.problem.model.slices
    return RelativeState(t, x[sl["rho"]], x[sl["v"]], x[sl["q_c"]], x[sl["q_t"]],
                         x[sl["Om_c"]], x[sl["Om_t"]])  # fmt: skip


def _fuel(result: Any, mass: float, t_from: float = 0.0) -> float:
    """``sum_k h |F_k| / m`` over the intervals starting at or after ``t_from`` [m/s]."""
    U = np.asarray(result.U, dtype=float)[:, 0:3]
    h = float(result.T) / U.shape[0]
    k0 = int(round(t_from / h))
    return float(np.sum(np.linalg.norm(U[k0:], axis=1)) * h / mass)


def test_a_replan_from_the_plan_itself_keeps_its_tail_and_waits_for_its_latency(
        first_plan: tuple[Scenario, dict[str, Any]]) -> None:  # fmt: skip
    """Bellman's principle of optimality: the tail of an optimal trajectory is optimal for
    its own start, so the minimum-fuel re-plan from the first plan's state at t = 60 s to
    the same arrival (200 s) spends what the plan spends over [60, 200] s, up to the
    discretisation: 20 intervals on 140 s against the plan's 14 give the re-plan the
    finer grid, so it spends at most that tail and, for the same continuous optimum, not
    much less (measured 0.774 against 0.835 m/s, -7 %). The plan solved at 60 s is not
    flown before 61 s (the latency), then starts at 60 s and ends at the first plan's
    arrival; the keep-out switch stays at its absolute time (0.7 x 200 = 140 s), not at
    70 % of the nodes."""
    sc, info = first_plan
    cfg = closed_loop_config(sc)
    rp = MinimumFuelReplanner(info["scenario"], info["problem"], info["result"], cfg,
                              ReplanSettings(60.0, 1.0, 60.0))  # fmt: skip
    rp.reset(0.0)
    m = info["scenario"].spec.chaser.mass_kg
    tail = _fuel(info["result"], m, 60.0)
    assert rp.update(59.0, _on_plan(rp, 59.0)) == (None, [])
    plan, events = rp.update(60.0, _on_plan(rp, 60.0))
    assert plan is None and len(events) == 1 and "re-plan at t = 60 s" in events[0], events
    assert rp.update(60.5, _on_plan(rp, 60.5))[0] is None
    plan, events = rp.update(61.0, _on_plan(rp, 61.0))
    assert plan is not None and "adopted at t = 61 s" in events[0]
    assert plan.t_span == pytest.approx((60.0, 200.0))
    assert rp.stats.adopted == 1 and rp.stats.rejected == 0
    replanned = _fuel(rp.result, m)
    assert 0.85 * tail <= replanned <= tail * (1.0 + 1e-3), (replanned, tail)
    ko, cone = rp._switches(60.0, 140.0, 20)
    t_nodes = 60.0 + np.arange(21) * 7.0
    assert np.all(ko[t_nodes > 140.0 + 1e-9] == 0.0)
    assert np.all(cone[:-1][t_nodes[:-1] >= 140.0] == 1.0)


def test_a_replan_inside_the_keep_out_sphere_is_refused_and_the_plan_kept(
        first_plan: tuple[Scenario, dict[str, Any]]) -> None:  # fmt: skip
    """A start inside the 8 m keep-out sphere (the final phase, in the corridor) is no
    docking problem the OCP accepts: the re-plan is discarded with that cause, nothing is
    raised into the loop, the current plan stays."""
    sc, info = first_plan
    rp = MinimumFuelReplanner(info["scenario"], info["problem"], info["result"],
                              closed_loop_config(sc), ReplanSettings(10.0, 1.0, 0.0))
    rp.reset(0.0)
    m = _on_plan(rp, 10.0)
    inside = m._replace(rho=np.array([0.0, 5.0, 0.0]), rho_dot=np.zeros(3))
    plan, events = rp.update(10.0, inside)
    assert plan is None and rp.pending is None
    assert rp.stats.rejected == 1 and "keep-out" in rp.stats.causes[0], rp.stats.causes
    assert "discarded" in events[0] and rp.result is info["result"]


@pytest.mark.slow
def test_the_closed_loop_follows_the_newest_plan() -> None:
    """``arpo track`` with ``replan_period_s = 30`` for 75 s: re-plans from the EKF's
    estimate at 30 and 60 s, both flown one sample later; the tracker stays within 10 cm
    of the plan it follows, no fallback, the loop's per-sample solve time does not contain
    the re-plans' solves (logged beside it as ``replan_time_s``), and the plan flown at
    the end is the one from 60 s."""
    sc = _scenario(**{"track.replan_period_s": 30.0})
    out = run_closed_loop_scenario(sc, None, "track", progress=False, t_final_s=75.0)
    r = out.result
    assert r.status is TerminationStatus.TIMED_OUT, r.reason
    msgs = [ev["message"] for ev in r.log.events]
    assert any("re-plan from t = 30 s adopted at t = 31 s" in s for s in msgs), msgs
    assert any("re-plan from t = 60 s adopted at t = 61 s" in s for s in msgs), msgs
    assert out.reference is not None and out.reference.t_span[0] == pytest.approx(60.0)
    m = out.metrics()
    assert m["fallback_count"] == 0 and m["guard_count"] == 0
    trk = r.log.stat("tracking_position_error_m")
    assert np.nanmax(trk[5:]) < 0.10
    note = next(n for n in out.notes if n.startswith("re-planning"))
    assert "2 plans adopted, 0 discarded" in note, note
    walls = [float(s.split("solved in ")[1].split(" s")[0]) for s in msgs if "re-plan at" in s]
    assert len(walls) == 2
    t = np.asarray(r.log["t_s"], dtype=float)
    replan_s = np.asarray(r.log.stat("replan_time_s"), dtype=float)
    sample_s = np.asarray(r.log.stat("solve_time_s"), dtype=float)
    for t_k, wall in zip((30.0, 60.0), walls, strict=True):
        i = int(np.argmin(np.abs(t - t_k)))
        assert replan_s[i] >= wall and sample_s[i] < 0.1 * wall, (replan_s[i], sample_s[i])


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"track.minimum_fuel_time_s": None, "track.replan_period_s": 30.0},
         r"s.toml: \[closed_loop.track\] replan_period_s = 30 s re-plans the minimum-fuel "
         r"approach: give \[closed_loop.track\] minimum_fuel_time_s"),
        ({"track.replan_period_s": 0.0},
         r"\[closed_loop.track\] replan_period_s = 0.0 s is out of range"),
        ({"track.impulse_rule": "accumulate"},
         r"s.toml: \[closed_loop.track\] impulse_rule = 'accumulate' needs "
         r"\[closed_loop.actuators\] min_impulse_bit_Ns"),
        ({"track.impulse_rule": "sigma"}, r"\[closed_loop.track\] impulse_rule = 'sigma'"),
    ],
)  # fmt: skip
def test_bad_replan_and_impulse_keys_name_the_key(values: dict[str, Any], match: str) -> None:
    """Each bad value is one ScenarioError naming the file and the key, with the fix."""
    raw = copy.deepcopy(load_scenario(SCENARIO).raw)
    track = raw["closed_loop"]["track"]
    for key, v in values.items():
        name = key.split(".", 1)[1]
        if v is None:
            track.pop(name, None)
        else:
            track[name] = v
    with pytest.raises(ScenarioError, match=match):
        closed_loop_config(scenario_from_dict(raw, "s.toml"))


def test_replan_settings_refuse_a_bad_period_or_latency() -> None:
    """The API's own check (the scenario keys are range-checked by the schema first)."""
    with pytest.raises(ScenarioError, match=r"ReplanSettings.period_s = 0.0 s must be .* > 0"):
        ReplanSettings(0.0)
    with pytest.raises(ScenarioError, match=r"ReplanSettings.latency_s = -1.0 s .* >= 0"):
        ReplanSettings(10.0, -1.0)
