"""A docking scenario with ``[actuators] type = "vscmg"``: the closed loops' truth plant has
the full VSCMG chaser (guidance.plant.vscmg_truth) and the controller's body torque is
realised on board by the singularity-robust steering law and the gimbal servo
(guidance.apps.missions.vscmg).

Physical check: a PD regulator slewing the chaser 10 deg at its initial position is flown
twice from the same state, on the ideal-torque truth plant and on the VSCMG plant (rotor
offset 2 mm, friction-free bearings, gimbal-angle noise 0.01 deg). A realisation that
delivers the commanded torque gives the same attitude history: the two final attitudes
agree to a small fraction of the slew (measured over 12 s: slewed 6.70 deg, the two differ
by 0.013 deg; asserted < 2 %), while the gimbals did move (the torque came from the units)
and the singularity measure m = det(C C^T) stayed above the floor 0.3 (its minimum was
the start's 32/27). The full docking under ``arpo track`` is
benchmarks/bench_vscmg_track.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.batched import quat_mul
from guidance.apps.missions.run import build_plant
from guidance.apps.missions.vscmg import vscmg_metrics
from guidance.control.pd import HoldFrame, HoldPose, PDRegulator
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.scenario import read_toml, scenario_from_dict
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.closed_loop import closed_loop_config
from guidance.sim.loop import run_closed_loop
from guidance.sim.options import RecordOptions

ROOT = Path(__file__).resolve().parents[3]
UNITS = {"type": "vscmg", "wheel_speeds_rpm": 2865.0, "wheel_speed_min_rpm": 1000.0,
         "wheel_speed_max_rpm": 5000.0, "gimbal_angle_sigma_deg": 0.01,
         "rotor_offset_m": 0.002, "singularity_floor": 0.3}  # fmt: skip


def _angle(qa: np.ndarray, qb: np.ndarray) -> float:
    return 2.0 * math.acos(min(1.0, abs(float(qa @ qb))))


#: Stored momentum at the start: two wheels 250 rpm fast, two slow (|h_0| = 1.5 N m s, body
#: axes), and the chaser turning at 2.3 deg/s like the docking's tumbling target.
STORED = {"actuators": {"wheel_speeds_rpm": [3115.0, 2615.0, 3115.0, 2615.0]},
          "chaser": {"rate_deg_s": [0.0, 1.0, 2.07]}}  # fmt: skip


@pytest.mark.parametrize("case", ["no_stored_momentum", "stored_momentum"])
def test_vscmg_realisation_flies_the_ideal_torque_attitude_history(case: str) -> None:
    """Module docstring. With stored momentum ``h`` on a turning chaser the units exert the
    gyroscopic torque ``-Om x h`` besides the commanded one unless the on-board loop steers
    them to ``L + Om x h`` (guidance.control.vscmg_realisation.continuous_motor_law): the
    rigid body the regulator models turns as commanded only with that term (measured over
    12 s: slewed 8.56 deg, the two attitudes 0.015 deg apart with it, 0.27 deg, 3.1 % of the
    slew, without it)."""
    raw = read_toml(ROOT / "scenarios" / "docking_tumbling.toml")
    if case == "stored_momentum":
        raw["chaser"].update(STORED["chaser"])
    ideal = scenario_from_dict(raw, "ideal.toml")
    raw["actuators"].update(UNITS)
    if case == "stored_momentum":
        raw["actuators"].update(STORED["actuators"])
    vscmg = scenario_from_dict(raw, "vscmg.toml")
    runs = {}
    for name, sc in (("ideal", ideal), ("vscmg", vscmg)):
        config = closed_loop_config(sc)
        plant = build_plant(config, sc)
        rho0 = np.asarray(config.initial.chaser_position_lvlh_m)
        dq = np.array([math.cos(math.radians(5.0)), 0.0, 0.0, math.sin(math.radians(5.0))])
        hold = HoldPose(rho0, np.asarray(quat_mul(np.array(config.initial.chaser_q_lvlh_wxyz),
                                                  dq)), HoldFrame.LVLH)  # fmt: skip
        ctrl = PDRegulator(plant.controller_params().chaser, hold, sample_time=1.0)
        run_closed_loop(plant, ctrl, 12.0, 1.0, record=RecordOptions(progress=False))
        runs[name] = plant
    pv = runs["vscmg"]
    assert isinstance(pv, VscmgTruthPlant) and not isinstance(runs["ideal"], VscmgTruthPlant)
    q_i = runs["ideal"].relative_state().q_chaser_to_lvlh
    q_v = pv.relative_state().q_chaser_to_lvlh
    q_0 = np.asarray(closed_loop_config(vscmg).initial.chaser_q_lvlh_wxyz)
    slewed = _angle(q_i, q_0)
    assert slewed > math.radians(3.0)  # the regulator did slew
    assert _angle(q_i, q_v) < 0.02 * slewed, (math.degrees(_angle(q_i, q_v)),
                                              math.degrees(slewed))
    alpha = pv.internal[: pv.units.n]
    assert np.max(np.abs(alpha - vscmg.actuators.gimbal0_rad)) > 1e-3  # the gimbals moved
    assert pv.singularity_min >= 0.3
    if case == "no_stored_momentum":
        _check_unit_record(pv, vscmg.actuators)
    else:
        assert pv.unit_history()[0, 1 + 3 * pv.units.n : 4 + 3 * pv.units.n] @ np.ones(3) != 0


def _check_unit_record(pv: VscmgTruthPlant, units: MomentumActuators) -> None:
    """The plant's per-sample record of the same run (vscmg.csv and the run's metrics):
    one row per sample from t = 0, its last row the plant's state now, h the stored
    momentum sum_i (I_s Omega_i beta_i + G_g alpha'_i g_i) of that state, m = det(C C^T)
    of its gimbal angles; the metrics are its extremes."""
    H = pv.unit_history()
    n = units.n
    assert H.shape == (13, 1 + 3 * n + 4)
    assert np.allclose(H[:, 0], np.arange(13.0))
    assert np.array_equal(H[-1, 1 : 1 + 3 * n], pv.internal)
    assert np.allclose(H[-1, 1 + 3 * n : 4 + 3 * n], pv.stored_momentum(), atol=1e-14)
    assert min(H[:, -1]) == pytest.approx(pv.singularity_min, rel=1e-12)
    m = vscmg_metrics(pv, units)
    rpm = 60.0 / (2.0 * math.pi)
    omega = np.abs(H[:, 1 + 2 * n : 1 + 3 * n])
    assert m["peak_wheel_speed_rpm"] == pytest.approx(omega.max() * rpm, rel=1e-12)
    assert m["min_wheel_speed_rpm"] == pytest.approx(omega.min() * rpm, rel=1e-12)
    hn = np.linalg.norm(H[:, 1 + 3 * n : 4 + 3 * n], axis=1)
    assert m["peak_stored_momentum_Nms"] == pytest.approx(hn.max(), rel=1e-12)
    # the pyramid at zero gimbal angles and equal wheel speeds stores no momentum
    assert m["initial_stored_momentum_Nms"] < 1e-12 < m["peak_stored_momentum_Nms"]
    assert (m["singularity_floor"], m["wheel_speed_max_rpm"]) == pytest.approx((0.3, 5000.0))
