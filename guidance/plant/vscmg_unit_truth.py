"""The VSCMG truth plant commanded at its units: thrust and the servo accelerations of the
gimbals and the wheels (the command of the NMPC on the VSCMG model,
:class:`ocp.problems.docking.vscmg_nmpc.VscmgDockingNmpc`).

Same vehicles, gravity, sensors and full VSCMG dynamics as
:class:`~guidance.plant.vscmg_truth.VscmgTruthPlant` (Euler-Poincare hub + units with rotor
offset and friction, drive limits: motor torques clipped, wheel-speed saturation,
gimbal-rate limit). The command is ``u = [phi_c (3) N, alpha'' (n), Omega' (n) rad/s^2]``
held over the sample: the thrust goes through the config's actuator model (saturation,
minimum impulse, faults; the torque slots of its outcome are zero), and the on-board loop
inside the ODE is ``motor_law(x_vscmg, [alpha'', Omega'], alpha_noise) -> [tau_g, tau_r]``
(injected by the caller; the computed-torque servo,
:func:`guidance.control.vscmg_nmpc.servo_acceleration_law`), its motor torques through the
drive limits. No steering law is involved: the NMPC's plan decides the gimbal motion.

The controller reads the units with :meth:`VscmgUnitTruthPlant.measure_units`: gimbal
angles with the gimbal-angle sensor noise, gimbal rates and wheel speeds (tachometers).
Momentum management by thruster couples is not part of this plant (the NMPC keeps the
stored momentum within its bound itself).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import as_vector, check_positive
from dynamics.vscmg import VscmgSpacecraft
from guidance.plant.state import PlantState
from guidance.plant.truth import InitialConditions, TruthPlantConfig
from guidance.plant.vscmg_chaser import VscmgDriveLimits
from guidance.plant.vscmg_truth import VscmgTruthPlant

__all__ = ["VscmgUnitTruthPlant"]


class VscmgUnitTruthPlant(VscmgTruthPlant):
    """The VSCMG truth plant commanded at its units (module docstring).

    Args: as :class:`~guidance.plant.vscmg_truth.VscmgTruthPlant` (no desaturation), with
    ``motor_law(x_vscmg, acc (2n), alpha_noise (n)) -> tau (2n)``.

    Raises:
        ModelParameterError: a motor law whose command input is not ``2 n`` entries.
    """

    def __init__(self, config: TruthPlantConfig, initial: PlantState | InitialConditions,
                 units: VscmgSpacecraft, internal0: ArrayLike, limits: VscmgDriveLimits,
                 motor_law: ca.Function, seed: int = 0) -> None:  # fmt: skip
        n = units.n if isinstance(units, VscmgSpacecraft) else 0
        if int(motor_law.size1_in(1)) != 2 * n:
            raise ModelParameterError(
                f"VscmgUnitTruthPlant: the motor law takes {motor_law.size1_in(1)} command "
                f"entries; the units' servo accelerations are {2 * n} ([alpha'', Omega'])"
            )
        super().__init__(config, initial, units, internal0, limits, motor_law, seed)
        self._unit_rng = np.random.default_rng([int(seed), 1])
        #: the servo accelerations applied over the last sample (2n) [rad/s^2]
        self.last_unit_command = np.zeros(2 * n)

    @property
    def control_size(self) -> int:
        """``3 + 2 n``: ``[phi_c, alpha'', Omega']``."""
        return 3 + 2 * self.units.n

    def measure_units(self) -> Arr:
        """``[alpha (n) + noise, alpha' (n), Omega (n)]`` now [rad, rad/s]: the gimbal angles
        with ``limits.gimbal_angle_sigma_rad`` noise (1 sigma), rates and speeds exact."""
        out = self.internal
        n = self.units.n
        sigma = self.limits.gimbal_angle_sigma_rad
        if sigma > 0.0:
            out[:n] += self._unit_rng.normal(0.0, sigma, n)
        return out

    def step(self, u_body: ArrayLike, dt: float,
             disturbance: ArrayLike | None = None) -> PlantState:  # fmt: skip
        """Hold ``[phi_c, alpha'', Omega']`` for ``dt`` [s] (module docstring)."""
        n = self.units.n
        u = as_vector(u_body, 3 + 2 * n, "u ([phi_c (3), alpha'' (n), Omega' (n)])")
        out = self.config.actuators.apply(np.concatenate([u[:3], np.zeros(3)]), dt)
        dt = check_positive(dt, "dt (sample period)", "s")
        d = np.zeros(12) if disturbance is None else as_vector(disturbance, 12, "disturbance")
        self.last_unit_command = u[3:].copy()
        return self._advance(out, u[3:], d, dt)
