"""Controllers: everything that turns a measurement (or a state) into a command.

- :mod:`.base`: the closed-loop controller contract (:class:`Controller`,
  :class:`ControlDecision`), the measurement vector layout, :class:`ZeroController` and the
  :class:`PDRegulator` hold controller;
- :mod:`.se3_tracker`, :mod:`.se3_analysis`: geometric tracking on SE(3) with its stated
  rates and disturbance bounds;
- :mod:`.nmpc`, :mod:`.phases`: the docking NMPC as a controller (fallbacks) and the mission
  phases it flies (hold point, glide slope, docking point);
- :mod:`.steering`: VSCMG steering and the gimbal servo;
- :mod:`.arpos`: the ARPOS ground-simulator laws.

Importing this package does not import the heavy controllers; import their modules.
"""
