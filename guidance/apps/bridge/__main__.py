"""``python -m guidance.apps.bridge SCENARIO.toml``:
fly a Basilisk-bridge scenario, print the result.

Options: ``--export-reference PATH`` writes the reference the run follows as NPZ
(``guidance.io.export.write_npz``) and exits; ``--duration S`` shortens the run. Exit status 0
when the errors stay within the stated bound, 1 otherwise, 2 on a usage or scenario error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from dynamics.errors import ArpoError


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m guidance.apps.bridge", description=__doc__)
    parser.add_argument("scenario", help="scenario TOML, or a shipped name (basilisk_bridge)")
    parser.add_argument("--export-reference", metavar="PATH", default=None)
    parser.add_argument("--duration", type=float, default=None, metavar="S")
    args = parser.parse_args(argv)
    from guidance.apps.bridge.scenario import BridgeScenario
    from guidance.scenario.shipped import resolve_scenario

    try:
        scen = BridgeScenario.from_toml(resolve_scenario(args.scenario))
        if args.duration is not None:
            scen = scen.with_options(duration_s=args.duration)
        if args.export_reference:
            from guidance.io.export import write_npz

            path = write_npz(args.export_reference, scen.reference())
            print(f"[bridge] wrote {path}")
            return 0
        result = scen.run()
    except (ArpoError, ValueError, ImportError) as exc:
        print(f"[bridge] error: {exc}", file=sys.stderr)
        return 2
    for line in result.summary():
        print(f"[bridge] {line}")
    return 0 if result.within_bound else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
