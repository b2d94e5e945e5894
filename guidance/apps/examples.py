"""``arpo examples`` and ``arpo schema``: what an installed toolkit ships, outside a checkout.

``arpo examples list`` prints each shipped scenario's name and one-line description;
``arpo examples copy NAME DIR [--force]`` copies one into a folder to edit (atomic; an
existing file is kept unless ``--force``). ``arpo schema`` prints the scenario file
reference (every table and key with units, ranges and defaults), the same text as the
repository's ``docs/scenario-schema.md``, generated from the code so it cannot be missing
from the wheel. The data themselves are in :mod:`guidance.scenario.shipped`.
"""

from __future__ import annotations

import argparse

# `sub` is annotated without type parameters: the API reference (pdoc) evaluates the
# annotations, and argparse._SubParsersAction is not subscriptable at run time.
# The scenario modules import the problem families (CasADi): they are imported when a
# command runs, not when the parser is built, so `arpo --help` stays instant.

__all__ = ["add_examples_parser", "add_schema_parser", "examples_table"]


def examples_table() -> str:
    """The shipped scenarios as aligned ``name  description`` lines."""
    from guidance.scenario.shipped import shipped_scenarios

    rows = shipped_scenarios()
    width = max(len(r.name) for r in rows)
    return "\n".join(f"{r.name:<{width}}  {r.description}" for r in rows)


def add_examples_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``arpo examples list|copy``."""
    p = sub.add_parser(
        "examples",
        help="list the shipped scenarios, or copy one to a folder to edit",
        description=(
            "The scenarios shipped with the toolkit. Every command that takes a SCENARIO "
            "(solve, nmpc, track, campaign, bridge) accepts a shipped name such as "
            "docking_tumbling as well as a path; copy one to change it."
        ),
    )
    actions = p.add_subparsers(title="actions", dest="action", metavar="ACTION", required=True)
    actions.add_parser("list", help="print each shipped scenario's name and description")
    cp = actions.add_parser(
        "copy",
        help="copy a shipped scenario into a folder",
        description="Copy the shipped scenario NAME to DIR/NAME.toml (DIR is created). An "
        "existing file is kept unless --force; the copy is written atomically.",
    )
    cp.add_argument("name", metavar="NAME", help="shipped scenario name (arpo examples list)")
    cp.add_argument("dir", metavar="DIR", help="destination folder (created if missing)")
    cp.add_argument("--force", action="store_true", help="overwrite DIR/NAME.toml if it exists")

    def run(args: argparse.Namespace) -> int:
        from guidance.scenario.shipped import copy_shipped

        if args.action == "list":
            print(examples_table())
            return 0
        dest = copy_shipped(args.name, args.dir, force=args.force)
        print(f"[examples] wrote {dest}")
        return 0

    p.set_defaults(handler=run)


def add_schema_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``arpo schema [--out FILE]``."""
    p = sub.add_parser(
        "schema",
        help="print the scenario file reference (every table and key, units, ranges)",
        description="Print the scenario file reference (Markdown; docs/scenario-schema.md in "
        "the repository), or write it to --out atomically.",
    )
    p.add_argument("--out", default=None, metavar="FILE", help="write it to FILE instead")

    def run(args: argparse.Namespace) -> int:
        from guidance.scenario.docs import main as write_schema

        return write_schema([] if args.out is None else [args.out])

    p.set_defaults(handler=run)
