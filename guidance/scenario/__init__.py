"""Scenario files (TOML): schema, validation and loading into the problem specifications.

``load_scenario(path)`` reads a ``scenarios/*.toml`` file into a :class:`Scenario` (the
``ocp.problems`` spec of its family, the solver, output options); every error names the
file and the ``[table] key``. The tables of each family are documented in
``docs/scenario-schema.md``, generated from :mod:`guidance.scenario.sections` by
``python -m guidance.scenario.docs``.
"""

from guidance.scenario.loader import (
    OutputOptions,
    Scenario,
    ScenarioKind,
    Verification,
    load_scenario,
    read_toml,
    scenario_from_dict,
)

__all__ = [
    "OutputOptions",
    "Scenario",
    "ScenarioKind",
    "Verification",
    "load_scenario",
    "read_toml",
    "scenario_from_dict",
]
