"""``[actuators]`` of momentum-exchange units (guidance.scenario.actuators).

The scenario builds its units with the array constructors of dynamics.vscmg_geometry (Wie,
*Space Vehicle Dynamics and Control*, sec. 7.7), nothing re-derived: the pyramid's gimbal
axes are the face normals R_z(i pi/2) (sin beta, 0, cos beta), its spin axes cancel at zero
gimbal angles (zero momentum); the type selects the VscmgMode; the NLP model drops the
mounting offsets that the verification model keeps.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from dynamics.vscmg import VscmgMode
from guidance.scenario import read_toml, scenario_from_dict

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "slew_vscmg.toml"


def _load(**actuators: Any) -> Any:
    raw = read_toml(SCENARIO)
    raw["actuators"].update(actuators)
    return scenario_from_dict(raw, "s.toml")


def test_pyramid_units_are_the_face_normals_with_zero_momentum_at_rest() -> None:
    sc = _load(skew_angle_deg=60.0)
    units = sc.actuators.spacecraft.units
    beta = math.radians(60.0)
    for i, u in enumerate(units):
        c, s = math.cos(i * math.pi / 2), math.sin(i * math.pi / 2)
        g = np.array([c * math.sin(beta), s * math.sin(beta), math.cos(beta)])
        np.testing.assert_allclose(u.gimbal_axis, g, atol=1e-12)
        assert abs(float(u.gimbal_axis @ u.spin_axis0)) < 1e-12
    np.testing.assert_allclose(sum(u.spin_axis0 for u in units), 0.0, atol=1e-12)
    # equal wheel speeds at zero gimbal angles: the units store no momentum, so the
    # inertial angular momentum of the spacecraft at rest is zero (thesis eq. 66)
    model = sc.actuators.spacecraft
    x = model.state(alpha=0.0, gamma_dot=sc.actuators.wheel_speed0_rad_s)
    H = np.asarray(model.momenta(x, np.zeros(model.np))[1], dtype=float).ravel()
    np.testing.assert_allclose(H, 0.0, atol=1e-12)


def test_units_keep_their_offsets_in_the_verification_model_only() -> None:
    sc = _load(rotor_offset_m=0.01, mount_radius_m=0.2)
    full, nlp = sc.actuators.spacecraft, sc.actuators.nlp_spacecraft
    assert all(u.rotor_offset == 0.01 for u in full.units)
    assert all(np.linalg.norm(u.gimbal_position) == pytest.approx(0.2) for u in full.units)
    assert all(u.rotor_offset == 0.0 and not np.any(u.gimbal_position) for u in nlp.units)
    assert sc.spec.truth_spacecraft is full and sc.spec.spacecraft is nlp
    # the offset wheel adds m_r l^2 about the transverse axes: the full locked inertia is
    # larger than the NLP model's (parallel-axis theorem)
    J_full = np.asarray(full.mass_matrix(np.zeros(4)), dtype=float)[:3, :3]
    J_nlp = np.asarray(nlp.mass_matrix(np.zeros(4)), dtype=float)[:3, :3]
    assert np.all(np.linalg.eigvalsh(J_full - J_nlp) > -1e-12)
    assert np.trace(J_full - J_nlp) > 0.0


def test_custom_axes_are_normalised_and_type_vscmg_frees_gimbals_and_wheels() -> None:
    g = [0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 2.0, 0.0, 0.0, 0.0, 2.0, 0.0]
    b = [3.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 3.0, 3.0, 0.0, 0.0]
    sc = _load(geometry="custom", gimbal_axes=g, spin_axes=b, singularity_floor=0.0)
    model = sc.actuators.spacecraft
    assert model.mode is VscmgMode.VSCMG and model.n == 4
    np.testing.assert_allclose(model.units[2].gimbal_axis, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(model.units[1].spin_axis0, [0.0, 1.0, 0.0])


def test_reaction_wheels_and_cmg_are_momentum_units_but_not_slew_actuators() -> None:
    raw = read_toml(SCENARIO)
    for kind, geometry in (("reaction_wheels", "orthogonal"), ("cmg", "pyramid")):
        raw["actuators"].update(type=kind, geometry=geometry)
        with pytest.raises(ScenarioError, match=f"type = '{kind}'.*'ideal_torque' and 'vscmg'"):
            scenario_from_dict(raw, "s.toml")
