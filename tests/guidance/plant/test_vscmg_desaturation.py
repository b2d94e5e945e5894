"""Momentum management of the VSCMG truth plant (guidance.plant.desaturation, .vscmg_truth).

The case: the docking scenario's chaser with a 4-VSCMG pyramid (6 N m s per wheel), in a
truth plant with point-mass gravity (no gravity-gradient moment), commanded a constant body
torque of 0.08 N m about a skew body axis for 40 s, the units' stored-momentum capacity
set to 1.5 N m s. The units absorb the torque: ``|h|`` grows by ~0.08 N m s per second.

- Without momentum management ``|h|`` passes the capacity (measured 3.2 N m s at 40 s).
- With it (start at 80 %, stop at 30 %, k = 0.3 1/s, thruster torque <= 0.15 N m per axis)
  the thrusters fire in bursts (measured: samples 16-23 and 34-39, angular impulse
  2.69 N m s) and ``|h|`` never exceeds the capacity (measured peak 1.28 N m s).
- Between firings the only external moment is zero (point-mass gravity, no thrust), so the
  inertial angular momentum of hub + gimbals + wheels ``R Pi`` (thesis eq. 66) is conserved
  to the integrator's tolerance (measured: 3.5e-11 N m s per sample; 1.2e-10 N m s over the
  unmanaged 40 s); over a firing sample it changes by the thruster impulse
  ``~ R tau_d dt`` (trapezoid in R: measured within 3.3e-4 of it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynamics.batched import quat_to_rot
from dynamics.errors import ScenarioError
from guidance.apps.missions.run import build_plant
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config

ROOT = Path(__file__).resolve().parents[3]
UNITS = {"type": "vscmg", "wheel_speeds_rpm": 2865.0, "wheel_speed_min_rpm": 1000.0,
         "wheel_speed_max_rpm": 5000.0, "singularity_floor": 0.1,
         "stored_momentum_max_Nms": 1.5}  # fmt: skip
DESAT = {"desaturation": True, "desaturation_start_fraction": 0.8,
         "desaturation_stop_fraction": 0.3, "desaturation_gain_1_s": 0.3,
         "desaturation_torque_max_Nm": 0.15}  # fmt: skip
TORQUE = 0.08 * np.array([0.6, 0.0, 0.8])  # N m, body axes
DT, STEPS = 1.0, 40


def _plant(desaturation: bool) -> VscmgTruthPlant:
    raw = read_toml(ROOT / "scenarios" / "docking_tumbling.toml")
    raw["actuators"].update(UNITS)
    if desaturation:
        raw["actuators"].update(DESAT)
    raw["closed_loop"]["truth_gravity"] = "point_mass"
    raw.pop("navigation", None)
    sc = scenario_from_dict(raw, "desat.toml")
    plant = build_plant(closed_loop_config(sc), sc)
    assert isinstance(plant, VscmgTruthPlant)
    return plant


def _fly(plant: VscmgTruthPlant) -> tuple[np.ndarray, np.ndarray, list[bool], np.ndarray]:
    """Momentum ``R Pi`` and ``|h|`` at the samples, whether each sample fired, and the
    thruster impulse ``R_mid tau_d dt`` of each sample (zero when it did not fire)."""
    u = np.concatenate([np.zeros(3), TORQUE])
    H, h, fired = [plant.momentum()], [np.linalg.norm(plant.stored_momentum())], []
    impulse = []
    for _ in range(STEPS):
        log = plant.desaturation.log if plant.desaturation is not None else []
        n_log, R0 = len(log), quat_to_rot(plant.state.x[3:7])
        plant.step(u, DT)
        fired.append(len(log) > n_log)
        tau = log[-1][1] if fired[-1] else np.zeros(3)
        R1 = quat_to_rot(plant.state.x[3:7])
        impulse.append(0.5 * (R0 + R1) @ tau * DT)
        H.append(plant.momentum())
        h.append(np.linalg.norm(plant.stored_momentum()))
    return np.array(H), np.array(h), fired, np.array(impulse)


def test_desaturation_keeps_the_stored_momentum_below_capacity() -> None:
    free = _plant(False)
    H_free, h_free, _, _ = _fly(free)
    cap = UNITS["stored_momentum_max_Nms"]
    assert h_free[-1] > 2.0 * cap  # it would saturate
    # no external moment at all: R Pi conserved over the whole run
    assert np.max(np.linalg.norm(H_free - H_free[0], axis=1)) <= 1e-6
    managed = _plant(True)
    H, h, fired, impulse = _fly(managed)
    assert any(fired) and not all(fired)
    assert np.max(h) <= cap, np.max(h)
    dH = np.diff(H, axis=0)
    quiet = ~np.array(fired)
    err = np.linalg.norm(dH - impulse, axis=1)
    assert np.max(err[quiet]) <= 1e-7, np.max(err[quiet])  # conserved between firings
    # over a firing the momentum moves by the thruster impulse (R varies in the sample:
    # the trapezoid's error is second order in the 0.1 rad turned per sample)
    size = np.linalg.norm(impulse[~quiet], axis=1)
    assert np.all(err[~quiet] <= 0.02 * size), np.max(err[~quiet] / size)
    assert np.min(size) >= 1e4 * np.max(err[quiet])
    assert managed.desaturation.angular_impulse(DT) > 0.5 * cap  # type: ignore[union-attr]


def test_desaturation_thresholds_are_validated() -> None:
    raw = read_toml(ROOT / "scenarios" / "docking_tumbling.toml")
    raw["actuators"].update(UNITS)
    raw["actuators"].update(DESAT, desaturation_stop_fraction=0.9)
    with pytest.raises(ScenarioError, match="desaturation_stop_fraction"):
        scenario_from_dict(raw, "bad.toml")
