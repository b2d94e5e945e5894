"""Truth plant for closed-loop rendezvous simulation.

The high-fidelity two-vehicle plant (:mod:`~guidance.plant.truth`), its actuator model
(:mod:`~guidance.plant.actuators`), relative-navigation sensor model
(:mod:`~guidance.plant.sensors`), controller model mismatch
(:mod:`~guidance.plant.mismatch`), states (:mod:`~guidance.plant.state`) and docking-port
errors (:mod:`~guidance.plant.ports`).
"""

from guidance.plant.actuators import (
    ActuatorModel,
    ActuatorOutput,
    MinImpulseRule,
    NonFiniteCommandError,
)
from guidance.plant.mismatch import ControllerParams, ModelMismatch, perturb_params
from guidance.plant.ports import DockingErrors, DockingPort, docking_errors
from guidance.plant.sensors import SensorModel
from guidance.plant.state import BodyState, PlantState, RelativeState, relative_state
from guidance.plant.truth import (
    InitialConditions,
    MultistepMethod,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
    plant_ode,
)

__all__ = [
    "ActuatorModel",
    "ActuatorOutput",
    "BodyState",
    "ControllerParams",
    "DockingErrors",
    "DockingPort",
    "InitialConditions",
    "MinImpulseRule",
    "ModelMismatch",
    "MultistepMethod",
    "NonFiniteCommandError",
    "PlantState",
    "RelativeState",
    "SensorModel",
    "TruthPlant",
    "TruthPlantConfig",
    "circular_orbit",
    "docking_errors",
    "perturb_params",
    "plant_ode",
    "relative_state",
]
