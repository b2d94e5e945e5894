"""The import rules of ``docs/architecture.md``, checked on the source (no import is executed).

1. Between packages the flow is one way: ``dynamics -> ocp -> guidance``.
2. Inside a package, each sub-unit (module or sub-package) sits in a tier; a unit imports
   only units of its own or a lower tier ("nothing imports upward"). Every unit is listed,
   so a new module has to be placed consciously.
3. The module import graph has no cycle.

Imports under ``if TYPE_CHECKING:`` are annotations only and are not counted; imports
inside functions are (they run).
"""

from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dynamics", "ocp", "guidance")

#: Which top-level packages each package may import.
ALLOWED = {"dynamics": set(), "ocp": {"dynamics"}, "guidance": {"dynamics", "ocp"}}

#: Tiers inside each package, lowest first (the table of ``docs/architecture.md``).
TIERS: dict[str, list[list[str]]] = {
    "dynamics": [
        ["errors", "hints", "layout", "attitude", "validation", "batched"],
        ["so3", "se3", "quaternion", "euler", "frames", "tracking_errors"],
        ["integrators", "lie_integrators"],
        ["gravity", "orbits"],
        [
            "rigid_body",
            "rigid_body_euler",
            "lagrange",
            "vscmg_geometry",
            "vscmg",
            "vscmg_chaser",
            "arpos",
            "cw",
            "relative_nonlinear",
            "yamanaka_ankersen",
        ],
    ],
    "ocp": [
        ["errors"],
        ["solvers", "problem", "initial_guess", "cache"],
        ["result", "nlp_cache", "jit"],
        ["stages"],
        ["assembly"],
        ["transcription"],
        ["multiple_shooting", "collocation", "phases", "mesh"],
        ["refinement"],
        ["refinement_phases"],
        ["rhc"],
        ["problems"],
    ],
    "ocp.problems": [["_common", "fuel"], ["bounds", "guesses"], ["transfer", "slew", "docking"]],
    "ocp.problems.slew": [["common"], ["rigid", "vscmg_model"], ["vscmg"]],
    "ocp.problems.docking": [
        ["model"],
        ["spec"],
        ["envelope", "schedule"],
        ["precheck"],
        ["problem"],
        ["nmpc_stage"],
        ["nmpc_types"],
        ["nmpc_reachability"],
        ["nmpc"],
        ["phased"],
        ["sequence"],
        ["refined"],
        ["vscmg_model"],
        ["vscmg"],
        ["vscmg_nmpc"],
    ],
    "ocp.rhc": [
        ["config", "layout", "riccati_qp"],
        ["declared", "gauss_newton"],
        ["mapped_nlp", "strategies"],
        ["controller"],
    ],
    "guidance": [
        ["reference"],
        ["io"],
        ["plant", "validation"],
        ["control", "navigation"],
        ["sim"],
        ["scenario"],
        ["apps"],
    ],
    "guidance.io": [["atomic"], ["export", "package_data"], ["folders"]],
    "guidance.reference": [
        ["metadata", "target_orbit", "protocol"],
        ["trajectory"],
        ["analytic", "adapter"],
    ],
    "guidance.io.export": [
        ["errors", "density"],
        ["_time", "_meta", "manifest"],
        ["_kvn", "npz", "csv_io", "refinement"],
        ["ccsds_oem"],
        ["ccsds_aem"],
    ],
    "guidance.control": [
        ["base", "se3_analysis", "phases", "arpos", "steering", "attitude", "nav_hold",
         "impulse"],
        ["pd", "steering_chain", "arpos_mimicking", "vscmg_realisation", "fault_hold"],
        ["se3_tracker", "nmpc"],
        ["vscmg_nmpc"],
    ],
    "guidance.sim": [
        ["status", "progress", "safety", "success", "log", "faults"],
        ["schedule", "options", "health"],
        ["protocol"],
        ["runner", "state_plant"],
        ["loop", "continuous", "steering_loop", "arpos_loop", "vscmg_chaser_loop"],
        ["vscmg_unit_loop"],
    ],
    "guidance.navigation": [
        ["config", "models", "mhe", "tumble"], ["sensors", "ekf", "mhe_loop"],
        ["estimator", "consistency"],
    ],
    "guidance.apps": [
        ["solve", "simulate", "animate", "bridge", "examples"],
        ["missions"],
        ["campaign"],
        ["cli"],
    ],
    "guidance.apps.bridge": [
        ["bounds", "basilisk_tracker", "solved", "vscmg_actuation"],
        ["own_loop", "basilisk_vscmg"],
        ["comparison"],
        ["scenario"],
        ["__main__"],
    ],
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _runtime_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            test = node.test
            name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
            if name == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level:
                raise AssertionError(f"{path}: relative import; write the absolute module")
            if node.module:
                found.add(node.module)

        def visit_Import(self, node: ast.Import) -> None:
            found.update(alias.name for alias in node.names)

    Visitor().visit(tree)
    return {m for m in found if m.split(".")[0] in PACKAGES}


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            graph[_module_name(path)] = _runtime_imports(path)
    return graph


GRAPH = _graph()


def _unit(package: str, module: str) -> str | None:
    prefix = package + "."
    return module[len(prefix) :].split(".")[0] if module.startswith(prefix) else None


def test_packages_import_one_way() -> None:
    bad = [
        f"{mod} imports {imp}"
        for mod, imports in GRAPH.items()
        for imp in imports
        if imp.split(".")[0] != mod.split(".")[0]
        and imp.split(".")[0] not in ALLOWED[mod.split(".")[0]]
    ]
    assert not bad, "upward imports between packages (dynamics -> ocp -> guidance):\n" + "\n".join(
        bad
    )


@pytest.mark.parametrize("package", sorted(TIERS))
def test_every_unit_has_a_tier(package: str) -> None:
    listed = {u for tier in TIERS[package] for u in tier}
    present = {
        u for mod in GRAPH if (u := _unit(package, mod)) is not None and mod != package
    }
    assert present - listed == set(), f"{package}: place these in TIERS: {present - listed}"
    assert listed - present == set(), f"{package}: listed but missing: {listed - present}"


@pytest.mark.parametrize("package", sorted(TIERS))
def test_nothing_imports_upward_inside_a_package(package: str) -> None:
    tier_of = {u: i for i, tier in enumerate(TIERS[package]) for u in tier}
    bad = []
    for mod, imports in GRAPH.items():
        src = _unit(package, mod)
        if src is None:
            continue
        for imp in imports:
            dst = _unit(package, imp)
            if dst is not None and dst != src and tier_of[dst] > tier_of[src]:
                bad.append(f"{mod} (tier {tier_of[src]}) imports {imp} (tier {tier_of[dst]})")
    assert not bad, f"upward imports inside {package}:\n" + "\n".join(bad)


def test_module_graph_has_no_cycle() -> None:
    # A package's __init__ re-exporting its own modules is downward by construction.
    edges = {
        mod: {
            imp
            for imp in imports
            if imp in GRAPH and imp != mod and not imp.startswith(mod + ".")
        }
        for mod, imports in GRAPH.items()
    }
    try:
        TopologicalSorter(edges).prepare()
    except CycleError as exc:
        pytest.fail(f"import cycle: {' -> '.join(exc.args[1])}")


def test_the_rule_catches_an_upward_import(tmp_path: Path) -> None:
    """The checker itself: an ocp module importing guidance is found."""
    src = tmp_path / "bad.py"
    src.write_text("from guidance.reference.trajectory import Reference\n")
    imports = _runtime_imports(src)
    assert imports == {"guidance.reference.trajectory"}
    guarded = tmp_path / "guarded.py"
    guarded.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from guidance.sim import X\n"
    )
    assert _runtime_imports(guarded) == set()
