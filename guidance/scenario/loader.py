"""Load a scenario TOML file into a validated :class:`Scenario` (the problem's spec, solver).

:func:`load_scenario` reads the file (``tomllib``, or ``tomli`` on Python 3.10) and hands
the table to :func:`scenario_from_dict`, which campaigns also call after applying their
overrides to :attr:`Scenario.raw`. ``[scenario] kind`` selects the family and so the
tables (:data:`guidance.scenario.sections.KIND_SECTIONS`); every table is checked by
:func:`~guidance.scenario.schema.read_section` (unknown keys, types, units, ranges), then
turned into the ``ocp.problems`` spec. Whatever is wrong, the error is ONE
:class:`~dynamics.errors.ScenarioError` line naming the file and the TOML key
(``file.toml: [keep_out] radius_m = 70 m is not smaller than ...``): the spec
constructors' own errors (which name their dataclass fields) are re-raised with the key.

A ``[dispersion]`` table (read by ``arpo campaign``) is accepted and ignored here.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
import enum
import importlib
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import ArpoError, ScenarioError
from dynamics.gravity import EARTH
from dynamics.hints import Arr, format_array
from dynamics.orbits import OrbitElements
from dynamics.quaternion import quat_from_axis_angle, quat_mul, quat_to_rot
from dynamics.rigid_body import RigidBodyParams
from dynamics.validation import check_inertia
from guidance.scenario import sections as sec
from guidance.scenario.actuators import (
    MomentumActuators,
    read_attitude_actuators,
    read_vehicle_actuators,
)
from guidance.scenario.schema import Section, read_section
from ocp.problems import (
    ActuatorLimits,
    ApproachCone,
    CaptureTolerances,
    ChaserInitialState,
    Discretisation,
    DockingObjective,
    DockingPhase,
    DockingSpec,
    HoldStation,
    Horizon,
    KeepOutZone,
    PathConstraints,
    PortGeometry,
    PrescribedTarget,
    RigidSlewSpec,
    SlewObjective,
    TargetInitialState,
    TargetOrbit,
    TerminalConditions,
    TransferObjective,
    TransferSpec,
)
from ocp.problems._common import DEFAULT_IPOPT
from ocp.problems.docking.spec import phases_outside_horizon
from ocp.problems.slew import VscmgSlewSpec
from ocp.refinement import RefinementOptions
from ocp.solvers import QpSolver, SolverConfig

__all__ = [
    "OutputOptions",
    "Scenario",
    "ScenarioKind",
    "Verification",
    "load_scenario",
    "read_toml",
    "scenario_from_dict",
]


#: Tolerance on ``| |q| - 1 |`` of a quaternion written in a scenario (then normalised).
QUATERNION_TOL = 1e-6
#: Tolerance on ``|axis . roll_reference|`` of a port (unit vectors after normalising).
PORT_TOL = 1e-6

Spec = DockingSpec | TransferSpec | RigidSlewSpec | VscmgSlewSpec


class ScenarioKind(enum.Enum):
    """Problem family of a scenario (``[scenario] kind``)."""

    DOCKING = "docking"  #: 6-DOF docking to a tumbling target (ocp.problems.DockingProblem)
    TRANSFER = "transfer"  #: translational LVLH transfer (ocp.problems.TransferProblem)
    SLEW = "slew"  #: attitude slew (ocp.problems.RigidBodySlew, or VscmgSlew with VSCMGs)


@dataclass(frozen=True)
class OutputOptions:
    """``[output]``: what ``arpo solve`` writes (see the schema)."""

    plots: bool = True
    knots_per_interval: int = 4
    ccsds: bool = True


@dataclass(frozen=True)
class Verification:
    """``[verification]``: pass criteria of the CVODES re-simulation, SI.

    Attributes:
        per_interval: CVODES output points per NLP interval.
        capture_radius_m: docking: the cone margin counts where the port distance exceeds it.
        position_tolerance_m, velocity_tolerance_m_s: terminal errors allowed.
        angle_tolerance_rad: terminal attitude error allowed (docking axis/roll, slew).
        rate_tolerance_rad_s: terminal rate error allowed (slew).
        constraint_tolerance: path constraints and limits must hold to ``-tol`` (m, or
            relative to the limit for actuators).
    """

    per_interval: int = 20
    capture_radius_m: float = 0.0
    position_tolerance_m: float = math.inf
    velocity_tolerance_m_s: float = math.inf
    angle_tolerance_rad: float = math.inf
    rate_tolerance_rad_s: float = math.inf
    constraint_tolerance: float = 1e-6


def _check_free_switch(raw: Mapping[str, Any], source: str, free: bool) -> None:
    """``[approach_cone] switch = "free"`` solves two phases (ocp.problems.docking.phased):
    refuse what those phases do not take yet, naming the keys."""
    if not free:
        return
    where = _loc(source, "[approach_cone] switch")
    objective = (raw.get("objective") or {}).get("type", "minimum_time")
    weighted_fuel = objective == "weighted" and (raw.get("objective") or {}).get(
        "fuel_weight", 0.0)  # fmt: skip
    if objective == "minimum_fuel" or weighted_fuel:
        raise ScenarioError(f"{where} = 'free' takes time or energy objectives, not a fuel "
                            "term ([objective]): use switch = 'fixed' for minimum fuel")
    if (raw.get("actuators") or {}).get("type", "ideal_torque") != "ideal_torque":
        raise ScenarioError(f"{where} = 'free' is solved with the ideal-torque chaser only: "
                            "use switch = 'fixed' with [actuators] type = 'vscmg'")
    if (raw.get("refinement") or {}).get("roll_starts", 1) != 1:
        raise ScenarioError(f"{where} = 'free' refines the two phases' own solve: remove "
                            "[refinement] roll_starts (or set it to 1), or use switch = 'fixed'")


def _refinement(raw: Mapping[str, Any], source: str,
                kind: str = "docking") -> tuple[RefinementOptions, int] | None:  # fmt: skip
    """``[refinement]``: the options and the roll starts, or ``None`` when not enabled
    (``roll_starts`` explores the docked roll: docking scenarios only)."""
    if "refinement" not in raw:
        return None
    r = _read(raw, sec.REFINEMENT, source)
    if kind != "docking" and r["roll_starts"] != 1:
        raise ScenarioError(
            f"{_loc(source, '[refinement] roll_starts')} = {r['roll_starts']} explores the "
            f"docked roll of a docking scenario; a {kind} scenario has none: remove the key "
            "(or set it to 1)"
        )
    if not r["enabled"]:
        return None
    with _at(source, "[refinement]"):
        opts = RefinementOptions(
            defect_tol=r["defect_tol"], constraint_tol=r["constraint_tol"],
            objective_rtol=r["objective_rtol"], max_iterations=r["max_iterations"],
            max_intervals=r["max_intervals"], strategy=r["strategy"],
        )  # fmt: skip
    return opts, int(r["roll_starts"])


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: the problem's spec plus everything around the solve (SI).

    Attributes:
        kind: problem family.
        name: scenario name (``[scenario] name`` or the file's stem).
        description: free text.
        epoch_utc: UTC time of ``t = 0`` (ISO-8601 with ``Z``) or ``None``.
        spec: :class:`~ocp.problems.DockingSpec`, :class:`~ocp.problems.TransferSpec` or
            :class:`~ocp.problems.RigidSlewSpec`.
        solver: the NLP solver configuration.
        solver_name: ``'ipopt'``, ``'fatrop'`` or ``'sqp'``.
        output: output options.
        verification: pass criteria of the CVODES verification.
        chaser_name, target_name: names written to the exports.
        orbit_elements: the target's inertial orbit at ``t = 0`` (docking, transfer), which
            places the LVLH frame for the OEM/AEM; ``None`` for a slew.
        chaser_mass_kg: chaser mass [kg] (docking and transfer; ``None`` for a slew).
        source: the file the scenario came from (``""`` for a dict).
        actuators: the momentum-exchange units of ``[actuators] type`` (``None`` for
            ``ideal_torque``), :mod:`guidance.scenario.actuators`.
        refinement: ``[refinement]`` (every kind) when enabled: the options and the number
            of roll starts (1 unless docking); ``None`` otherwise.
        raw: a deep copy of the parsed TOML table (campaigns apply overrides to it and
            call :func:`scenario_from_dict` again).
    """

    kind: ScenarioKind
    name: str
    description: str
    epoch_utc: str | None
    spec: Spec
    solver: SolverConfig
    solver_name: str
    output: OutputOptions
    verification: Verification
    chaser_name: str
    target_name: str
    orbit_elements: OrbitElements | None
    chaser_mass_kg: float | None
    source: str
    raw: dict[str, Any] = field(repr=False)
    actuators: MomentumActuators | None = None
    refinement: tuple[RefinementOptions, int] | None = None

    @property
    def mu_m3_s2(self) -> float:
        """Gravitational parameter of the orbit [m^3/s^2] (Earth for a slew)."""
        orbit = getattr(self.spec, "orbit", None)
        return float(orbit.mu_m3_s2) if orbit is not None else EARTH.mu

    def with_overrides(self, *, N: int | None = None, solver: str | None = None) -> Scenario:
        """The scenario with ``[discretisation] N`` and/or ``[solver] name`` replaced.

        Validated again from :attr:`raw` (errors name the key). A solver other than the
        file's starts from that solver's defaults: the file's ``[solver]`` options belong
        to the file's solver and are dropped.
        """
        raw = copy.deepcopy(self.raw)
        if N is not None:
            raw.setdefault("discretisation", {})["N"] = N
        if solver is not None and solver != self.solver_name:
            raw["solver"] = {"name": solver}
        return scenario_from_dict(raw, self.source)


# ------------------------------------------------------------------------------ helpers
def _loc(source: str, where: str) -> str:
    return f"{source}: {where}" if source else where


@contextlib.contextmanager
def _at(source: str, where: str) -> Iterator[None]:
    """Re-raise a spec constructor's error as a ScenarioError naming the TOML key."""
    try:
        yield
    except ScenarioError:
        raise
    except (ArpoError, ValueError) as exc:
        raise ScenarioError(f"{_loc(source, where)}: {exc}") from exc


def _unit_quaternion(q: Arr, source: str, where: str) -> Arr:
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > QUATERNION_TOL:
        raise ScenarioError(
            f"{_loc(source, where)} = {format_array(q)} has norm {n:.9g}; give a unit quaternion "
            f"(w, x, y, z), scalar first (|norm - 1| <= {QUATERNION_TOL:g})"
        )
    return q / n


def _direction(v: Arr, source: str, where: str) -> Arr:
    n = float(np.linalg.norm(v))
    if n <= 1e-12:
        raise ScenarioError(f"{_loc(source, where)} = {format_array(v)} is zero; give a direction")
    return v / n


def _inertia(v: Arr) -> Arr:
    return np.diag(v) if v.size == 3 else v.reshape(3, 3)


def _subtable(raw: Mapping[str, Any], name: str) -> Any:
    node: Any = raw
    for part in name.split("."):
        if not isinstance(node, Mapping):
            return None
        node = node.get(part)
    return node


def _read(raw: Mapping[str, Any], section: Section, source: str) -> dict[str, Any]:
    return read_section(_subtable(raw, section.name), section, source)


def _check_tables(raw: Mapping[str, Any], sections: tuple[Section, ...], source: str,
                  kind: str) -> None:  # fmt: skip
    """Unknown top-level tables and sub-tables (``[ports.x]``) are errors."""
    names = [s.name for s in sections]
    top = sorted({n.split(".")[0] for n in names} | set(sec.IGNORED_TABLES))
    for key, value in raw.items():
        if key in top:
            continue
        hint = difflib.get_close_matches(key, top, n=1, cutoff=0.5)
        extra = f"; did you mean [{hint[0]}]?" if hint else ""
        what = "table" if isinstance(value, Mapping) else "top-level key"
        raise ScenarioError(
            f"{_loc(source, f'[{key}]')}: unknown {what} for a {kind} scenario{extra} "
            f"(valid tables: {', '.join(top)})"
        )
    for parent in sorted({n.split(".")[0] for n in names if "." in n}):
        table = raw.get(parent)
        if table is None:
            continue
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{_loc(source, f'[{parent}]')} must be a table")
        subs = [n.split(".", 1)[1] for n in names if n.startswith(parent + ".")]
        for key, value in table.items():
            nested = isinstance(value, Mapping) or (
                isinstance(value, list) and bool(value) and isinstance(value[0], Mapping))
            if key not in subs and (nested or parent not in names):
                hint = difflib.get_close_matches(key, subs, n=1, cutoff=0.5)
                extra = f"; did you mean [{parent}.{hint[0]}]?" if hint else ""
                raise ScenarioError(
                    f"{_loc(source, f'[{parent}]')}: unknown entry {key!r}{extra} (valid: "
                    f"{', '.join(f'[{parent}.{s}]' for s in subs)})"
                )
    for s in sections:
        if "." in s.name:
            continue
        table = raw.get(s.name)
        if isinstance(table, Mapping):
            for key, value in table.items():
                if isinstance(value, Mapping) and not (s.name == "solver" and key == "options"):
                    raise ScenarioError(
                        f"{_loc(source, f'[{s.name}] {key}')} is a table; [{s.name}] has no "
                        f"sub-tables (valid keys: {', '.join(k.name for k in s.keys)})"
                    )


def _orbit(raw: Mapping[str, Any], source: str) -> tuple[TargetOrbit, OrbitElements]:
    d = _read(raw, sec.ORBIT, source)
    a = d["semi_major_axis_km"] if d["semi_major_axis_km"] is not None else (
        EARTH.radius + d["altitude_km"]
    )
    e, mu = d["eccentricity"], d["mu_m3_s2"]
    key = "semi_major_axis_km" if d["semi_major_axis_km"] is not None else "altitude_km"
    if a * (1.0 - e) <= EARTH.radius:
        raise ScenarioError(
            f"{_loc(source, f'[orbit] {key}')}: the perigee radius a (1 - e) = "
            f"{a * (1 - e) / 1e3:.6g} km is inside the Earth (radius {EARTH.radius / 1e3:g} km)"
        )
    with _at(source, f"[orbit] {key}"):
        orbit = TargetOrbit(a, e, d["true_anomaly_deg"], mu)
        elements = OrbitElements(a, e, d["inclination_deg"], d["raan_deg"],
                                 d["arg_perigee_deg"], d["true_anomaly_deg"])  # fmt: skip
    return orbit, elements


def _horizon(raw: Mapping[str, Any], source: str) -> Horizon:
    d = _read(raw, sec.HORIZON, source)
    if d["fixed_s"] is not None:
        return Horizon.fixed(d["fixed_s"])
    lo, hi, g = d["lower_s"], d["upper_s"], d["guess_s"]
    if lo is None or hi is None:
        missing = "lower_s" if lo is None else "upper_s"
        raise ScenarioError(
            f"{_loc(source, f'[horizon] {missing}')} is missing: give fixed_s, or lower_s and "
            "upper_s for a free horizon [s]"
        )
    if hi < lo:
        raise ScenarioError(
            f"{_loc(source, '[horizon] upper_s')} = {hi:g} s is below lower_s = {lo:g} s"
        )
    if g is not None and not lo <= g <= hi:
        raise ScenarioError(
            f"{_loc(source, '[horizon] guess_s')} = {g:g} s is outside [lower_s, upper_s] = "
            f"[{lo:g}, {hi:g}] s"
        )
    return Horizon.free(lo, hi, g)


def _discretisation(raw: Mapping[str, Any], source: str) -> Discretisation:
    d = _read(raw, sec.DISCRETISATION, source)
    with _at(source, "[discretisation]"):
        return Discretisation(**d)


def _solver(raw: Mapping[str, Any], source: str) -> tuple[SolverConfig, str]:
    d = _read(raw, sec.SOLVER, source)
    name, opts = d["name"], d["options"] or {}
    if d["qpsol"] is not None and name != "sqp":
        raise ScenarioError(
            f"{_loc(source, '[solver] qpsol')} = {d['qpsol']!r} is only used with name = 'sqp'"
        )
    with _at(source, "[solver] options"):
        if name == "ipopt":
            return SolverConfig.ipopt({**DEFAULT_IPOPT, **opts}), name
        if name == "fatrop":
            return SolverConfig.fatrop(opts), name
        return SolverConfig.sqp(QpSolver(d["qpsol"] or "hpipm"), opts), name


def _output(raw: Mapping[str, Any], source: str) -> OutputOptions:
    return OutputOptions(**_read(raw, sec.OUTPUT, source))


def _weights(d: dict[str, Any], names: tuple[str, ...], source: str) -> dict[str, float]:
    """The weights of a ``weighted`` objective; weights given otherwise are an error."""
    given = [n for n in names if d[n] is not None]
    if d["type"] != "weighted":
        if given:
            raise ScenarioError(
                f"{_loc(source, f'[objective] {given[0]}')} is only used with type = "
                f"'weighted' (type is {d['type']!r})"
            )
        return {}
    if not any(d[n] for n in names):
        raise ScenarioError(
            f"{_loc(source, '[objective]')}: type = 'weighted' needs at least one positive "
            f"weight among {', '.join(names)}"
        )
    return {n: float(d[n] or 0.0) for n in names}


def _needs_free_horizon(obj_type: str, has_time: bool, hz: Horizon, source: str) -> None:
    if has_time and not hz.is_free:
        raise ScenarioError(
            f"{_loc(source, '[objective] type')} = {obj_type!r} has a time term but [horizon] "
            "is fixed: replace fixed_s with lower_s and upper_s (a free horizon)"
        )


# ------------------------------------------------------------------------------ docking
def _port(raw: Mapping[str, Any], section: Section, source: str) -> PortGeometry:
    d = _read(raw, section, source)
    name = section.name
    axis = _direction(d["axis"], source, f"[{name}] axis")
    if d["roll_reference"] is None:
        with _at(source, f"[{name}]"):
            return PortGeometry(d["position_m"], axis, None, name)
    roll = _direction(d["roll_reference"], source, f"[{name}] roll_reference")
    dot = float(axis @ roll)
    if abs(dot) > PORT_TOL:
        ang = math.degrees(math.acos(max(-1.0, min(1.0, dot))))
        raise ScenarioError(
            f"{_loc(source, f'[{name}] roll_reference')} = {format_array(d['roll_reference'])} "
            f"is not perpendicular to axis = {format_array(d['axis'])} (angle {ang:.4g} deg, "
            "must be 90); give a direction on the port face"
        )
    with _at(source, f"[{name}]"):
        return PortGeometry(d["position_m"], axis, roll, name)


def _table_array(raw: Any, where: str, source: str) -> list[Mapping[str, Any]]:
    """An array of tables (``[[...]]``): a list of tables (one table is taken as one)."""
    if raw is None:
        return []
    if isinstance(raw, Mapping):
        return [raw]
    if not isinstance(raw, list) or not all(isinstance(v, Mapping) for v in raw):
        raise ScenarioError(f"{_loc(source, where)} must be an array of tables: write each "
                            f"as [{where}]")
    return raw


def _indexed(section: Section, i: int) -> Section:
    return Section(f"{section.name}[{i}]", section.keys, section.doc, True)


def _appendages(table: Any, q_t: Arr, rho0: Arr, source: str) -> tuple[KeepOutZone, ...]:
    """``[[keep_out.ellipsoids]]``: the appendage zones, each refused when the chaser
    starts inside it."""
    if not isinstance(table, Mapping):
        return ()
    out = []
    Rt = np.asarray(quat_to_rot(q_t), dtype=float)
    for i, entry in enumerate(_table_array(table.get("ellipsoids"), "[keep_out.ellipsoids]",
                                           source)):  # fmt: skip
        e = read_section(entry, _indexed(sec.KEEP_OUT_ELLIPSOID, i), source)
        where = f"[keep_out.ellipsoids[{i}]]"
        axes = np.resize(e["semi_axes_m"], 3)
        c = Rt.T @ rho0 if e["frame"] == "target_body" else rho0
        if float(np.sqrt(np.sum(((c - e["centre_m"]) / axes) ** 2))) <= 1.0 + 1e-12:
            raise ScenarioError(
                f"{_loc(source, where + ' semi_axes_m')} = {format_array(axes)} m about "
                f"centre_m = {format_array(e['centre_m'])} m contains the chaser's initial "
                "position ([chaser] position_lvlh_m): shrink or move the ellipsoid"
            )
        with _at(source, where):
            out.append(KeepOutZone(axes, e["frame"], e["margin_fraction"], e["centre_m"],
                                   e["name"]))  # fmt: skip
    names = [z.name for z in out]
    for i, n in enumerate(names):
        if n == "keep_out" or n in names[:i]:
            raise ScenarioError(
                f"{_loc(source, f'[keep_out.ellipsoids[{i}]] name')} = {n!r} is "
                f"{'reserved' if n == 'keep_out' else 'repeated'}: give each ellipsoid its "
                "own name other than 'keep_out'"
            )
    return tuple(out)


_PHASE_FLAGS = ("keep_out", "cone", "line_of_sight", "plume", "rate_limits", "attitude_error")
_PHASE_TABLES = {"keep_out": "keep_out", "cone": "approach_cone",
                 "line_of_sight": "line_of_sight", "plume": "plume",
                 "rate_limits": "rate_limits", "attitude_error": "attitude_error"}  # fmt: skip


def _phases(raw: Mapping[str, Any], source: str, cons: PathConstraints,
            horizon: Horizon) -> tuple[DockingPhase, ...]:  # fmt: skip
    """``[[phases]]``: the docking's phases (module ocp.problems.docking.sequence)."""
    out: list[DockingPhase] = []
    for i, entry in enumerate(_table_array(raw.get("phases"), "[phases]", source)):
        ph = read_section(entry, _indexed(sec.PHASES, i), source)
        where = f"[phases[{i}]]"
        flags = [f for f in _PHASE_FLAGS if ph[f]]
        for f in flags:
            if _PHASE_TABLES[f] not in raw:
                raise ScenarioError(
                    f"{_loc(source, f'{where} {f}')} = true but the scenario has no "
                    f"[{_PHASE_TABLES[f]}] table: add it or set {f} = false"
                )
        dur = np.resize(ph["duration_s"], 2)
        if dur[1] < dur[0]:
            raise ScenarioError(
                f"{_loc(source, f'{where} duration_s')} = {format_array(ph['duration_s'])} s: "
                "the upper bound is below the lower; give [lower, upper]"
            )
        hold = None
        if ph["hold_station_m"] is not None:
            with _at(source, f"{where} hold_station_m"):
                hold = HoldStation(ph["hold_station_m"], ph["hold_position_tolerance_m"],
                                   ph["hold_velocity_tolerance_m_s"])  # fmt: skip
        with _at(source, f"{where} name"):
            out.append(DockingPhase(ph["name"], ph["N"], (float(dur[0]), float(dur[1])),
                                    flags, hold))  # fmt: skip
    names = [p.name for p in out]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ScenarioError(f"{_loc(source, f'[phases[{i}]] name')} = {n!r} is repeated: "
                                "give each phase its own name")
    if out:
        bad = phases_outside_horizon(out, horizon)
        if bad is not None:
            lo, hi, h_lo, h_hi = bad
            raise ScenarioError(
                f"{_loc(source, '[phases] duration_s')}: the phases' bounds add up to "
                f"[{lo:g}, {hi:g}] s, not within [horizon] [{h_lo:g}, {h_hi:g}] s: narrow "
                "the phases' duration_s or widen the horizon"
            )
    return tuple(out)


def _phase_grid(raw: Mapping[str, Any], source: str, disc: Discretisation,
                phases: tuple[DockingPhase, ...], objective: DockingObjective,
                units: Any) -> Discretisation:  # fmt: skip
    """The discretisation of a phased docking (N: the phases' sum), refusing what the
    phases do not take yet, naming the keys."""
    total = sum(p.N for p in phases)
    given = (raw.get("discretisation") or {}).get("N")
    if given is not None and given != total:
        raise ScenarioError(
            f"{_loc(source, '[discretisation] N')} = {given} but the [[phases]] have {total} "
            "intervals in all: remove N (it becomes their sum) or make them agree"
        )
    refused = (
        ("[objective] type", objective.fuel_weight > 0.0, "takes time or energy objectives, "
         "not a fuel term"),
        ("[actuators] type", units is not None, "is solved with the ideal-torque chaser only"),
        ("[refinement] roll_starts", (raw.get("refinement") or {}).get("roll_starts", 1) != 1,
         "starts from its single grid's homotopy: remove roll_starts (or set it to 1)"),
        ("[approach_cone] switch", (raw.get("approach_cone") or {}).get("switch") == "free",
         "already places every phase's duration; remove switch = 'free'"),
    )  # fmt: skip
    for key, bad, why in refused:
        if bad:
            raise ScenarioError(f"{_loc(source, key)}: a docking with [[phases]] {why}")
    return dataclasses.replace(disc, N=total)


def _docking(raw: Mapping[str, Any], source: str) -> tuple[DockingSpec, dict[str, Any]]:
    orbit, elements = _orbit(raw, source)
    c = _read(raw, sec.DOCKING_CHASER, source)
    t = _read(raw, sec.DOCKING_TARGET, source)
    with _at(source, "[chaser] inertia_kgm2"):
        chaser = RigidBodyParams(c["mass_kg"], _inertia(c["inertia_kgm2"]), c["name"])
    with _at(source, "[target] inertia_kgm2"):
        target: RigidBodyParams | PrescribedTarget = (
            PrescribedTarget(_inertia(t["inertia_kgm2"]), None, t["name"])
            if t["mass_kg"] is None
            else RigidBodyParams(t["mass_kg"], _inertia(t["inertia_kgm2"]), t["name"])
        )
    qc = _unit_quaternion(c["q_lvlh_wxyz"], source, "[chaser] q_lvlh_wxyz")
    qt = _unit_quaternion(t["q_lvlh_wxyz"], source, "[target] q_lvlh_wxyz")
    if t["rate_deg_s"] is not None:
        w_t = t["rate_deg_s"]
    else:
        w_t = t["tumble_rate_deg_s"] * _direction(t["tumble_axis"], source,
                                                  "[target] tumble_axis")  # fmt: skip
    with _at(source, "[chaser] position_lvlh_m"):
        cs = ChaserInitialState(c["position_lvlh_m"], c["velocity_lvlh_m_s"], qc,
                                c["rate_deg_s"], c["rates_frame"])  # fmt: skip
    with _at(source, "[target] rate_deg_s"):
        ts = TargetInitialState(qt, w_t, t["rates_frame"])
    pc = _port(raw, sec.PORT_CHASER, source)
    pt = _port(raw, sec.PORT_TARGET, source)
    a = _read(raw, sec.DOCKING_ACTUATORS, source)
    with _at(source, "[actuators]"):
        act = ActuatorLimits(a["thrust_max_N"], a["torque_max_Nm"], a["thrust_limit"],
                             a["torque_limit"])  # fmt: skip
    units = read_vehicle_actuators(a, chaser.mass_kg, np.asarray(chaser.inertia_kgm2), source)
    if units is not None and units.type.value != "vscmg":
        raise ScenarioError(
            f"{_loc(source, '[actuators] type')} = {units.type.value!r}: a docking scenario's "
            "closed loop realises its torque with 'vscmg' units (or 'ideal_torque'); use one "
            "of them"
        )
    keep_out, ko_key = None, "[keep_out]"
    ko_table = raw.get("keep_out")
    ko_main = ({k: v for k, v in ko_table.items() if k != "ellipsoids"}
               if isinstance(ko_table, Mapping) else ko_table)  # fmt: skip
    appendages = _appendages(ko_table, qt, np.asarray(cs.position_lvlh_m), source)
    if "keep_out" in raw and (ko_main or not appendages):
        k = read_section(ko_main, sec.KEEP_OUT, source)
        key = "radius_m" if k["radius_m"] is not None else "semi_axes_m"
        axes = np.full(3, k["radius_m"]) if k["radius_m"] is not None else k["semi_axes_m"]
        rho = np.asarray(cs.position_lvlh_m)
        sep = float(np.linalg.norm(rho))
        c_frame = np.asarray(quat_to_rot(qt), dtype=float).T @ rho if (
            k["frame"] == "target_body") else rho
        level = float(np.sqrt(np.sum((c_frame / axes) ** 2)))
        if level <= 1.0 + 1e-12:  # inside or on the surface
            size = f"{k['radius_m']:g} m" if key == "radius_m" else f"{format_array(axes)} m"
            raise ScenarioError(
                f"{_loc(source, f'[keep_out] {key}')} = {size} is not smaller than the initial "
                f"separation {sep:.6g} m ([chaser] position_lvlh_m): the chaser would start "
                "inside the keep-out region"
            )
        ko_key = f"[keep_out] {key}"
        with _at(source, ko_key):
            keep_out = KeepOutZone(axes, k["frame"], k["margin_fraction"])
    # without a cone there is no final phase: the keep-out holds up to node N - 1
    cone, fraction, free_switch = None, 0.0, False
    if "approach_cone" in raw:
        ac = _read(raw, sec.APPROACH_CONE, source)
        if ac["margin_deg"] >= ac["half_angle_deg"]:
            raise ScenarioError(
                f"{_loc(source, '[approach_cone] margin_deg')} = "
                f"{math.degrees(ac['margin_deg']):g} deg must be smaller than half_angle_deg = "
                f"{math.degrees(ac['half_angle_deg']):g} deg (the tightened cone would be "
                "empty); lower margin_deg or widen the cone"
            )
        with _at(source, "[approach_cone] margin_deg"):
            cone = ApproachCone(ac["half_angle_deg"], ac["margin_deg"], ac["smoothing_m"])
        fraction = ac["final_phase_fraction"]
        free_switch = ac["switch"] == "free"
        _check_free_switch(raw, source, free_switch)
    rl = _read(raw, sec.RATE_LIMITS, source)
    los = (_read(raw, sec.LINE_OF_SIGHT, source)["half_angle_deg"] if "line_of_sight" in raw
           else None)  # fmt: skip
    plume = _read(raw, sec.PLUME, source) if "plume" in raw else None
    att, att_margin = None, math.radians(1.0)
    if "attitude_error" in raw:
        ae = _read(raw, sec.ATTITUDE_ERROR, source)
        att, att_margin = ae["max_deg"], ae["margin_deg"]
        if att_margin >= att:
            raise ScenarioError(
                f"{_loc(source, '[attitude_error] margin_deg')} = {math.degrees(att_margin):g} "
                f"deg must be smaller than max_deg = {math.degrees(att):g} deg (the tightened "
                "limit would be empty); lower margin_deg"
            )
    constraints = PathConstraints(keep_out, cone, fraction,
                                  keep_out_ellipsoids=appendages,
                                  attitude_error_max_rad=att,
                                  attitude_error_margin_rad=att_margin,
                                  body_rate_max_rad_s=rl["body_rate_max_deg_s"],
                                  relative_rate_max_rad_s=rl["relative_rate_max_deg_s"],
                                  line_of_sight_half_angle_rad=los,
                                  free_switch=free_switch,
                                  plume_half_angle_rad=None if plume is None
                                  else plume["half_angle_deg"],
                                  plume_range_m=None if plume is None
                                  else plume["range_m"])  # fmt: skip
    o = _read(raw, sec.DOCKING_OBJECTIVE, source)
    weights = _weights(o, ("time_weight", "fuel_weight", "energy_weight"), source)
    reg = o["regularisation"]
    if reg is not None and o["type"] not in ("minimum_time", "minimum_fuel"):
        raise ScenarioError(
            f"{_loc(source, '[objective] regularisation')} is only used with minimum_time or "
            f"minimum_fuel (type is {o['type']!r})"
        )
    if o["type"] == "minimum_time":
        objective = DockingObjective.minimum_time(reg or 0.0)
    elif o["type"] == "minimum_fuel":
        objective = DockingObjective.minimum_fuel(0.01 if reg is None else reg, o["fuel_norm"])
    elif o["type"] == "minimum_energy":
        objective = DockingObjective.minimum_energy()
    else:
        objective = DockingObjective(**weights, fuel_norm=o["fuel_norm"])
    horizon = _horizon(raw, source)
    _needs_free_horizon(o["type"], objective.time_weight > 0.0, horizon, source)
    m = _read(raw, sec.DOCKING_MODEL, source)
    if m["relative_motion"] == "cw" and orbit.eccentricity > 0.0:
        raise ScenarioError(
            f"{_loc(source, '[model] relative_motion')} = 'cw' needs a circular orbit but "
            f"[orbit] eccentricity = {orbit.eccentricity:g}; use 'nonlinear'"
        )
    te = _read(raw, sec.DOCKING_TERMINAL, source)
    with _at(source, "[terminal]"):
        terminal = TerminalConditions(te["set"], CaptureTolerances(
            te["position_tolerance_m"], te["velocity_tolerance_m_s"],
            te["angle_tolerance_deg"], te["rate_tolerance_deg_s"], te["shape"]))  # fmt: skip
    if terminal.needs_roll:
        for port, key in ((pc, "ports.chaser"), (pt, "ports.target")):
            if not port.has_roll_reference:
                raise ScenarioError(
                    f"{_loc(source, f'[{key}] roll_reference')} is missing: [terminal] set = "
                    f"{te['set']!r} aligns the roll; give a unit vector on the port face or "
                    "use set = 'port_axis' (or 'port')"
                )
    disc = _discretisation(raw, source)
    phases = _phases(raw, source, constraints, horizon)
    if phases:
        disc = _phase_grid(raw, source, disc, phases, objective, units)
    with _at(source, ko_key):  # the spec's remaining check: the inflated keep-out region
        spec = DockingSpec(
            orbit=orbit, chaser=chaser, target=target, chaser_state=cs, target_state=ts,
            chaser_port=pc, target_port=pt, actuators=act, horizon=horizon,
            objective=objective, constraints=constraints,
            discretisation=disc, model=m["relative_motion"],
            target_gravity_gradient=m["target_gravity_gradient"],
            chaser_gravity_gradient=m["chaser_gravity_gradient"], terminal=terminal,
            attitude_frame_rotation=m["attitude_frame_rotation"], phases=phases,
        )  # fmt: skip
    v = _read(raw, sec.DOCKING_VERIFICATION, source)
    ver = Verification(
        per_interval=v["per_interval"], capture_radius_m=v["capture_radius_m"],
        position_tolerance_m=v["position_tolerance_m"],
        velocity_tolerance_m_s=v["velocity_tolerance_m_s"],
        angle_tolerance_rad=v["angle_tolerance_deg"],
    )  # fmt: skip
    extra = {"elements": elements, "chaser": c["name"], "target": t["name"],
             "mass": c["mass_kg"], "verification": ver, "actuators": units}  # fmt: skip
    return spec, extra


# ------------------------------------------------------------------------------ transfer
def _transfer(raw: Mapping[str, Any], source: str) -> tuple[TransferSpec, dict[str, Any]]:
    orbit, elements = _orbit(raw, source)
    c = _read(raw, sec.TRANSFER_CHASER, source)
    t = _read(raw, sec.TRANSFER_TARGET, source)
    f = _read(raw, sec.TRANSFER_FINAL, source)
    a = _read(raw, sec.TRANSFER_ACTUATORS, source)
    o = _read(raw, sec.TRANSFER_OBJECTIVE, source)
    weights = _weights(o, ("time_weight", "energy_weight", "fuel_weight"), source)
    if o["type"] == "minimum_time":
        objective = TransferObjective.minimum_time()
    elif o["type"] == "minimum_fuel":
        objective = TransferObjective.minimum_fuel(o["fuel_norm"])
    elif o["type"] == "minimum_energy":
        objective = TransferObjective.minimum_energy()
    else:
        objective = TransferObjective(**weights, fuel_norm=o["fuel_norm"])
    horizon = _horizon(raw, source)
    _needs_free_horizon(o["type"], objective.time_weight > 0.0, horizon, source)
    thrust = a["thrust_max_N"]
    if thrust is None and objective.time_weight > 0.0:
        raise ScenarioError(
            f"{_loc(source, '[actuators] thrust_max_N')} is missing: a time objective needs a "
            "thrust limit (without one the minimum time is 0)"
        )
    if thrust is not None and a["thrust_limit"] == "norm" and thrust.size != 1:
        raise ScenarioError(
            f"{_loc(source, '[actuators] thrust_max_N')}: a 'norm' thrust_limit takes one "
            f"number, got {thrust.size}"
        )
    accel = None if thrust is None else thrust / c["mass_kg"]
    model = _read(raw, sec.TRANSFER_MODEL, source)["relative_motion"]
    if model == "cw" and orbit.eccentricity > 0.0:
        raise ScenarioError(
            f"{_loc(source, '[model] relative_motion')} = 'cw' needs a circular orbit but "
            f"[orbit] eccentricity = {orbit.eccentricity:g}; use 'nonlinear'"
        )
    x0 = np.concatenate([c["position_lvlh_m"], c["velocity_lvlh_m_s"]])
    xf = np.concatenate([f["position_lvlh_m"], f["velocity_lvlh_m_s"]])
    with _at(source, "[objective]"):
        spec = TransferSpec(orbit, x0, xf, horizon, objective, accel, a["thrust_limit"],
                            model, _discretisation(raw, source))  # fmt: skip
    v = _read(raw, sec.TRANSFER_VERIFICATION, source)
    ver = Verification(per_interval=v["per_interval"],
                       position_tolerance_m=v["position_tolerance_m"],
                       velocity_tolerance_m_s=v["velocity_tolerance_m_s"])  # fmt: skip
    extra = {"elements": elements, "chaser": c["name"], "target": t["name"],
             "mass": c["mass_kg"], "verification": ver}  # fmt: skip
    return spec, extra


# ------------------------------------------------------------------------------ slew
def _slew_actuators(
    raw: Mapping[str, Any], s: dict[str, Any], source: str
) -> tuple[dict[str, Any], MomentumActuators | None]:
    """``[actuators]``: the ideal torque limit, or the momentum-exchange units."""
    a = _read(raw, sec.SLEW_ACTUATORS, source)
    given = set(_subtable(raw, "actuators") or {})
    units = read_attitude_actuators(a, s["mass_kg"], _inertia(s["inertia_kgm2"]), source)
    if units is None:
        if a["torque_max_Nm"] is None:
            raise ScenarioError(
                f"{_loc(source, '[actuators] torque_max_Nm')} is missing: type = "
                "'ideal_torque' needs the per-axis torque limit, one number or 3 [N m]"
            )
        extra = sorted(given - {"type", "torque_max_Nm"})
        if extra:
            raise ScenarioError(
                f"{_loc(source, f'[actuators] {extra[0]}')} describes momentum-exchange "
                "units but type = 'ideal_torque'; set type = 'vscmg' (or 'reaction_wheels', "
                "'cmg') or remove it"
            )
        return a, None
    if a["torque_max_Nm"] is not None:
        raise ScenarioError(
            f"{_loc(source, '[actuators] torque_max_Nm')} is the limit of type = "
            f"'ideal_torque', not of {units.type.value!r}: bound the units with "
            "gimbal_torque_max_Nm, wheel_torque_max_Nm, gimbal_rate_max_deg_s, "
            "wheel_speed_max_rpm"
        )
    if units.type.value != "vscmg":
        raise ScenarioError(
            f"{_loc(source, '[actuators] type')} = {units.type.value!r}: the slew OCP is "
            "solved for 'ideal_torque' and 'vscmg' (ocp.problems.VscmgSlew, gimbal and wheel "
            "motors); use one of them"
        )
    return a, units


def _vscmg_slew_spec(
    units: MomentumActuators, q0: Arr, qf: Arr, w0: Arr, wf: Arr, objective: SlewObjective,
    horizon: Horizon, raw: Mapping[str, Any], source: str,
) -> VscmgSlewSpec:  # fmt: skip
    for name, w in (("[initial] rate_deg_s", w0), ("[final] rate_deg_s", wf)):
        if np.any(w != 0.0):
            raise ScenarioError(
                f"{_loc(source, name)} = {format_array(np.degrees(w))} deg/s: the VSCMG slew is "
                "rest to rest; give [0, 0, 0]"
            )
    with _at(source, "[actuators]"):
        return VscmgSlewSpec(
            units.nlp_spacecraft, q0, qf, rotor_speed0_rad_s=units.wheel_speed0_rad_s,
            gimbal_rate_max_rad_s=units.gimbal_rate_max_rad_s,
            rotor_speed_bounds_rad_s=units.wheel_speed_bounds_rad_s,
            gimbal_torque_max_Nm=units.gimbal_torque_max_Nm,
            rotor_torque_max_Nm=units.wheel_torque_max_Nm, horizon=horizon,
            gimbal0_rad=units.gimbal0_rad,
            gimbal_accel_max_rad_s2=units.gimbal_accel_max_rad_s2,
            rotor_accel_max_rad_s2=units.wheel_accel_max_rad_s2,
            singularity_floor=units.singularity_floor or None,
            singularity_weight=units.singularity_weight, objective=objective,
            discretisation=_discretisation(raw, source), truth_spacecraft=units.spacecraft,
            midpoint_checks=True, limit_backoff=units.limit_backoff,
        )  # fmt: skip


def _slew(
    raw: Mapping[str, Any], source: str
) -> tuple[RigidSlewSpec | VscmgSlewSpec, dict[str, Any]]:
    s = _read(raw, sec.SLEW_SPACECRAFT, source)
    i0 = _read(raw, sec.SLEW_INITIAL, source)
    fi = _read(raw, sec.SLEW_FINAL, source)
    with _at(source, "[spacecraft] inertia_kgm2"):
        check_inertia(_inertia(s["inertia_kgm2"]), "inertia")
    a, units = _slew_actuators(raw, s, source)
    o = _read(raw, sec.SLEW_OBJECTIVE, source)
    q0 = _unit_quaternion(i0["q_wxyz"], source, "[initial] q_wxyz")
    if fi["q_wxyz"] is not None:
        qf = _unit_quaternion(fi["q_wxyz"], source, "[final] q_wxyz")
    else:
        if fi["rotation_axis"] is None or fi["rotation_deg"] is None:
            missing = "rotation_axis" if fi["rotation_axis"] is None else "rotation_deg"
            raise ScenarioError(
                f"{_loc(source, f'[final] {missing}')} is missing: give q_wxyz, or "
                "rotation_axis and rotation_deg"
            )
        e = _direction(fi["rotation_axis"], source, "[final] rotation_axis")
        dq = np.asarray(quat_from_axis_angle(e, fi["rotation_deg"]), dtype=float).reshape(4)
        qf = np.asarray(quat_mul(q0, dq), dtype=float).reshape(4)
    w0, wf = i0["rate_deg_s"], fi["rate_deg_s"]
    if abs(float(q0 @ qf)) > 1.0 - 1e-15 and np.allclose(w0, 0.0) and np.allclose(wf, 0.0):
        raise ScenarioError(
            f"{_loc(source, '[final] q_wxyz')}: the final attitude equals the initial one and "
            "both rates are zero: there is nothing to slew"
        )
    weights = _weights(o, ("time_weight", "energy_weight"), source)
    if o["type"] == "minimum_time":
        objective = SlewObjective.minimum_time()
    elif o["type"] == "minimum_energy":
        objective = SlewObjective.minimum_energy()
    else:
        objective = SlewObjective(**weights)
    horizon = _horizon(raw, source)
    _needs_free_horizon(o["type"], objective.time_weight > 0.0, horizon, source)
    spec: RigidSlewSpec | VscmgSlewSpec
    if units is not None:
        spec = _vscmg_slew_spec(units, q0, qf, w0, wf, objective, horizon, raw, source)
    else:
        with _at(source, "[spacecraft] inertia_kgm2"):
            spec = RigidSlewSpec(_inertia(s["inertia_kgm2"]), q0, qf, a["torque_max_Nm"],
                                 horizon, w0, wf, objective,
                                 _discretisation(raw, source))  # fmt: skip
    v = _read(raw, sec.SLEW_VERIFICATION, source)
    ver = Verification(per_interval=v["per_interval"],
                       angle_tolerance_rad=v["attitude_tolerance_deg"],
                       rate_tolerance_rad_s=v["rate_tolerance_deg_s"])  # fmt: skip
    extra = {"elements": None, "chaser": s["name"], "target": "", "mass": None,
             "verification": ver, "actuators": units}  # fmt: skip
    return spec, extra


_BUILDERS: dict[str, Any] = {"docking": _docking, "transfer": _transfer, "slew": _slew}


# ------------------------------------------------------------------------------ public
def scenario_from_dict(table: Mapping[str, Any], source: str = "") -> Scenario:
    """Validate a parsed scenario table (``tomllib.load`` output) into a :class:`Scenario`.

    ``source`` names the file in error messages (and gives the default scenario name).

    Raises:
        ScenarioError: one line naming the file and the ``[table] key`` at fault.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{_loc(source, 'scenario')}: expected a table, got "
                            f"{type(table).__name__}")  # fmt: skip
    head = read_section(table.get("scenario"), sec.SCENARIO, source)
    kind = head["kind"]
    sections = sec.KIND_SECTIONS[kind]
    _check_tables(table, sections, source, kind)
    spec, extra = _BUILDERS[kind](table, source)
    solver, solver_name = _solver(table, source)
    epoch = head["epoch_utc"]
    if epoch is not None:
        from guidance.reference.metadata import normalize_epoch_utc

        with _at(source, "[scenario] epoch_utc"):
            epoch = normalize_epoch_utc(epoch)
    name = head["name"] if head["name"] is not None else (Path(source).stem if source else kind)
    return Scenario(
        kind=ScenarioKind(kind), name=name, description=head["description"] or "",
        epoch_utc=epoch, spec=spec, solver=solver, solver_name=solver_name,
        output=_output(table, source),
        verification=extra["verification"], chaser_name=extra["chaser"],
        target_name=extra["target"], orbit_elements=extra["elements"],
        chaser_mass_kg=extra["mass"], source=source, raw=copy.deepcopy(dict(table)),
        actuators=extra.get("actuators"),
        refinement=_refinement(table, source, kind),
    )  # fmt: skip


def _toml_module() -> Any:
    for name in ("tomllib", "tomli"):
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError:
            continue
    raise ScenarioError(  # pragma: no cover - Python 3.10 without tomli
        "reading a TOML scenario needs Python >= 3.11 (tomllib) or the tomli package"
    )


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The parsed TOML table of ``path`` (``ScenarioError`` if unreadable or not TOML)."""
    src = Path(path)
    toml = _toml_module()
    try:
        text = src.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{src}: cannot read the scenario file: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{src}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
            "a scenario is a TOML text file: save it as UTF-8"
        ) from exc
    try:
        return dict(toml.loads(text))
    except toml.TOMLDecodeError as exc:
        raise ScenarioError(f"{src}: not valid TOML: {exc}") from exc


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate the scenario file ``path`` (module docstring)."""
    return scenario_from_dict(read_toml(path), str(path))
