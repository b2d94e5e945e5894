"""Controllers: everything that turns a measurement (or a state) into a command.

- :mod:`.base`: the closed-loop controller contract (:class:`SampledController`,
  :class:`Controller`, :class:`ControlDecision`), the measurement vector layout and
  :class:`ZeroController`;
- :mod:`.pd`: the :class:`PDRegulator` hold controller and the docking hold pose;
- :mod:`.attitude`: quaternion PD torque laws (VSCMG steering loop, mimicked spacecraft);
- :mod:`.se3_tracker`, :mod:`.se3_analysis`: geometric tracking on SE(3) with its stated
  rates and disturbance bounds;
- :mod:`.nmpc`, :mod:`.phases`: the docking NMPC as a controller (fallbacks) and the mission
  phases it flies (hold point, glide slope, docking point);
- :mod:`.steering`: VSCMG steering and the gimbal servo; :mod:`.steering_chain`: torque law
  -> steering -> servo as one controller;
- :mod:`.arpos`: the ARPOS ground-simulator laws; :mod:`.arpos_mimicking`: those laws as
  one controller of the mimicked spacecraft.

Nothing here imports :mod:`guidance.sim` (the simulators use the controllers, not back).

Importing this package does not import the heavy controllers; import their modules.
"""
