"""The Basilisk bridge on a reference from ``arpo solve``, with an ideal torque and with
Basilisk's own VSCMG effector, against the toolkit's own closed loop.

A short docking (the shipped docking_tumbling with a coarse grid and a fixed-horizon
minimum-energy objective: one IPOPT solve) is solved into a real ``arpo solve`` folder.

- Ideal torque: ``[reference] solve_dir`` flies its target-LVLH reference in Basilisk's
  inertial frame (the target orbit of its metadata) with the solved chaser (200 kg); the
  toolkit's own loop (the same tracker on ``RigidBody6DOF`` with Basilisk's gravity,
  CVODES) flies the same reference from the same state: the two flights are the same
  physics integrated twice (RK4 at 0.1 s against CVODES at 1e-13), so they agree far below
  the tracking error the stated bound allows (a frame or unit error in placing the
  reference, e.g. the LVLH rate n = 1.1e-3 rad/s left in, would part them by metres).
- VSCMG: Basilisk's ``vscmgStateEffector`` carries docking_vscmg's four units, the bridge's
  Python module runs the tracker every 0.1 s and the steering law + gimbal servo
  allocation every task step; the own loop (``VscmgChaser``, CVODES) runs the same
  allocation on the same steps. The two are then the same flight up to Basilisk's RK4
  error, which is fourth order in the task step: halving it shrinks the gap ~16x, while
  the tracking error, set by the allocation's zero-order hold, shrinks ~2x (first
  order); the singularity measure (1.185, floor 0.3) and the wheel speeds (300 rad/s)
  agree to 1e-8 and 1e-7 rad/s.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from guidance.apps.bridge.__main__ import main
from guidance.apps.bridge.scenario import AttitudeActuator, BridgeScenario
from guidance.apps.bridge.solved import load_solved_docking
from guidance.apps.bridge.vscmg_actuation import SERVO_BANDWIDTH_RAD_S, BridgeVscmg
from guidance.apps.missions.vscmg import SERVO_BANDWIDTH_RAD_S as TRUTH_PLANT_BANDWIDTH
from guidance.apps.solve import solve_scenario
from guidance.reference.trajectory import ReferenceFrame
from guidance.scenario import load_scenario, read_toml, scenario_from_dict
from guidance.validation.basilisk_sim import module_available

BSK_REASON = "Basilisk (PyPI bsk) not installed: pip install 'arpo-toolkit[validation]'"
needs_bsk = pytest.mark.skipif(not module_available("Basilisk"), reason=BSK_REASON)
ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ``arpo solve`` folder of a coarse fixed-horizon docking (one solve)."""
    raw = copy.deepcopy(read_toml(SCENARIOS / "docking_tumbling.toml"))
    raw["objective"] = {"type": "minimum_energy"}
    raw["horizon"] = {"fixed_s": 140.0}
    raw["discretisation"].update(N=12, n_substeps=2)
    raw["output"].update(plots=False, ccsds=False)
    out = tmp_path_factory.mktemp("bridge_solve") / "out"
    oc = solve_scenario(scenario_from_dict(raw, "docking_short.toml"), out,
                        progress=lambda m: None, plots=False)  # fmt: skip
    assert oc.success, oc.failure
    return out


def _bridge_file(tmp: Path, solve_dir: Path, extra: str = "") -> Path:
    path = tmp / "bridge.toml"
    path.write_text(f'[reference]\nsolve_dir = "{solve_dir}"\n[basilisk]\nsample_s = 0.5\n'
                    f"{extra}", encoding="utf-8")  # fmt: skip
    return path


# --------------------------------------------------------------------------- without Basilisk


def test_solve_folder_gives_the_reference_and_the_solved_chaser(solved: Path,
                                                                tmp_path: Path) -> None:
    """The folder's reference is target LVLH with the solved orbit (400 km circular of the
    scenario); the bridge's tracker model is the solved chaser (200 kg, diag(30, 35, 25)),
    not the bridge file's [chaser] defaults (150 kg)."""
    sd = load_solved_docking(solved)
    assert sd.reference.frame is ReferenceFrame.TARGET_LVLH
    orbit = sd.reference.target_orbit
    assert orbit is not None and orbit.elements.e == pytest.approx(0.0, abs=1e-12)
    assert sd.scenario.name == "docking_tumbling" and sd.units is None
    scen = BridgeScenario.from_toml(_bridge_file(tmp_path, solved))
    p = scen.model().params
    assert p.mass_kg == 200.0 and np.allclose(np.diag(p.inertia_kgm2), [30.0, 35.0, 25.0])
    assert scen.reference().t_span == sd.reference.t_span


def test_vscmg_chaser_is_the_scenario_s_units_without_offset_and_friction() -> None:
    """docking_vscmg's four units as Basilisk's balanced model carries them: no rotor offset,
    no friction; the whole vehicle is the scenario's 200 kg, and its locked inertia at the
    initial gimbal angles is [chaser] inertia_kgm2 up to the dropped 2 mm rotor offset
    (m_r l^2 = 8e-6 kg m^2); the on-board servo is the truth plant's."""
    units = load_scenario(SCENARIOS / "docking_vscmg.toml").actuators
    assert units is not None
    v = BridgeVscmg.from_units(units)
    assert all(u.rotor_offset == 0.0 for u in v.spacecraft.units)
    f = v.spacecraft.friction
    assert (f.gimbal_viscous, f.rotor_viscous, f.gimbal_coulomb, f.rotor_coulomb) == (0, 0, 0, 0)
    w = v.whole_vehicle()
    assert w.mass_kg == pytest.approx(200.0)
    np.testing.assert_allclose(w.inertia_kgm2, np.diag([30.0, 35.0, 25.0]), atol=1e-4)
    np.testing.assert_allclose(v.internal0[8:], 2865.0 * np.pi / 30.0, rtol=1e-12)  # rpm
    assert SERVO_BANDWIDTH_RAD_S == TRUTH_PLANT_BANDWIDTH
    # the pyramid at zero gimbal angles: m = det(C C^T) = 32/27 (the scenario's comment)
    assert v.singularity_of(v.internal0[None, :4])[0] == pytest.approx(32.0 / 27.0, rel=1e-6)


def test_new_keys_are_validated(solved: Path, tmp_path: Path) -> None:
    """attitude_actuator: a wrong name, "vscmg" without a solve folder, a solved scenario
    with an ideal torque, a control step that is not a whole number of allocation steps:
    one-line ScenarioErrors naming the key; the CLI exits 2."""
    bad = tmp_path / "bad.toml"
    bad.write_text('[chaser]\nattitude_actuator = "cmg"\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"attitude_actuator = 'cmg'.*ideal.*vscmg"):
        BridgeScenario.from_toml(bad)
    with pytest.raises(ScenarioError, match="solve_dir"):
        BridgeScenario(attitude_actuator=AttitudeActuator.VSCMG)
    with pytest.raises(ScenarioError, match="ideal torque"):
        _ = BridgeScenario(solve_dir=solved, attitude_actuator="vscmg").vscmg
    with pytest.raises(ScenarioError, match="whole multiple of allocation_step_s"):
        BridgeScenario(solve_dir=solved, attitude_actuator="vscmg", step_s=0.1,
                       allocation_step_s=0.03)  # fmt: skip
    assert main([str(bad)]) == 2
    assert main([str(SCENARIOS / "basilisk_bridge.toml"), "--attitude-actuator", "vscmg"]) == 2


# --------------------------------------------------------------------------- in Basilisk


@needs_bsk
def test_solved_reference_flies_in_basilisk_as_in_the_own_loop(solved: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str],
                                                               ) -> None:  # fmt: skip
    """8 s of the solved docking: Basilisk stays within the stated bound; Basilisk and the
    own loop are the same flight to 1e-4 m and 1e-7 rad (their worst tracking errors, a
    few cm from the uncompensated J2, agree to 1 %); the CLI prints the comparison."""
    scen = BridgeScenario.from_toml(_bridge_file(tmp_path, solved)).with_options(duration_s=8.0)
    res = scen.run()
    assert res.within_bound, res.summary()
    c = res.comparison
    assert c is not None and res.own is not None
    assert np.max(c.position_gap) < 1e-4 and np.max(c.attitude_gap) < 1e-7
    wb, wo = c.worst_basilisk, c.worst_own
    assert wb["position_error"] > 1e-3  # the J2 response, not a vacuous comparison
    assert wb["position_error"] == pytest.approx(wo["position_error"], rel=1e-2)
    assert res.run.position_error[0] < 1e-6
    assert main([str(_bridge_file(tmp_path, solved)), "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert "arpo solve folder" in out and "own loop" in out and "200 kg" in out


@needs_bsk
def test_vscmg_effector_with_the_steering_allocation_matches_the_own_loop(solved: Path) -> None:
    """4 s of the solved reference on docking_vscmg's units (the same 200 kg, diag(30, 35,
    25) vehicle), allocation steps 0.02 and 0.01 s: Basilisk and the own loop part by RK4's
    error only (gap / 16 +- 40 % when the step halves, below 1e-6 rad and 1e-6 m); the
    attitude error of the held allocation halves (first order, ratio 1.5-2.5) and stays
    below 1e-3 rad; singularity measures and wheel speeds agree to 1e-8 and 1e-7 rad/s."""
    units = load_scenario(SCENARIOS / "docking_vscmg.toml").actuators
    gaps, errors = [], []
    for h in (0.02, 0.01):
        scen = BridgeScenario(solve_dir=solved, attitude_actuator="vscmg", units=units,
                              duration_s=4.0, sample_s=0.5, allocation_step_s=h)  # fmt: skip
        res = scen.run()
        c = res.comparison
        assert c is not None and c.vscmg is not None
        assert res.within_bound, res.summary()  # the translational bound
        assert np.max(c.position_gap) < 1e-6 and np.max(c.attitude_gap) < 1e-6
        gaps.append(float(np.max(c.attitude_gap)))
        errors.append(c.worst_basilisk["attitude_error"])
        assert c.worst_own["attitude_error"] == pytest.approx(errors[-1], rel=1e-2)
        np.testing.assert_allclose(c.vscmg.singularity_basilisk, c.vscmg.singularity_own,
                                   atol=1e-8)  # fmt: skip
        assert np.min(c.vscmg.singularity_basilisk) > 1.0
        assert np.max(c.vscmg.wheel_speed_gap) < 1e-7  # rad/s
        assert res.run.command_t.size == 41  # the tracker every 0.1 s, from t = 0
    assert 10.0 < gaps[0] / gaps[1] < 25.0, gaps
    assert 1.5 < errors[0] / errors[1] < 2.5 and errors[0] < 1e-3, errors
