"""The docking terminal-set keys of a scenario file ([terminal], rates_frame, optional
roll references and target mass): loaded in SI into the spec, every bad value refused at
load time with one line naming the key and the fix."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config
from ocp.problems import DockingSpec, PrescribedTarget, RatesFrame, TerminalSet, ToleranceShape

DOCKING = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"


def _raw(**tables: dict[str, Any]) -> dict[str, Any]:
    raw = copy.deepcopy(read_toml(DOCKING))
    for name, values in tables.items():
        node = raw
        for part in name.split("."):
            node = node.setdefault(part, {})
        node.update(values)
    return raw


def _spec(raw: dict[str, Any]) -> DockingSpec:
    spec = scenario_from_dict(raw, "dock.toml").spec
    assert isinstance(spec, DockingSpec)
    return spec


def _reject(raw: dict[str, Any], *parts: str) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(raw, "dock.toml")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("dock.toml: "), msg
    for p in parts:
        assert p in msg, msg


def test_terminal_table_and_frames_reach_the_spec_in_si() -> None:
    raw = _raw(terminal={"set": "port_axis", "shape": "box", "position_tolerance_m": 0.02,
                         "velocity_tolerance_m_s": 0.003, "angle_tolerance_deg": 2.0},
               chaser={"rates_frame": "lvlh"}, target={"rates_frame": "lvlh"})  # fmt: skip
    del raw["ports"]["chaser"]["roll_reference"], raw["target"]["mass_kg"]
    s = _spec(raw)
    t = s.terminal
    assert t.set is TerminalSet.PORT_AXIS and t.tolerances.shape is ToleranceShape.BOX
    assert t.tolerances.position_m == 0.02 and t.tolerances.velocity_m_s == 0.003
    assert t.tolerances.angle_rad == pytest.approx(math.radians(2.0), rel=1e-15)
    assert s.chaser_state.rates_frame is RatesFrame.LVLH
    assert s.target_state.rates_frame is RatesFrame.LVLH
    assert not s.chaser_port.has_roll_reference and s.target_port.has_roll_reference
    assert isinstance(s.target, PrescribedTarget) and s.target.mass_kg is None
    np.testing.assert_array_equal(s.target.inertia_kgm2,
                                  np.diag(read_toml(DOCKING)["target"]["inertia_kgm2"]))
    default = _spec(_raw())  # no [terminal]: today's synchronised equalities
    assert default.terminal.set is TerminalSet.SYNCHRONISED
    assert default.terminal.tolerances.position_m == 0.0


def test_bad_terminal_keys_are_refused_naming_the_key() -> None:
    no_roll = _raw()
    del no_roll["ports"]["target"]["roll_reference"]
    _reject(no_roll, "[ports.target] roll_reference", "port_axis")
    _reject(_raw(terminal={"set": "port", "angle_tolerance_deg": 1.0}), "[terminal]",
            "attitude condition")  # fmt: skip
    _reject(_raw(terminal={"set": "port_roll", "rate_tolerance_deg_s": 0.1}), "[terminal]",
            "synchronised")  # fmt: skip
    _reject(_raw(terminal={"set": "docked"}), "[terminal] set")
    _reject(_raw(terminal={"angle_tolerance_deg": 180.0}), "[terminal] angle_tolerance_deg")
    _reject(_raw(chaser={"rates_frame": "body"}), "[chaser] rates_frame")


def test_closed_loop_needs_the_target_mass_and_roll_references() -> None:
    raw = _raw()
    del raw["target"]["mass_kg"]
    with pytest.raises(ScenarioError, match=r"\[target\] mass_kg is missing"):
        closed_loop_config(scenario_from_dict(raw, "dock.toml"))
    raw = _raw(terminal={"set": "port_axis"})
    del raw["ports"]["chaser"]["roll_reference"]
    with pytest.raises(ScenarioError, match=r"\[ports.chaser\] roll_reference is missing"):
        closed_loop_config(scenario_from_dict(raw, "dock.toml"))
    closed_loop_config(scenario_from_dict(_raw(), "dock.toml"))  # the shipped file passes
