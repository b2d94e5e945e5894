"""The wheel-speed range check shared by the VSCMG docking and slew specifications
(ocp.problems._common.check_speed_range): both refuse the same bad ranges and initial
speeds with messages naming their own fields."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from dynamics.vscmg import VscmgSpacecraft
from dynamics.vscmg_geometry import pyramid_array
from ocp.errors import OcpDefinitionError
from ocp.problems._common import Horizon, check_speed_range
from ocp.problems.slew.vscmg import VscmgSlewSpec

sys.path.insert(0, str(Path(__file__).parent))
from test_docking_vscmg import vscmg_spec  # noqa: E402

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _slew(**changes: object) -> VscmgSlewSpec:
    sc = VscmgSpacecraft(hub_mass=50.0, hub_inertia=np.diag([10.0, 12.0, 8.0]),
                         units=pyramid_array())  # fmt: skip
    kw: dict[str, object] = dict(
        spacecraft=sc, q0_wxyz=IDENTITY, qf_wxyz=IDENTITY, rotor_speed0_rad_s=300.0,
        gimbal_rate_max_rad_s=1.0, rotor_speed_bounds_rad_s=(200.0, 400.0),
        gimbal_torque_max_Nm=1.0, rotor_torque_max_Nm=0.05, horizon=Horizon.fixed(10.0),
    )  # fmt: skip
    kw.update(changes)
    return VscmgSlewSpec(**kw)  # type: ignore[arg-type]


def test_range_and_start_checked_the_same_way_in_both_specs() -> None:
    assert check_speed_range((200, 400), [300.0, 200.0], "S", "b", "w0") == (200.0, 400.0)
    for bad in ((400.0, 200.0), (200.0, float("inf")), (float("nan"), 400.0)):
        with pytest.raises(OcpDefinitionError,
                           match=r"VscmgDockingSpec\.wheel_speed_bounds_rad_s = .* finite min"):
            vscmg_spec(wheel_speed_bounds_rad_s=bad)
        with pytest.raises(OcpDefinitionError,
                           match=r"VscmgSlewSpec\.rotor_speed_bounds_rad_s = .* finite min"):
            _slew(rotor_speed_bounds_rad_s=bad)
    with pytest.raises(OcpDefinitionError, match=r"VscmgDockingSpec\.wheel_speed0_rad_s = "
                       r"\[500.0, 500.0, 500.0, 500.0\] is outside wheel_speed_bounds_rad_s "
                       r"= \(200, 400\) rad/s"):
        vscmg_spec(wheel_speed0_rad_s=500.0)
    with pytest.raises(OcpDefinitionError, match=r"VscmgSlewSpec\.rotor_speed0_rad_s = "
                       r"\[150.0, 150.0, 150.0, 150.0\] is outside rotor_speed_bounds_rad_s"):
        _slew(rotor_speed0_rad_s=150.0)
    assert vscmg_spec().wheel_speed_bounds_rad_s == (200.0, 400.0)
    assert _slew(rotor_speed_bounds_rad_s=[200, 400]).rotor_speed_bounds_rad_s == (200.0, 400.0)
