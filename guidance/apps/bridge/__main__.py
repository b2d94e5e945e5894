"""``python -m guidance.apps.bridge SCENARIO.toml``:
fly a Basilisk-bridge scenario, print the result.

Options: ``--export-reference PATH`` writes the reference the run follows as NPZ
(``guidance.io.export.write_npz``) and exits; ``--duration S`` shortens the run;
``--solve DIR`` flies the reference of an ``arpo solve`` docking folder (``[reference]
solve_dir``); ``--attitude-actuator ideal|vscmg`` overrides ``[chaser] attitude_actuator``.
Exit status 0 when the errors stay within the stated bound, 1 otherwise, 2 on a usage or
scenario error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from dynamics.errors import ArpoError


def run_bridge(scenario: str, duration_s: float | None = None,
               export_reference: str | None = None, solve_dir: str | None = None,
               attitude_actuator: str | None = None) -> int:  # fmt: skip
    """Fly (or, with ``export_reference``, export the reference of) the bridge scenario
    ``scenario`` (a file, or a shipped scenario's name); ``duration_s`` [s] shortens the
    run; ``solve_dir`` (an ``arpo solve`` docking folder) and ``attitude_actuator``
    (``ideal``, ``vscmg``) override the scenario's keys. Returns the exit status (0 within
    the bound, 1 not); errors propagate (``ArpoError``, ``ImportError`` without Basilisk,
    ``OSError``)."""
    from pathlib import Path

    from guidance.apps.bridge.scenario import AttitudeActuator, BridgeScenario
    from guidance.scenario.shipped import resolve_scenario

    scen = BridgeScenario.from_toml(resolve_scenario(scenario))
    changes: dict[str, object] = {}
    if duration_s is not None:
        changes["duration_s"] = duration_s
    if solve_dir is not None:
        changes["solve_dir"] = Path(solve_dir)
    if attitude_actuator is not None:
        changes["attitude_actuator"] = AttitudeActuator.parse(attitude_actuator,
                                                              "--attitude-actuator")
    if changes:
        scen = scen.with_options(**changes)
    if export_reference:
        from guidance.io.export import write_npz

        path = write_npz(export_reference, scen.reference())
        print(f"[bridge] wrote {path}")
        return 0
    result = scen.run()
    for line in result.summary():
        print(f"[bridge] {line}")
    return 0 if result.within_bound else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m guidance.apps.bridge", description=__doc__)
    parser.add_argument("scenario", help="scenario TOML, or a shipped name (basilisk_bridge)")
    parser.add_argument("--export-reference", metavar="PATH", default=None)
    parser.add_argument("--duration", type=float, default=None, metavar="S")
    parser.add_argument("--solve", default=None, metavar="DIR")
    parser.add_argument("--attitude-actuator", default=None, choices=("ideal", "vscmg"))
    args = parser.parse_args(argv)
    try:
        return run_bridge(args.scenario, args.duration, args.export_reference, args.solve,
                          args.attitude_actuator)
    except (ArpoError, ValueError, ImportError, OSError) as exc:
        print(f"[bridge] error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
