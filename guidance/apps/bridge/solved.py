"""The reference of an ``arpo solve`` docking folder, with the scenario it was solved from.

``arpo solve SCENARIO --out DIR`` on a docking scenario writes ``DIR/reference.npz`` (the
chaser's pose in the target's LVLH frame, ``ReferenceFrame.TARGET_LVLH``, with the target's
Keplerian orbit in its metadata: :class:`~guidance.reference.TargetOrbit`) and
``DIR/manifest.json``, which records the sizes and SHA-256 of the files and the whole
scenario table. :func:`load_solved_docking` reads both back, checked
(:func:`guidance.io.folders.read_solve_manifest`), and rebuilds the scenario from the
recorded table (:func:`guidance.scenario.loader.scenario_from_dict`), so the bridge flies
the reference with the chaser the OCP was solved for: its mass and inertia (the whole
vehicle's) and, with ``[actuators] type = "vscmg"``, its units. The reference is placed in
the inertial frame Basilisk integrates in by
:class:`~guidance.reference.adapter.ReferenceAdapter` (the transport-theorem map with the
reference's own target orbit), nothing is taken from the bridge file's ``[orbit]``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dynamics.errors import ScenarioError
from dynamics.rigid_body import RigidBodyParams
from guidance.io.export import read_npz
from guidance.io.folders import check_reference_against_manifest, read_solve_manifest
from guidance.reference.trajectory import Reference, ReferenceFrame
from guidance.scenario import Scenario
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.loader import scenario_from_dict

__all__ = ["SolvedDocking", "load_solved_docking"]


@dataclass(frozen=True, eq=False)
class SolvedDocking:
    """A docking reference from ``arpo solve`` and the scenario it was solved from.

    Attributes:
        folder: the ``arpo solve`` output folder.
        reference: its ``reference.npz`` (``TARGET_LVLH``, with a ``target_orbit``).
        scenario: the scenario rebuilt from the manifest's table.
    """

    folder: Path
    reference: Reference
    scenario: Scenario
    verified: bool = False
    """Whether the solve's CVODES verification passed (the manifest's ``verified``)."""

    @property
    def chaser(self) -> RigidBodyParams:
        """The chaser's mass [kg] and inertia [kg m^2] (the whole vehicle's, body axes)."""
        spec: Any = self.scenario.spec
        chaser: RigidBodyParams = spec.chaser
        return chaser

    @property
    def units(self) -> MomentumActuators | None:
        """The scenario's momentum-exchange units (``[actuators] type``), or ``None`` for an
        ideal torque."""
        return self.scenario.actuators


def load_solved_docking(folder: str | os.PathLike[str]) -> SolvedDocking:
    """The docking reference of the ``arpo solve`` folder ``folder`` (module docstring).

    Raises:
        OutputFolderError: not a solve folder, a failed solve, a missing or changed file.
        ScenarioError: the solved scenario is not a docking, or its reference is not in the
            target's LVLH frame with a target orbit (nothing to place it in inertial space).
    """
    d = Path(folder)
    manifest = read_solve_manifest(d)
    table = manifest.get("scenario_table")
    head = manifest.get("scenario")
    kind = head.get("kind") if isinstance(head, dict) else None
    if kind != "docking" or not isinstance(table, dict):
        raise ScenarioError(
            f"{d}: the solve folder holds a {kind or 'unknown'} scenario; the bridge flies "
            "a docking reference (arpo solve on a docking scenario, e.g. docking_tumbling)"
        )
    ref = read_npz(d / "reference.npz")
    check_reference_against_manifest(d, manifest, ref)
    if ref.frame is not ReferenceFrame.TARGET_LVLH or ref.target_orbit is None:
        raise ScenarioError(
            f"{d / 'reference.npz'}: frame {ref.frame.value} without a target orbit; a docking "
            "reference is in the target's LVLH frame with the target orbit in its metadata "
            "(solve the scenario again with arpo solve)"
        )
    source = str(head.get("source") or d / "manifest.json") if isinstance(head, dict) else ""
    scenario = scenario_from_dict(table, source)
    return SolvedDocking(d, ref, scenario, manifest.get("verified") is True)
