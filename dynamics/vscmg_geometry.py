"""Standard arrays of VSCMG / reaction-wheel units (thesis §6.5; Wie, *Space Vehicle Dynamics
and Control*, 2nd ed., §7.7).

Each constructor copies the inertial properties of a ``template`` unit (inertias, masses,
rotor offset) and sets the gimbal axes, initial spin axes and mounting positions of the
array. Axes are in the spacecraft body frame; all arrays are in their zero-momentum
configuration at ``α = 0`` when every rotor spins at the same rate.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from dynamics.errors import ModelParameterError
from dynamics.validation import check_nonnegative
from dynamics.vscmg import VscmgUnit

__all__ = [
    "PYRAMID_SKEW_ANGLE_RAD",
    "SMALLSAT_UNIT",
    "orthogonal_wheels",
    "pyramid_array",
    "rooftop_array",
]

#: Classic pyramid skew angle ``acos(1/√3) ≈ 54.74°`` [rad] (nearly spherical envelope).
PYRAMID_SKEW_ANGLE_RAD = math.acos(1.0 / math.sqrt(3.0))

#: Illustrative small-satellite VSCMG: 1 kg gimbal, 2 kg rotor with I_s = 0.02 kg m^2,
#: rotor centre of mass on the gimbal axis. Axes are placeholders that the array
#: constructors replace.
SMALLSAT_UNIT = VscmgUnit(
    gimbal_axis=np.array([0.0, 0.0, 1.0]),
    spin_axis0=np.array([1.0, 0.0, 0.0]),
    gimbal_inertia=np.diag([0.010, 0.008, 0.008]),
    rotor_spin_inertia=0.020,
    rotor_transverse_inertia=0.011,
    gimbal_mass=1.0,
    rotor_mass=2.0,
)


def _rz(theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _check_angle(value: float, name: str, lo: float, hi: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and lo < v < hi):
        raise ModelParameterError(
            f"{name} = {value!r} rad is invalid: it must lie strictly between {lo:.6g} and "
            f"{hi:.6g} rad (give radians, not degrees)"
        )
    return v


def _place(
    template: VscmgUnit,
    g: NDArray[np.float64],
    b0: NDArray[np.float64],
    position: NDArray[np.float64],
) -> VscmgUnit:
    return replace(template, gimbal_axis=g, spin_axis0=b0, gimbal_position=position)


def pyramid_array(
    template: VscmgUnit = SMALLSAT_UNIT,
    skew_angle_rad: float = PYRAMID_SKEW_ANGLE_RAD,
    mount_radius_m: float = 0.0,
) -> tuple[VscmgUnit, ...]:
    """Four units with gimbal axes normal to the faces of a square pyramid (Wie §7.7.2).

    Unit ``i = 0..3`` sits at azimuth ``θ_i = i π/2`` about the body ``z`` axis:
    ``g_i = R_z(θ_i) (sin β, 0, cos β)``, ``β0_i = R_z(θ_i) (0, 1, 0)`` (the four spin axes
    cancel at ``α = 0``), gimbal centre of mass at ``mount_radius_m R_z(θ_i) e_x`` [m].
    ``skew_angle_rad`` is the face inclination ``β`` (classic ``acos(1/√3)`` ≈ 54.74°).
    """
    beta = _check_angle(skew_angle_rad, "skew_angle_rad", 0.0, math.pi / 2)
    r = check_nonnegative(mount_radius_m, "mount_radius_m", "m")
    units = []
    for i in range(4):
        Rz = _rz(i * math.pi / 2)
        g = Rz @ np.array([math.sin(beta), 0.0, math.cos(beta)])
        b0 = Rz @ np.array([0.0, 1.0, 0.0])
        units.append(_place(template, g, b0, r * (Rz @ np.array([1.0, 0.0, 0.0]))))
    return tuple(units)


def rooftop_array(
    template: VscmgUnit = SMALLSAT_UNIT,
    roof_angle_rad: float = math.pi / 4,
    mount_radius_m: float = 0.0,
) -> tuple[VscmgUnit, ...]:
    """Two pairs of parallel-gimbal units ("rooftop" / roof-type array, Wie §7.7.3).

    Pair A (units 0, 1): ``g = (sin φ, 0, cos φ)``; pair B (units 2, 3):
    ``g = (−sin φ, 0, cos φ)``, ``φ = roof_angle_rad`` the inclination of the gimbal axes from
    the body ``z`` axis. Within each pair the initial spin axes are ``±e_y`` (the pair
    cancels at ``α = 0``); each pair's momentum moves in the roof plane normal to its
    gimbal axis. Gimbal centres of mass at ``± mount_radius_m e_x`` (A at +x, B at −x),
    offset ``± mount_radius_m/2 e_y`` within a pair [m].
    """
    phi = _check_angle(roof_angle_rad, "roof_angle_rad", 0.0, math.pi / 2)
    r = check_nonnegative(mount_radius_m, "mount_radius_m", "m")
    ey = np.array([0.0, 1.0, 0.0])
    units = []
    for side in (1.0, -1.0):
        g = np.array([side * math.sin(phi), 0.0, math.cos(phi)])
        for sign in (1.0, -1.0):
            pos = np.array([side * r, sign * r / 2, 0.0])
            units.append(_place(template, g, sign * ey, pos))
    return tuple(units)


def orthogonal_wheels(
    template: VscmgUnit = SMALLSAT_UNIT, mount_radius_m: float = 0.0
) -> tuple[VscmgUnit, ...]:
    """Three units spinning about the body axes, for ``VscmgMode.REACTION_WHEEL``.

    Unit ``i`` has spin axis ``β0_i = e_i`` (at the locked gimbal angle ``α = 0``), gimbal
    axis ``e_{i+1}`` (any axis ⊥ ``e_i`` would do) and centre of mass at
    ``mount_radius_m e_i`` [m].
    """
    r = check_nonnegative(mount_radius_m, "mount_radius_m", "m")
    eye = np.eye(3)
    return tuple(_place(template, eye[(i + 1) % 3], eye[i], r * eye[i]) for i in range(3))
