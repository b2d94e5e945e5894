"""The ``[closed_loop.faults]`` table: faults injected into a closed-loop run.

The keys are declared in :data:`guidance.scenario.sections.FAULT_SECTIONS` (units in the
names, ranges, descriptions; ``docs/scenario-schema.md``). Each fault kind is an array of
tables (several windows per kind)::

    [closed_loop.faults]
    random_count = 1                      # plus one seeded random fault per run

    [[closed_loop.faults.dropout]]        # measurements NaN for 5 s
    t_start_s = 40.0
    t_end_s = 45.0

    [[closed_loop.faults.stuck_thruster]]
    axis = "y"
    t_start_s = 80.0
    force_N = 0.0                         # failed off

:func:`read_faults` validates the table (one :class:`~dynamics.errors.ScenarioError` line
naming the file, the table with its index and the key) and draws the random faults: the
draw uses a PCG64 stream seeded with ``SeedSequence([seed, FAULT_STREAM])`` of the run's
sensor seed, so a seed reproduces a run's faults exactly, and a campaign (which gives each
run its own seed) draws a new set per run. Each drawn fault picks its kind (uniformly among
the seven unless ``random_kind`` names one), a start time uniform in
``random_t_start_s``, and its size: a window length uniform in ``random_duration_s``; a
bias jump uniform in ``+-random_bias_*`` per axis; a stuck thruster on a uniform body axis,
failed off (0 N) or stuck at a force uniform in ``+-random_stuck_force_fraction`` of the
axis limit with probability 1/2 each; a saturation with force and torque fractions drawn
independently, uniform in ``random_derating_fraction``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dynamics.errors import ArpoError, ScenarioError
from guidance.plant.actuator_faults import ActuatorDerating, ActuatorFault, StuckThruster
from guidance.scenario.schema import Section, read_section
from guidance.scenario.sections import FAULT_KINDS, FAULT_SECTIONS
from guidance.sim.faults import BiasJump, FaultPlan, FaultWindow

__all__ = ["FAULT_STREAM", "read_faults"]

#: Second entry of the fault draw's seed sequence (``[seed, FAULT_STREAM]``): keeps the
#: draw independent of the sensor noise drawn from the same seed.
FAULT_STREAM = 0x46415554

_SECTIONS = {s.name.rsplit(".", 1)[1]: s for s in FAULT_SECTIONS[1:]}
_WINDOW_KINDS = ("dropout", "frozen", "solver_failure", "deadline_miss")


def _loc(source: str, where: str) -> str:
    return f"{source}: {where}" if source else where


def _entries(table: Mapping[str, Any], kind: str, source: str) -> list[Mapping[str, Any]]:
    value = table.get(kind, [])
    if isinstance(value, Mapping):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
        raise ScenarioError(
            f"{_loc(source, f'[closed_loop.faults] {kind}')} must be an array of tables: "
            f"write each as [[closed_loop.faults.{kind}]]"
        )
    return value


def _read(entry: Mapping[str, Any], section: Section, index: int,
          source: str) -> dict[str, Any]:  # fmt: skip
    indexed = Section(f"{section.name}[{index}]", section.keys, section.doc, True)
    return read_section(entry, indexed, source)


def _check_time(t: float, duration_s: float, where: str) -> None:
    if t > duration_s:
        raise ScenarioError(
            f"{where} = {t:g} s is after the run's end ([closed_loop] duration_s = "
            f"{duration_s:g} s): the fault would never act; use a time <= {duration_s:g} s"
        )


def read_faults(
    table: Mapping[str, Any] | None,
    source: str,
    *,
    seed: int,
    duration_s: float,
    thrust_axis_limits_N: Sequence[float],
) -> FaultPlan:
    """Validate ``[closed_loop.faults]`` (the raw table, or ``None``) and draw its random
    faults (module docstring).

    Args:
        table: the table as parsed from TOML.
        source: the file name for the messages.
        seed: the run's sensor seed (seeds the random draw).
        duration_s: the run's simulated time limit [s] (faults after it are refused).
        thrust_axis_limits_N: the thrust limit of each body axis [N] (3; a norm limit
            repeated), bounding a stuck force.

    Raises:
        ScenarioError: a bad value (one line naming the file, the table, its index and the
            key), an unknown kind, a window that ends before it starts, a fault after the
            run's end, a stuck force beyond the thrust limit.
    """
    if table is None:
        return FaultPlan()
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{_loc(source, '[closed_loop.faults]')} must be a table")
    for key, value in table.items():
        tables = isinstance(value, Mapping) or (
            isinstance(value, list) and bool(value) and isinstance(value[0], Mapping))
        if key not in _SECTIONS and tables:
            raise ScenarioError(
                f"{_loc(source, '[closed_loop.faults]')}: unknown fault kind {key!r} (valid: "
                f"{', '.join(FAULT_KINDS)}; each an array of tables "
                f"[[closed_loop.faults.<kind>]])"
            )
    top = read_section({k: v for k, v in table.items() if k not in _SECTIONS},
                       FAULT_SECTIONS[0], source)  # fmt: skip
    limits = np.asarray(thrust_axis_limits_N, dtype=float).reshape(3)
    windows: dict[str, list[FaultWindow]] = {k: [] for k in _WINDOW_KINDS}
    for kind in _WINDOW_KINDS:
        for i, entry in enumerate(_entries(table, kind, source)):
            v = _read(entry, _SECTIONS[kind], i, source)
            where = _loc(source, f"[closed_loop.faults.{kind}[{i}]]")
            if v["t_end_s"] < v["t_start_s"]:
                raise ScenarioError(
                    f"{where} t_end_s = {v['t_end_s']:g} s is before t_start_s = "
                    f"{v['t_start_s']:g} s; give t_end_s >= t_start_s"
                )
            _check_time(v["t_start_s"], duration_s, f"{where} t_start_s")
            windows[kind].append(FaultWindow(v["t_start_s"], v["t_end_s"]))
    bias: list[BiasJump] = []
    for i, entry in enumerate(_entries(table, "bias", source)):
        v = _read(entry, _SECTIONS["bias"], i, source)
        _check_time(v["t_s"], duration_s, _loc(source, f"[closed_loop.faults.bias[{i}]] t_s"))
        bias.append(BiasJump(v["t_s"], v["position_m"], v["attitude_deg"], v["rate_deg_s"]))
    actuators: list[ActuatorFault] = []
    for i, entry in enumerate(_entries(table, "stuck_thruster", source)):
        v = _read(entry, _SECTIONS["stuck_thruster"], i, source)
        where = _loc(source, f"[closed_loop.faults.stuck_thruster[{i}]]")
        _check_time(v["t_start_s"], duration_s, f"{where} t_start_s")
        axis = "xyz".index(v["axis"])
        if abs(v["force_N"]) > limits[axis] * (1.0 + 1e-12):
            raise ScenarioError(
                f"{where} force_N = {v['force_N']:g} N is beyond the thrust limit "
                f"{limits[axis]:g} N of axis {v['axis']} ([actuators] thrust_max_N); give "
                f"|force_N| <= {limits[axis]:g}"
            )
        actuators.append(StuckThruster(axis, v["t_start_s"], v["force_N"]))
    for i, entry in enumerate(_entries(table, "saturation", source)):
        v = _read(entry, _SECTIONS["saturation"], i, source)
        _check_time(v["t_start_s"], duration_s,
                    _loc(source, f"[closed_loop.faults.saturation[{i}]] t_start_s"))
        actuators.append(ActuatorDerating(v["t_start_s"], v["force_fraction"],
                                          v["torque_fraction"]))  # fmt: skip
    for key in ("random_t_start_s", "random_duration_s", "random_derating_fraction"):
        lo, hi = top[key]
        if hi < lo:
            raise ScenarioError(
                f"{_loc(source, f'[closed_loop.faults] {key}')} = [{lo:g}, {hi:g}]: give "
                "[low, high] with low <= high"
            )
    if top["random_count"]:
        _check_time(float(top["random_t_start_s"][0]), duration_s,
                    _loc(source, "[closed_loop.faults] random_t_start_s[0]"))
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, FAULT_STREAM])))
        try:
            _draw(rng, top, limits, windows, bias, actuators)
        except ArpoError as exc:  # pragma: no cover - the ranges above exclude it
            raise ScenarioError(f"{_loc(source, '[closed_loop.faults]')}: {exc}") from exc
    return FaultPlan(tuple(windows["dropout"]), tuple(windows["frozen"]), tuple(bias),
                     tuple(windows["solver_failure"]), tuple(windows["deadline_miss"]),
                     tuple(actuators), float(top["detection_latency_s"]),
                     bool(top["fault_hold"]))  # fmt: skip


def _draw(rng: np.random.Generator, top: Mapping[str, Any], limits: np.ndarray,
          windows: dict[str, list[FaultWindow]], bias: list[BiasJump],
          actuators: list[ActuatorFault]) -> None:  # fmt: skip
    """Append ``random_count`` drawn faults (module docstring) to the lists."""
    for _ in range(int(top["random_count"])):
        kind = top["random_kind"]
        if kind == "any":
            kind = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        t0 = float(rng.uniform(*top["random_t_start_s"]))
        if kind in _WINDOW_KINDS:
            length = float(rng.uniform(*top["random_duration_s"]))
            windows[kind].append(FaultWindow(t0, t0 + length))
        elif kind == "bias":
            bias.append(BiasJump(
                t0, rng.uniform(-1.0, 1.0, 3) * top["random_bias_position_m"],
                rng.uniform(-1.0, 1.0, 3) * top["random_bias_attitude_deg"],
                rng.uniform(-1.0, 1.0, 3) * top["random_bias_rate_deg_s"]))
        elif kind == "stuck_thruster":
            axis = int(rng.integers(3))
            stuck = bool(rng.integers(2))
            frac = float(rng.uniform(-1.0, 1.0)) * top["random_stuck_force_fraction"]
            actuators.append(StuckThruster(axis, t0, frac * limits[axis] if stuck else 0.0))
        else:
            lo_hi = top["random_derating_fraction"]
            actuators.append(ActuatorDerating(t0, float(rng.uniform(*lo_hi)),
                                              float(rng.uniform(*lo_hi))))
