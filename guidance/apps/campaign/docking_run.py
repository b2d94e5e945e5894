"""Monte-Carlo run function of the tumbling-target docking: the scenario's closed loop
(NMPC on the truth plant, ``guidance.apps.missions.run_closed_loop_scenario``) per run.

A run takes the raw scenario table (the TOML file as parsed, without ``[dispersion]``),
sets the run's dispersed and swept values at their dotted paths, validates the result
into a :class:`~guidance.scenario.Scenario` and flies it in closed loop with the run's own
noise seed. Values are in the *file's* units (``target.tumble_rate_deg_s`` in deg/s, the
loader converts). A key may end in a list index to set one component of an array entry::

    "chaser.position_lvlh_m.1" = { dist = "normal", mean = -60.0, std = 2.0 }   # y only
    "target.tumble_axis.0" = { dist = "normal", mean = 0.5, std = 0.1 }          # renormalised

Keys must name existing entries (a typo is a ``ScenarioError`` naming the key and what is
available there); :func:`check_campaign` tries them on the nominal scenario before any
run starts, so a bad key never costs a campaign.

Reproducibility: the closed loop's seed (sensor noise, ...) is drawn from the run's named
stream ``"closed_loop"`` (``RunParams.rng``, module ``guidance.apps.campaign.dispersion``), so it
is a function of the campaign seed and the run's stream alone; with common random numbers
replicate ``r`` sees the same noise at every sweep point.

The run's NPZ holds a compact trajectory: ``t`` [s], ``range_m`` (|rho|, chaser CM from
the target CM), ``port_error_m`` (true port-to-port distance) and ``delta_v_m_s``
(cumulative ``sum |phi| dt / m``) per control sample.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import ScenarioError
from dynamics.hints import Arr
from guidance.apps.campaign.dispersion import CampaignSpec, RunParams, apply_overrides
from guidance.apps.campaign.executor import RunResult

__all__ = [
    "MODES",
    "DockingRun",
    "check_campaign",
    "docking_campaign",
    "failed_and_undocked",
    "override_scenario",
    "run_seed",
]


#: Closed-loop modes of ``run_closed_loop_scenario``.
MODES = ("nmpc", "track")


def override_scenario(raw: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """Deep copy of the scenario table ``raw`` with each dotted key of ``values`` set.

    Like :func:`guidance.apps.campaign.dispersion.apply_overrides`, plus a last path part that
    is an integer indexes into an array entry (``"chaser.position_lvlh_m.2"``). A path that
    does not exist raises ``ScenarioError`` naming the key.
    """
    plain: dict[str, Any] = {}
    indexed: dict[str, tuple[str, int, Any]] = {}
    for key, value in values.items():
        head, _, last = key.rpartition(".")
        if head and last.isdigit():
            indexed[key] = (head, int(last), value)
        else:
            plain[key] = value
    out = apply_overrides(raw, plain)
    for key, (head, index, value) in indexed.items():
        node: Any = out
        for part in head.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, list):
            apply_overrides(out, {head: value})  # names the missing part of the path
            raise ScenarioError(
                f"dispersion key {key!r}: {head!r} is not an array, so it has no component "
                f"{index}"
            )
        if not 0 <= index < len(node):
            raise ScenarioError(
                f"dispersion key {key!r}: {head!r} has {len(node)} components (0 .. "
                f"{len(node) - 1})"
            )
        if isinstance(node[index], list | dict):
            raise ScenarioError(f"dispersion key {key!r} names an array or table, not a value")
        node[index] = value
    return out


def run_seed(params: RunParams) -> int:
    """The closed loop's seed of run ``params`` (module docstring): ``[0, 2^31)``."""
    return int(params.rng("closed_loop").integers(0, 2**31 - 1))


def _fingerprint(table: Mapping[str, Any]) -> str:
    blob = json.dumps(table, sort_keys=True, default=str, allow_nan=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:16]


def _trajectory(result: Any) -> dict[str, Arr]:
    """Compact per-sample log of a ``ClosedLoopResult`` (module docstring)."""
    log = result.log
    t = np.asarray(log["t_s"], dtype=float)
    rho = np.asarray(log["rel_truth"], dtype=float)[:, 0:3]
    port = np.asarray(log.column("dock.position_error_m"), dtype=float)
    phi = np.asarray(log["u_applied"], dtype=float)[:, 0:3]
    impulse = np.nan_to_num(np.linalg.norm(phi, axis=1)) * float(result.sample_time)
    cum = np.cumsum(impulse)
    total = float(cum[-1]) if cum.size else 0.0
    # the loop's delta-v divides the same impulse by the TRUE mass: scale to match it
    dv = cum * (float(result.delta_v_m_s) / total) if total > 0.0 else np.zeros_like(cum)
    return {"t": t, "range_m": np.linalg.norm(rho, axis=1), "port_error_m": port,
            "delta_v_m_s": dv}  # fmt: skip


@dataclass(frozen=True)
class DockingRun:
    """Run function: one closed-loop docking of the dispersed scenario (module docstring).

    Picklable plain data; the CasADi objects are built inside each call.

    Attributes:
        scenario: the raw scenario table (parsed TOML; a ``dispersion`` table is dropped).
        source: name of the scenario file (error messages, default scenario name).
        mode: ``"nmpc"`` (closed-loop NMPC) or ``"track"`` (tracking of the solved
            reference), as ``run_closed_loop_scenario``.
        t_final_s: simulated time limit [s] (None: the scenario's).
    """

    scenario: Mapping[str, Any] = field(repr=False)
    source: str = "scenario"
    mode: str = "nmpc"
    t_final_s: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, Mapping):
            raise ScenarioError(
                f"DockingRun: scenario must be a table, got {type(self.scenario).__name__}"
            )
        table = copy.deepcopy(dict(self.scenario))
        table.pop("dispersion", None)
        object.__setattr__(self, "scenario", table)
        if self.mode not in MODES:
            raise ScenarioError(f"DockingRun: mode {self.mode!r} is not one of {list(MODES)}")
        if self.t_final_s is not None:
            if isinstance(self.t_final_s, bool) or not isinstance(self.t_final_s, int | float):
                raise ScenarioError(f"DockingRun: t_final_s must be a number, got "
                                    f"{self.t_final_s!r}")  # fmt: skip
            if not (math.isfinite(self.t_final_s) and self.t_final_s > 0.0):
                raise ScenarioError(f"DockingRun: t_final_s = {self.t_final_s!r} must be > 0")
            object.__setattr__(self, "t_final_s", float(self.t_final_s))

    def __repr__(self) -> str:
        # stable identity for the campaign manifest without the whole table
        return (
            f"DockingRun(scenario=<sha256:{_fingerprint(self.scenario)}>, "
            f"source={self.source!r}, mode={self.mode!r}, t_final_s={self.t_final_s!r})"
        )

    def table(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The raw scenario table with ``values`` set (:func:`override_scenario`)."""
        return override_scenario(self.scenario, values)

    def scenario_for(self, params: RunParams | Mapping[str, Any]) -> Any:
        """The validated :class:`~guidance.scenario.Scenario` of a run (or of ``values``)."""
        from guidance.scenario import scenario_from_dict

        values: Mapping[str, Any] = params.values if isinstance(params, RunParams) else params
        where = f"{self.source} (run {params.run})" if isinstance(params, RunParams) else (
            self.source)
        return scenario_from_dict(self.table(values), where)

    def __call__(self, params: RunParams) -> RunResult:
        """Fly run ``params`` in closed loop; success = docked."""
        from guidance.apps.missions.run import run_closed_loop_scenario

        scenario = self.scenario_for(params)
        seed = run_seed(params)
        outcome = run_closed_loop_scenario(
            scenario, None, self.mode, seed=seed, progress=False, t_final_s=self.t_final_s
        )
        metrics: dict[str, Any] = dict(outcome.metrics())
        metrics["seed"] = seed
        faults = outcome.fault_summary()["faults"]
        if faults:  # the injected faults' kinds ([closed_loop.faults]), e.g. "dropout"
            metrics["fault_kinds"] = " ".join(f"{k}:{v}" for k, v in faults.items())
        metrics["not_docked_cause"] = outcome.not_docked_cause or ""
        status = getattr(outcome.result, "status", None)
        if status is not None:
            metrics["termination"] = str(getattr(status, "value", status))
        docked = metrics.get("docked", getattr(outcome.result, "success", False))
        return RunResult(bool(docked), metrics, _trajectory(outcome.result))


def _support(dist: Any) -> tuple[tuple[str, float], ...]:
    """The finite ends of a distribution's support: ``(("low", a), ("high", b))`` of a
    uniform law or a truncated normal (an untruncated normal has none)."""
    ends = (("low", getattr(dist, "low", None)), ("high", getattr(dist, "high", None)))
    return tuple((name, float(v)) for name, v in ends if v is not None)


def check_campaign(spec: CampaignSpec, run_fn: DockingRun) -> None:
    """Try the overrides of the first replicate at every sweep point on the scenario, then
    each end of every bounded distribution's support (the other values of run 0 kept),
    so a law that can draw an implausible value (a negative mass, a noise level beyond
    the schema's range) is refused before any run starts instead of failing runs.

    Raises:
        ScenarioError: a dispersion or sweep key names no entry of the scenario, or a
            swept value, a first drawn value or an end of a law's support makes the
            scenario or its ``[closed_loop]`` table invalid (before any run starts).
        InfeasibleSpecError: at a sweep point the first replicate can never dock (the
            thrust or torque cannot follow the tumbling port).
    """
    from guidance.scenario.closed_loop import closed_loop_config
    from ocp.errors import InfeasibleSpecError
    from ocp.problems.docking.precheck import check_closed_loop
    from ocp.problems.docking.problem import docking_model

    for i in range(spec.n_points):
        scenario = run_fn.scenario_for(spec.run_params(i))
        closed_loop_config(scenario)
        try:  # the bounds of ocp.problems.docking.precheck, before any run starts
            check_closed_loop(scenario.spec, docking_model(scenario.spec))
        except InfeasibleSpecError as exc:
            n = spec.n_points
            where = f"run {i} (sweep point {i + 1} of {n}): " if n > 1 else ""
            raise InfeasibleSpecError(f"{where}{exc}", keys=exc.keys) from None
    base = spec.run_params(0).values
    for key, dist in spec.parameters.items():
        for end, value in _support(dist):
            try:
                closed_loop_config(run_fn.scenario_for({**base, key: value}))
            except ScenarioError as exc:
                raise ScenarioError(
                    f"[dispersion.parameters] {key!r} can draw {end} = {value!r}, which the "
                    f"scenario refuses: {exc}; narrow the law's [low, high]"
                ) from exc


def _read(scenario: str | os.PathLike[str] | Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    from guidance.scenario import read_toml

    if isinstance(scenario, Mapping):
        return copy.deepcopy(dict(scenario)), "scenario"
    return read_toml(scenario), str(scenario)


def docking_campaign(
    scenario: str | os.PathLike[str] | Mapping[str, Any],
    mode: str = "nmpc",
    t_final_s: float | None = None,
    *,
    seed: int | None = None,
    extra_parameters: Mapping[str, Any] | None = None,
) -> tuple[CampaignSpec, DockingRun]:
    """The campaign of a scenario file (or parsed table) with a ``[dispersion]`` table.

    Args:
        scenario: scenario TOML path, or its parsed table.
        mode: closed-loop mode (:data:`MODES`).
        t_final_s: simulated time limit [s] (None: the scenario's).
        seed: replaces ``[dispersion] seed``.
        extra_parameters: added to (or replacing) ``[dispersion.parameters]``.

    Returns:
        ``(spec, run_fn)``; the spec's context is the scenario table without
        ``[dispersion]`` plus the mode and time limit (checked on resume). The keys have
        been tried on the scenario (:func:`check_campaign`).

    Raises:
        ScenarioError: unreadable file, no or invalid ``[dispersion]`` table, a key that
            names no scenario entry.
    """
    raw, source = _read(scenario)
    table = raw.pop("dispersion", None)
    if table is None:
        raise ScenarioError(
            f"{source}: no [dispersion] table; add one (seed, parameters, optional sweep: "
            "see guidance/apps/campaign/dispersion.py) to run a campaign"
        )
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{source}: [dispersion] must be a table")
    table = copy.deepcopy(dict(table))
    if seed is not None:
        table["seed"] = seed
    if extra_parameters:
        params = dict(table.get("parameters", {}))
        params.update(extra_parameters)
        table["parameters"] = params
    name = str(raw.get("scenario", {}).get("name") or Path(source).stem)
    run_fn = DockingRun(raw, source, mode, t_final_s)
    try:
        spec = CampaignSpec.from_dict(
            table,
            name=name,
            context={"scenario": run_fn.scenario, "mode": mode, "t_final_s": run_fn.t_final_s},
        )
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    try:
        check_campaign(spec, run_fn)
    except ScenarioError as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(source) else f"{source}: {msg}") from None
    return spec, run_fn


def failed_and_undocked(rows: Iterable[Mapping[str, Any]]) -> tuple[list[int], list[int]]:
    """Run indices that raised, and that returned without docking."""
    failed, undocked = [], []
    for r in rows:
        if r.get("status") != "ok":
            failed.append(int(r["run"]))
        elif not r.get("success"):
            undocked.append(int(r["run"]))
    return sorted(failed), sorted(undocked)
