"""Table-driven corpus of bad inputs to every ``arpo`` command, run in-process.

Each row is an argument vector (or one edit of a shipped scenario written to ``tmp_path``)
with the exit status it must give (``guidance.apps.cli.EXIT_CODES``: 2 bad input, 4 file
or folder) and the words its message must contain: the key or option at fault, and its
unit where it has one. Every row must:

* end with that status, as a return value or a ``SystemExit`` of the argument parser;
* print exactly ONE line on stderr, starting ``arpo COMMAND: error:``, and no traceback;
* be answered within :data:`BOUND_S` seconds, with ``casadi.nlpsol`` / ``casadi.qpsol``
  replaced by a function that fails the row: a bad input is refused before any NLP or QP
  is built;
* leave no new file behind under ``tmp_path`` (a half-written output that looks valid).

The folder rows use a real closed-loop run folder (the PD docking of ``test_animate``, about
0.3 s) and a solve output folder written with the toolkit's own writers, each copied and
then damaged in one way.
"""

from __future__ import annotations

import io
import json
import math
import re
import shutil
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import pytest
from test_animate import ORBIT, TUMBLE, docking_run  # noqa: F401  (the run folder fixture)

import guidance.apps.campaign
from dynamics.batched import exp_so3, rot_to_quat
from guidance.apps.cli import EXIT_CODES, main
from guidance.io.export import write_manifest, write_npz
from guidance.io.folders import file_records
from guidance.reference.trajectory import Reference, ReferenceFrame, TargetOrbit
from guidance.scenario import read_toml

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
DOCKING = SCENARIOS / "docking_tumbling.toml"
TRANSFER = SCENARIOS / "cw_transfer.toml"
SLEW = SCENARIOS / "min_time_slew.toml"
VSCMG_SLEW = SCENARIOS / "slew_vscmg.toml"
VSCMG_DOCKING = SCENARIOS / "docking_vscmg.toml"

#: Wall-time bound of one row [s] (imports are warm after the first rows; a docking NLP
#: build alone takes ~14 s on the shared 2-core machine).
BOUND_S = 5.0

INPUT, FOLDER = 2, 4
DELETE = object()


# ------------------------------------------------------------------------------ TOML


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(_value(x) for x in v) + "]"


def toml_text(table: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> str:
    """``table`` as TOML: scalars and arrays as ``key = value``, sub-tables as ``[a.b]``."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in table.items() if not isinstance(v, Mapping)]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in table.items():
        if isinstance(v, Mapping):
            path = (*prefix, k)
            out += f"\n[{'.'.join(_key(p) for p in path)}]\n" + toml_text(v, path)
    return out


def edited(src: Path, edits: Mapping[str, Any]) -> dict[str, Any]:
    """The parsed ``src`` with ``{"table.key": value}`` set (``DELETE``: removed)."""
    raw = read_toml(src)
    for path, value in edits.items():
        *parents, key = path.split("/") if "/" in path else path.split(".")
        node = raw
        for p in parents:
            node = node.setdefault(p, {})
        if value is DELETE:
            node.pop(key, None)
        else:
            node[key] = value
    return raw


def test_toml_writer_round_trips_every_shipped_scenario(tmp_path: Path) -> None:
    """The corpus writes its scenario edits with :func:`toml_text`: unedited, each shipped
    scenario reads back equal to the original (inline tables become sub-tables)."""
    for src in (DOCKING, TRANSFER, SLEW):
        path = tmp_path / src.name
        path.write_text(toml_text(read_toml(src)), encoding="utf-8")
        assert read_toml(path) == read_toml(src)


# ------------------------------------------------------------------------------ rows


@dataclass(frozen=True)
class Row:
    """One bad input: ``argv`` (placeholders ``{scn}`` the edited scenario, ``{out}`` a
    fresh output path, ``{tmp}`` the row's folder, ``{cl}`` / ``{sv}`` damaged copies of a
    closed-loop and a solve folder), the scenario ``edits`` of ``base``, a ``setup`` given
    the test's folder (holding ``row``, ``cl`` and ``sv``) that writes or damages files
    there, the exit status and the words the message must contain."""

    id: str
    argv: tuple[str, ...]
    code: int
    words: tuple[str, ...]
    edits: Mapping[str, Any] | None = None
    base: Path = DOCKING
    setup: Callable[[Path], None] | None = None


def _scn(cmd: str, rid: str, edits: Mapping[str, Any], words: tuple[str, ...],
         base: Path = DOCKING, extra: tuple[str, ...] = ()) -> Row:
    out = ("--out", "{out}") if cmd != "campaign" else ("--runs", "2", "--out", "{out}")
    return Row(rid, (cmd, "{scn}", *out, *extra), INPUT, words, edits, base)


ROWS: list[Row] = []

# --- argument parser: unknown options, missing arguments, wrong types (every command)
for rid, argv, words in [
    ("no-such-command", ("fly", "x"), ("invalid choice", "'fly'")),
    ("top-unknown-option", ("--frobnicate",), ("unrecognized arguments", "--frobnicate")),
    ("solve-no-scenario", ("solve",), ("required", "scenario")),
    ("solve-N-not-int", ("solve", str(DOCKING), "--N", "x"), ("--N", "invalid int")),
    ("solve-bad-solver", ("solve", str(DOCKING), "--solver", "snopt"), ("--solver", "snopt")),
    ("solve-unknown-option", ("solve", str(DOCKING), "--fast"), ("--fast",)),
    ("export-bad-format", ("export", "{tmp}", "--to", "kml", "--out", "{out}"), ("--to", "kml")),
    ("export-no-out", ("export", "{tmp}", "--to", "csv"), ("--out", "required")),
    ("nmpc-no-out", ("nmpc", str(DOCKING)), ("--out", "required")),
    ("nmpc-bad-mode", ("nmpc", str(DOCKING), "--out", "{out}", "--mode", "lqr"), ("--mode",)),
    ("nmpc-seed-not-int", ("nmpc", str(DOCKING), "--out", "{out}", "--seed", "1.5"),
     ("--seed", "invalid int")),
    ("track-duration-text", ("track", str(DOCKING), "--out", "{out}", "--duration", "ten"),
     ("--duration", "invalid float")),
    ("track-has-no-mode", ("track", str(DOCKING), "--out", "{out}", "--mode", "rti"),
     ("--mode",)),
    ("animate-bad-frame", ("animate", "{tmp}", "--frame", "eci"), ("--frame", "eci")),
    ("animate-fps-text", ("animate", "{tmp}", "--fps", "fast"), ("--fps", "invalid int")),
    ("campaign-no-runs", ("campaign", str(DOCKING), "--out", "{out}"), ("--runs", "required")),
    ("campaign-runs-text", ("campaign", str(DOCKING), "--runs", "many", "--out", "{out}"),
     ("--runs", "invalid int")),
    ("campaign-two-backends", ("campaign", str(DOCKING), "--runs", "2", "--out", "{out}",
                               "--dask-local", "--scheduler", "tcp://x:1"),
     ("--scheduler", "not allowed")),
    ("campaign-bad-mode", ("campaign", str(DOCKING), "--runs", "2", "--out", "{out}",
                           "--mode", "pid"), ("--mode", "pid")),
    ("simulate-duration-text", ("simulate", "--duration", "long"), ("--duration",)),
    ("validate-unknown-option", ("validate", "--all"), ("--all",)),
    ("bridge-no-scenario", ("bridge",), ("required", "scenario")),
    ("bridge-bad-attitude-actuator", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                      "--attitude-actuator", "cmg"),
     ("--attitude-actuator", "invalid choice")),
]:
    ROWS.append(Row(rid, argv, INPUT, words))

# --- option values out of range (named by the option, with its unit)
for rid, argv, words in [
    ("solve-N-zero", ("solve", str(DOCKING), "--N", "0"), ("--N 0", "[1, 10000]")),
    ("solve-N-huge", ("solve", str(DOCKING), "--N", "1000000"), ("--N 1000000",)),
    ("nmpc-duration-negative", ("nmpc", str(DOCKING), "--out", "{out}", "--duration", "-5"),
     ("--duration", " s")),
    ("nmpc-duration-nan", ("nmpc", str(DOCKING), "--out", "{out}", "--duration", "nan"),
     ("--duration nan", "finite")),
    ("nmpc-duration-inf", ("nmpc", str(DOCKING), "--out", "{out}", "--duration", "inf"),
     ("--duration inf",)),
    ("nmpc-seed-negative", ("nmpc", str(DOCKING), "--out", "{out}", "--seed", "-1"),
     ("--seed -1",)),
    ("track-duration-zero", ("track", str(DOCKING), "--out", "{out}", "--duration", "0"),
     ("--duration 0", " s")),
    ("animate-fps-zero", ("animate", "{tmp}", "--fps", "0"), ("--fps 0",)),
    ("animate-dpi-tiny", ("animate", "{tmp}", "--dpi", "5"), ("--dpi 5",)),
    ("animate-hold-negative", ("animate", "{tmp}", "--hold", "-1"), ("--hold", " s")),
    ("animate-frames-zero", ("animate", "{tmp}", "--frames", "0"), ("--frames 0",)),
    ("campaign-runs-zero", ("campaign", str(DOCKING), "--runs", "0", "--out", "{out}"),
     ("--runs 0",)),
    ("campaign-workers-zero", ("campaign", str(DOCKING), "--runs", "2", "--out", "{out}",
                               "--workers", "0"), ("--workers 0",)),
    ("campaign-t-final-negative", ("campaign", str(DOCKING), "--runs", "2", "--out", "{out}",
                                   "--t-final", "-1"), ("--t-final", " s")),
    ("campaign-t-final-nan", ("campaign", str(DOCKING), "--runs", "2", "--out", "{out}",
                              "--t-final", "nan"), ("--t-final nan",)),
    ("simulate-duration-negative", ("simulate", "--out", "{out}", "--duration", "-5"),
     ("--duration", " s")),
    ("simulate-duration-nan", ("simulate", "--out", "{out}", "--duration", "nan"),
     ("--duration nan",)),
    ("simulate-step-zero", ("simulate", "--out", "{out}", "--step", "0"), ("--step 0", " s")),
    ("simulate-step-1e9", ("simulate", "--out", "{out}", "--step", "1e9"), ("--step", " s")),
    ("simulate-altitude-negative", ("simulate", "--out", "{out}", "--altitude-km", "-100"),
     ("--altitude-km -100", " km")),
    ("simulate-altitude-1e9", ("simulate", "--out", "{out}", "--altitude-km", "1e9"),
     ("--altitude-km", " km")),
    ("simulate-altitude-nan", ("simulate", "--out", "{out}", "--altitude-km", "nan"),
     ("--altitude-km nan",)),
    ("simulate-tumble-nan", ("simulate", "--out", "{out}", "--tumble-deg-s", "nan"),
     ("--tumble-deg-s nan", "deg/s")),
    ("simulate-tumble-negative", ("simulate", "--out", "{out}", "--tumble-deg-s", "-1"),
     ("--tumble-deg-s -1", "deg/s")),
    ("simulate-tumble-huge", ("simulate", "--out", "{out}", "--tumble-deg-s", "1000"),
     ("--tumble-deg-s 1000", "deg/s")),
    ("validate-unknown-case", ("validate", "--case", "no_such_case", "--out", "{out}"),
     ("no_such_case",)),
]:
    ROWS.append(Row(rid, argv, INPUT, words))

# --- scenario files that cannot be read as a scenario
for cmd in ("solve", "nmpc", "track", "campaign"):
    for rid, text, words in [
        ("latin1", "[scenario]\nkind = \"docking\"\nname = \"caf\xe9\"\n".encode("latin-1"),
         ("not UTF-8", "0xe9")),
        ("binary", bytes(range(256)) * 4, ("not UTF-8",)),
        ("not-toml", b"[scenario\nkind = docking\n", ("not valid TOML",)),
        ("empty", b"", ("[dispersion]",) if cmd == "campaign" else ("[scenario]",)),
    ]:
        def _write(root: Path, text: bytes = text) -> None:
            (root / "row" / "bad.toml").write_bytes(text)

        out = ("--out", "{out}") if cmd != "campaign" else ("--runs", "2", "--out", "{out}")
        ROWS.append(Row(f"{cmd}-file-{rid}", (cmd, "{tmp}/bad.toml", *out), INPUT, words,
                        setup=_write))
ROWS += [
    Row("solve-file-missing", ("solve", "{tmp}/nothere.toml", "--out", "{out}"), INPUT,
        ("nothere.toml", "neither a file nor a shipped scenario")),
    Row("solve-file-is-folder", ("solve", "{tmp}", "--out", "{out}"), INPUT,
        ("neither a file nor a shipped scenario", "docking_tumbling")),
    Row("bridge-file-missing", ("bridge", "{tmp}/nothere.toml"), INPUT, ("nothere.toml",)),
    Row("bridge-unknown-table", ("bridge", "{tmp}/bad.toml"), INPUT, ("unknown table",
                                                                        "[thrusters]"),
        setup=lambda d: (d / "row" / "bad.toml").write_text("[thrusters]\nn = 4\n")),
    Row("bridge-duration-negative", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                     "--duration", "-1"), INPUT, ("--duration -1.0", " s")),
    Row("bridge-export-into-a-folder", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                        "--export-reference", "{tmp}"), FOLDER,
        ("--export-reference", "is a folder")),
    Row("bridge-solve-not-a-solve-folder", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                            "--solve", "{tmp}"), FOLDER,
        ("not a folder written by",)),
    Row("bridge-solve-missing-folder", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                        "--solve", "{tmp}/nothere"), FOLDER,
        ("no such folder",)),
    Row("bridge-vscmg-without-solve", ("bridge", str(SCENARIOS / "basilisk_bridge.toml"),
                                       "--attitude-actuator", "vscmg"), INPUT,
        ("attitude_actuator", "solve_dir")),
]

# --- one edit of a scenario table, every table (key and unit named as written)
_DOCK_EDITS: list[tuple[str, dict[str, Any], tuple[str, ...]]] = [
    ("scenario-kind", {"scenario.kind": "rendezvous"}, ("[scenario] kind", "'rendezvous'")),
    ("scenario-typo", {"scenario.nmae": "x"}, ("unknown key 'nmae'", "'name'")),
    ("scenario-epoch", {"scenario.epoch_utc": "yesterday"}, ("[scenario] epoch_utc",)),
    ("unknown-table", {"actuator.thrust_max_N": 5.0}, ("[actuator]", "[actuators]")),
    ("orbit-altitude-huge", {"orbit.altitude_km": 1e9}, ("[orbit] altitude_km", " km")),
    ("orbit-altitude-negative", {"orbit.altitude_km": -100.0},
     ("[orbit] altitude_km = -100.0 km",)),
    ("orbit-altitude-and-sma", {"orbit.semi_major_axis_km": 7000.0},
     ("altitude_km, semi_major_axis_km",)),
    ("orbit-sma-inside-earth", {"orbit.altitude_km": DELETE, "orbit.semi_major_axis_km": 1.0},
     ("[orbit] semi_major_axis_km = 1.0 km",)),
    ("orbit-eccentricity", {"orbit.eccentricity": 1.5}, ("[orbit] eccentricity = 1.5",)),
    ("orbit-perigee-inside-earth", {"orbit.eccentricity": 0.5, "model.relative_motion":
                                    "nonlinear"}, ("[orbit] altitude_km", "perigee")),
    ("orbit-inclination", {"orbit.inclination_deg": 200.0},
     ("[orbit] inclination_deg = 200.0 deg",)),
    ("orbit-mu", {"orbit.mu_m3_s2": -1.0}, ("[orbit] mu_m3_s2", "m^3/s^2")),
    ("chaser-mass-1e300", {"chaser.mass_kg": 1e300}, ("[chaser] mass_kg = 1e+300 kg",)),
    ("chaser-mass-zero", {"chaser.mass_kg": 0.0}, ("[chaser] mass_kg = 0.0 kg",)),
    ("chaser-mass-text", {"chaser.mass_kg": "200"}, ("[chaser] mass_kg", "expected a number")),
    ("chaser-mass-nan", {"chaser.mass_kg": math.nan}, ("[chaser] mass_kg", "finite")),
    ("chaser-inertia-1e300", {"chaser.inertia_kgm2": [1e300, 35.0, 25.0]},
     ("[chaser] inertia_kgm2[0] = 1e+300 kg m^2",)),
    ("chaser-inertia-triangle", {"chaser.inertia_kgm2": [1.0, 1.0, 5.0]},
     ("[chaser] inertia_kgm2", "triangle")),
    ("chaser-inertia-size", {"chaser.inertia_kgm2": [1.0, 2.0]},
     ("[chaser] inertia_kgm2 has 2 entries",)),
    ("chaser-inertia-asymmetric", {"chaser.inertia_kgm2": [[30, 1, 0], [0, 35, 0], [0, 0, 25]]},
     ("[chaser] inertia_kgm2", "symmetric")),
    ("chaser-position-1e300", {"chaser.position_lvlh_m": [1e300, -60.0, 5.0]},
     ("[chaser] position_lvlh_m[0] = 1e+300 m",)),
    ("chaser-velocity-huge", {"chaser.velocity_lvlh_m_s": [0.0, 1e5, 0.0]},
     ("[chaser] velocity_lvlh_m_s[1]", "m/s")),
    ("chaser-quaternion-norm", {"chaser.q_lvlh_wxyz": [1.0, 1.0, 0.0, 0.0]},
     ("[chaser] q_lvlh_wxyz", "norm")),
    ("chaser-rate-huge", {"chaser.rate_deg_s": [0.0, 0.0, 1e6]},
     ("[chaser] rate_deg_s[2]", "deg/s")),
    ("target-mass-1e300", {"target.mass_kg": 1e300}, ("[target] mass_kg = 1e+300 kg",)),
    ("target-inertia-negative", {"target.inertia_kgm2": [-600.0, 800.0, 500.0]},
     ("[target] inertia_kgm2", "positive definite")),
    ("target-tumble-huge", {"target.tumble_rate_deg_s": 1e6},
     ("[target] tumble_rate_deg_s = 1000000.0 deg/s",)),
    ("target-rate-and-tumble", {"target.rate_deg_s": [0.0, 0.0, 1.0]},
     ("rate_deg_s", "tumble")),
    ("target-axis-zero", {"target.tumble_axis": [0.0, 0.0, 0.0]},
     ("[target] tumble_axis", "zero")),
    ("ports-chaser-far", {"ports.chaser.position_m": [1e6, 0.0, 0.0]},
     ("[ports.chaser] position_m[0]", " m")),
    ("ports-target-axis-zero", {"ports.target.axis": [0.0, 0.0, 0.0]},
     ("[ports.target] axis", "zero")),
    ("ports-roll-not-perpendicular", {"ports.chaser.roll_reference": [1.0, 0.0, 0.0]},
     ("[ports.chaser] roll_reference", "perpendicular")),
    ("actuators-thrust-1e300", {"actuators.thrust_max_N": 1e300},
     ("[actuators] thrust_max_N[0] = 1e+300 N",)),
    ("actuators-thrust-zero", {"actuators.thrust_max_N": 0.0},
     ("[actuators] thrust_max_N[0] = 0.0 N",)),
    ("actuators-torque-negative", {"actuators.torque_max_Nm": -1.0},
     ("[actuators] torque_max_Nm[0] = -1.0 N m",)),
    ("actuators-limit-shape", {"actuators.thrust_limit": "box"},
     ("[actuators] thrust_limit", "'box'")),
    ("keep-out-radius-huge", {"keep_out.radius_m": 1e9}, ("[keep_out] radius_m", " m")),
    ("keep-out-radius-zero", {"keep_out.radius_m": 0.0}, ("[keep_out] radius_m = 0.0 m",)),
    ("keep-out-around-chaser", {"keep_out.radius_m": 100.0},
     ("[keep_out] radius_m", "inside the keep-out")),
    ("keep-out-both-shapes", {"keep_out.semi_axes_m": [8.0, 8.0, 8.0]},
     ("radius_m, semi_axes_m",)),
    ("keep-out-margin", {"keep_out.margin_fraction": 2.0}, ("[keep_out] margin_fraction",)),
    ("cone-half-angle", {"approach_cone.half_angle_deg": 95.0},
     ("[approach_cone] half_angle_deg = 95.0 deg",)),
    ("cone-margin-above-half", {"approach_cone.margin_deg": 25.0},
     ("[approach_cone] margin_deg = 25 deg", "half_angle_deg = 20 deg")),
    ("cone-margin-huge", {"approach_cone.margin_deg": 1e9},
     ("[approach_cone] margin_deg = 1000000000.0 deg",)),
    ("cone-smoothing-zero", {"approach_cone.smoothing_m": 0.0},
     ("[approach_cone] smoothing_m = 0.0 m",)),
    ("objective-type", {"objective.type": "fastest"}, ("[objective] type", "'fastest'")),
    ("objective-weight", {"objective.regularisation": -1.0}, ("[objective] regularisation",)),
    ("objective-fuel-norm-former-name", {"objective.fuel_norm": "l1"},
     ("[objective] fuel_norm", "'l1'", "per_axis", "euclidean")),
    ("horizon-fixed-and-free", {"horizon.fixed_s": 100.0}, ("fixed_s, lower_s",)),
    ("horizon-lower-zero", {"horizon.lower_s": 0.0}, ("[horizon] lower_s = 0.0 s",)),
    ("horizon-upper-1e300", {"horizon.upper_s": 1e300}, ("[horizon] upper_s = 1e+300 s",)),
    ("discretisation-N-zero", {"discretisation.N": 0}, ("[discretisation] N = 0",)),
    ("discretisation-N-huge", {"discretisation.N": 10**9},
     ("[discretisation] N = 1000000000",)),
    ("discretisation-method", {"discretisation.method": "pseudospectral"},
     ("[discretisation] method",)),
    ("discretisation-substeps", {"discretisation.n_substeps": 0},
     ("[discretisation] n_substeps = 0",)),
    ("model-relative-motion", {"model.relative_motion": "hcw"},
     ("[model] relative_motion", "'hcw'")),
    ("solver-name", {"solver.name": "snopt"}, ("[solver] name", "'snopt'")),
    ("output-knots", {"output.knots_per_interval": 0}, ("[output] knots_per_interval = 0",)),
    ("verification-per-interval", {"verification.per_interval": 0},
     ("[verification] per_interval = 0",)),
    ("verification-tolerance", {"verification.position_tolerance_m": -1.0},
     ("[verification] position_tolerance_m = -1.0 m",)),
    ("refinement-strategy", {"refinement.strategy": "adaptive"},
     ("[refinement] strategy", "'adaptive'")),
    ("refinement-defect-zero", {"refinement.defect_tol": 0.0},
     ("[refinement] defect_tol = 0.0",)),
    ("terminal-set", {"terminal.set": "docked"}, ("[terminal] set", "'docked'")),
    ("terminal-angle-on-port", {"terminal.set": "port", "terminal.angle_tolerance_deg": 1.0},
     ("[terminal]", "attitude condition")),
    ("terminal-tolerance-negative", {"terminal.position_tolerance_m": -0.1},
     ("[terminal] position_tolerance_m = -0.1 m",)),
]
for rid, edits, words in _DOCK_EDITS:
    ROWS.append(_scn("solve", f"solve-{rid}", edits, words))
# the closed-loop commands read the same tables first
for rid in ("chaser-mass-1e300", "actuators-thrust-1e300", "chaser-position-1e300",
            "orbit-altitude-huge"):
    edits, words = next((e, w) for r, e, w in _DOCK_EDITS if r == rid)
    ROWS.append(_scn("nmpc", f"nmpc-{rid}", edits, words))
    ROWS.append(_scn("track", f"track-{rid}", edits, words))

_CL_EDITS: list[tuple[str, dict[str, Any], tuple[str, ...]]] = [
    ("sample-time-zero", {"closed_loop.sample_time_s": 0.0},
     ("[closed_loop] sample_time_s = 0.0 s",)),
    ("sample-time-huge", {"closed_loop.sample_time_s": 1e9},
     ("[closed_loop] sample_time_s = 1000000000.0 s",)),
    ("duration-negative", {"closed_loop.duration_s": -1.0},
     ("[closed_loop] duration_s = -1.0 s",)),
    ("truth-gravity", {"closed_loop.truth_gravity": "newton"},
     ("[closed_loop] truth_gravity", "'newton'")),
    ("typo", {"closed_loop.sensors.posiiton_sigma_m": 0.1},
     ("[closed_loop.sensors]", "'posiiton_sigma_m'", "position_sigma_m")),
    ("position-sigma-1e300", {"closed_loop.sensors.position_sigma_m": 1e300},
     ("[closed_loop.sensors] position_sigma_m[0] = 1e+300 m",)),
    ("position-sigma-negative", {"closed_loop.sensors.position_sigma_m": -1.0},
     ("[closed_loop.sensors] position_sigma_m[0] = -1.0 m",)),
    ("position-bias-1e308", {"closed_loop.sensors.position_bias_m": 1e308},
     ("[closed_loop.sensors] position_bias_m[0] = 1e+308 m",)),
    ("velocity-sigma-huge", {"closed_loop.sensors.velocity_sigma_m_s": 1e6},
     ("[closed_loop.sensors] velocity_sigma_m_s[0]", "m/s")),
    ("attitude-sigma-1e300", {"closed_loop.sensors.attitude_sigma_deg": 1e300},
     ("[closed_loop.sensors] attitude_sigma_deg[0] = 1e+300 deg",)),
    ("rate-sigma-1e300", {"closed_loop.sensors.rate_sigma_deg_s": 1e300},
     ("[closed_loop.sensors] rate_sigma_deg_s[0] = 1e+300 deg/s",)),
    ("rate-bias-huge", {"closed_loop.sensors.rate_bias_deg_s": [0.0, 1e9, 0.0]},
     ("[closed_loop.sensors] rate_bias_deg_s[1]", "deg/s")),
    ("seed-negative", {"closed_loop.sensors.seed": -1}, ("[closed_loop.sensors] seed = -1",)),
    ("min-impulse-zero", {"closed_loop.actuators.min_impulse_bit_Ns": 0.0},
     ("[closed_loop.actuators] min_impulse_bit_Ns = 0.0 N s",)),
    ("misalignment-huge", {"closed_loop.actuators.force_misalignment_deg": [1e6, 0.0, 0.0]},
     ("[closed_loop.actuators] force_misalignment_deg[0]", "deg")),
    ("lever-arm-huge", {"closed_loop.actuators.thrust_lever_arm_m": [0.0, 0.0, 1e6]},
     ("[closed_loop.actuators] thrust_lever_arm_m[2]", " m")),
    ("mass-factor-zero", {"closed_loop.mismatch.chaser_mass_factor": 0.0},
     ("[closed_loop.mismatch] chaser_mass_factor = 0.0",)),
    ("inertia-factor-1e300", {"closed_loop.mismatch.target_inertia_factor": [1e300, 1.0, 1.0]},
     ("[closed_loop.mismatch] target_inertia_factor[0] = 1e+300",)),
    ("success-position-huge", {"closed_loop.success.max_position_error_m": 1e9},
     ("[closed_loop.success] max_position_error_m", " m")),
    ("success-dwell-negative", {"closed_loop.success.dwell_time_s": -1.0},
     ("[closed_loop.success] dwell_time_s = -1.0 s",)),
    ("safety-corridor", {"closed_loop.safety.corridor_half_angle_deg": 100.0},
     ("[closed_loop.safety] corridor_half_angle_deg = 100.0 deg",)),
    ("safety-range-inside-start", {"closed_loop.safety.max_range_m": 10.0},
     ("[closed_loop.safety] max_range_m",)),
    ("nmpc-N-one", {"closed_loop.nmpc.N": 1}, ("[closed_loop.nmpc] N = 1",)),
    ("nmpc-N-huge", {"closed_loop.nmpc.N": 10**9}, ("[closed_loop.nmpc] N = 1000000000",)),
    ("nmpc-mode", {"closed_loop.nmpc.mode": "lqr"}, ("[closed_loop.nmpc] mode", "'lqr'")),
    ("nmpc-hold-1e300", {"closed_loop.nmpc.hold_standoff_m": 1e300},
     ("[closed_loop.nmpc] hold_standoff_m = 1e+300 m",)),
    ("nmpc-speed-1e300", {"closed_loop.nmpc.approach_speed_m_s": 1e300},
     ("[closed_loop.nmpc] approach_speed_m_s = 1e+300 m/s",)),
    ("nmpc-deadline-zero", {"closed_loop.nmpc.deadline_s": 0.0},
     ("[closed_loop.nmpc] deadline_s = 0.0 s",)),
    ("nmpc-model-unknown", {"closed_loop.nmpc.model": "rigid"},
     ("[closed_loop.nmpc] model", "'rigid'", "'vscmg'")),
    ("nmpc-model-vscmg-without-units", {"closed_loop.nmpc.model": "vscmg"},
     ("[closed_loop.nmpc] model", "[actuators] type = \"vscmg\"")),
    ("track-fraction", {"closed_loop.track.ocp_limit_fraction": 2.0},
     ("[closed_loop.track] ocp_limit_fraction = 2.0",)),
    ("track-frequency-zero", {"closed_loop.track.position_frequency_rad_s": 0.0},
     ("[closed_loop.track] position_frequency_rad_s = 0.0 rad/s",)),
    ("track-damping-1e300", {"closed_loop.track.attitude_damping": 1e300},
     ("[closed_loop.track] attitude_damping = 1e+300",)),
    # [closed_loop.faults]: arrays of tables, each entry named with its index
    ("faults-window-reversed",
     {"closed_loop.faults.dropout": [{"t_start_s": 50.0, "t_end_s": 40.0}]},
     ("[closed_loop.faults.dropout[0]] t_end_s = 40 s", "before t_start_s")),
    ("faults-window-negative",
     {"closed_loop.faults.frozen": [{"t_start_s": 1.0, "t_end_s": 2.0},
                                    {"t_start_s": -3.0, "t_end_s": 2.0}]},
     ("[closed_loop.faults.frozen[1]] t_start_s = -3.0 s", "out of range")),
    ("faults-window-missing-end",
     {"closed_loop.faults.solver_failure": [{"t_start_s": 10.0}]},
     ("[closed_loop.faults.solver_failure[0]] t_end_s is missing",)),
    ("faults-after-the-run",
     {"closed_loop.faults.deadline_miss": [{"t_start_s": 1e6, "t_end_s": 2e6}]},
     ("[closed_loop.faults.deadline_miss[0]] t_start_s", "after the run's end",
      "duration_s")),
    ("faults-unknown-kind", {"closed_loop.faults.brownout": [{"t_start_s": 1.0}]},
     ("[closed_loop.faults]", "unknown fault kind 'brownout'", "dropout")),
    ("faults-not-an-array", {"closed_loop.faults.dropout": 3.0},
     ("[closed_loop.faults] dropout", "array of tables")),
    ("faults-bias-size", {"closed_loop.faults.bias": [{"t_s": 5.0, "position_m": [1.0, 2.0]}]},
     ("[closed_loop.faults.bias[0]] position_m has 2 entries", "(m)")),
    ("faults-bias-attitude-huge",
     {"closed_loop.faults.bias": [{"t_s": 5.0, "attitude_deg": [1e300, 0.0, 0.0]}]},
     ("[closed_loop.faults.bias[0]] attitude_deg[0] = 1e+300 deg",)),
    ("faults-stuck-axis", {"closed_loop.faults.stuck_thruster": [{"axis": "w", "t_start_s": 1.0}]},
     ("[closed_loop.faults.stuck_thruster[0]] axis", "'w'", "'x'")),
    ("faults-stuck-beyond-limit",
     {"closed_loop.faults.stuck_thruster": [{"axis": "y", "t_start_s": 1.0, "force_N": 9.0}]},
     ("[closed_loop.faults.stuck_thruster[0]] force_N = 9 N", "thrust limit 5 N")),
    ("faults-saturation-zero",
     {"closed_loop.faults.saturation": [{"t_start_s": 1.0, "force_fraction": 0.0}]},
     ("[closed_loop.faults.saturation[0]] force_fraction = 0.0", "(0, 1]")),
    ("faults-random-count", {"closed_loop.faults.random_count": -1},
     ("[closed_loop.faults] random_count = -1",)),
    ("faults-random-kind", {"closed_loop.faults.random_kind": "meteor"},
     ("[closed_loop.faults] random_kind", "'meteor'")),
    ("faults-random-window", {"closed_loop.faults.random_t_start_s": [90.0, 10.0]},
     ("[closed_loop.faults] random_t_start_s = [90, 10]", "low <= high")),
    ("faults-random-typo", {"closed_loop.faults.random_cont": 2},
     ("[closed_loop.faults]", "'random_cont'", "random_count")),
    ("faults-latency-negative", {"closed_loop.faults.detection_latency_s": -1.0},
     ("[closed_loop.faults] detection_latency_s = -1.0 s", "valid [0, 600] s")),
    ("faults-hold-not-bool", {"closed_loop.faults.fault_hold": "yes"},
     ("[closed_loop.faults] fault_hold = 'yes'", "true or false")),
]
#: ``[closed_loop]`` keys the shipped ``[dispersion]`` draws afresh in every run: a bad value
#: in the file is replaced before it is used, so the campaign rows edit other keys.
_DISPERSED = {k.split(".")[0] for t in ("sensors", "mismatch")
              for k in read_toml(DOCKING)["dispersion"]["parameters"]["closed_loop"][t]}
for i, (rid, edits, words) in enumerate(_CL_EDITS):
    cmd = ("nmpc", "track", "campaign")[i % 3]
    if cmd == "campaign" and any(p.rsplit(".", 1)[1] in _DISPERSED for p in edits):
        cmd = "nmpc"
    ROWS.append(_scn(cmd, f"{cmd}-closed-loop-{rid}", edits, words))

_NAV_EDITS: list[tuple[str, dict[str, Any], tuple[str, ...]]] = [
    ("mode", {"navigation.mode": "kalman"}, ("[navigation] mode", "'kalman'")),
    ("seed-negative", {"navigation.seed": -1}, ("[navigation] seed = -1",)),
    ("table-typo", {"navigation.gyr.arw_rad_s_sqrt_hz": 1e-5},
     ("[navigation]", "'gyr'", "[navigation.gyro]")),
    ("key-typo", {"navigation.pose.rate_Hz": 1.0},
     ("[navigation.pose]", "'rate_Hz'", "rate_hz")),
    ("pose-kind", {"navigation.pose.kind": "sonar"}, ("[navigation.pose] kind", "'sonar'")),
    ("pose-rate-huge", {"navigation.pose.rate_hz": 1e3},
     ("[navigation.pose] rate_hz = 1000.0 Hz",)),
    ("pose-rate-off-grid", {"navigation.pose.rate_hz": 3.0},
     ("[navigation.pose] rate_hz", "3 Hz", "sample time 1 s")),
    ("pose-latency-off-grid", {"navigation.pose.latency_s": 0.5},
     ("[navigation.pose] latency_s", "0.5 s", "sample time 1 s")),
    ("pose-sigma-zero", {"navigation.pose.position_sigma_m": 0.0},
     ("[navigation.pose] position_sigma_m = 0.0 m",)),
    ("pose-range-sigma-1e300", {"navigation.pose.range_sigma_per_m": 1e300},
     ("[navigation.pose] range_sigma_per_m = 1e+300 m/m",)),
    ("pose-dropout-one", {"navigation.pose.dropout_probability": 1.0},
     ("[navigation.pose] dropout_probability = 1.0",)),
    ("pose-attitude-sigma-huge", {"navigation.pose.attitude_sigma_deg": 1e6},
     ("[navigation.pose] attitude_sigma_deg", "deg")),
    ("gyro-arw-huge", {"navigation.gyro.arw_rad_s_sqrt_hz": 1.0},
     ("[navigation.gyro] arw_rad_s_sqrt_hz = 1.0 rad/s/sqrt(Hz)",)),
    ("star-sigma-zero", {"navigation.star_tracker.sigma_deg": 0.0},
     ("[navigation.star_tracker] sigma_deg = 0.0 deg",)),
    ("ekf-gate-one", {"navigation.ekf.gate_probability": 1.0},
     ("[navigation.ekf] gate_probability = 1.0",)),
    ("ekf-psd-negative", {"navigation.ekf.accel_psd_m2_s3": -1e-6},
     ("[navigation.ekf] accel_psd_m2_s3", "m^2/s^3")),
    ("ekf-substeps-zero", {"navigation.ekf.n_substeps": 0},
     ("[navigation.ekf] n_substeps = 0",)),
    ("mode-typo-mhe", {"navigation.mode": "mhee"}, ("[navigation] mode", "'mhe'")),
    ("pose-outage-odd", {"navigation.pose.outages_s": [130.0, 170.0, 200.0]},
     ("[navigation.pose] outages_s", "3 entries")),
    ("pose-outage-reversed", {"navigation.pose.outages_s": [[170.0, 130.0]]},
     ("[navigation.pose]", "outages_s", "(170, 130)")),
    ("mhe-window-one", {"navigation.mhe.window": 1}, ("[navigation.mhe] window = 1",)),
    ("mhe-sigma-zero", {"navigation.mhe.observable_sigma": 0.0},
     ("[navigation.mhe] observable_sigma = 0.0",)),
    ("hold-resume-zero", {"navigation.hold.resume_fraction": 0.0},
     ("[navigation.hold] resume_fraction = 0.0",)),
    ("hold-sigma-negative", {"navigation.hold.position_sigma_m": -0.05},
     ("[navigation.hold] position_sigma_m = -0.05 m",)),
    ("pose-burst-reversed", {"navigation.pose.outlier_bursts_s": [[17.0, 10.0]]},
     ("[navigation.pose]", "outlier_bursts_s", "(17, 10)")),
]
for i, (rid, edits, words) in enumerate(_NAV_EDITS):
    cmd = ("nmpc", "track")[i % 2]
    ROWS.append(_scn(cmd, f"{cmd}-navigation-{rid}", edits, words))

ROWS += [
    _scn("campaign", "campaign-no-dispersion", {"dispersion": DELETE}, ("no [dispersion]",)),
    _scn("campaign", "campaign-unknown-parameter",
         {"dispersion/parameters/chaser.masss_kg": {"dist": "uniform", "low": 1.0,
                                                    "high": 2.0}},
         ("chaser.masss_kg",)),
    _scn("campaign", "campaign-bad-distribution",
         {"dispersion/parameters/chaser.mass_kg": {"dist": "cauchy", "low": 1.0, "high": 2.0}},
         ("chaser.mass_kg", "cauchy")),
    _scn("campaign", "campaign-negative-std",
         {"dispersion/parameters/target.tumble_rate_deg_s": {"dist": "normal", "mean": 2.3,
                                                             "std": -0.3}},
         ("target.tumble_rate_deg_s", "std")),
    _scn("campaign", "campaign-law-draws-tiny-mass",
         {"dispersion/parameters/chaser.mass_kg": {"dist": "uniform", "low": 0.001,
                                                   "high": 210.0}},
         ("[dispersion.parameters] 'chaser.mass_kg' can draw low = 0.001",
          "[chaser] mass_kg = 0.001 kg")),
    _scn("campaign", "campaign-law-draws-huge-noise",
         {"dispersion/parameters/closed_loop/sensors/position_sigma_m":
          {"dist": "normal", "mean": 0.01, "std": 0.01, "low": 0.0, "high": 1e6}},
         ("'closed_loop.sensors.position_sigma_m' can draw high = 1000000.0",
          "[closed_loop.sensors] position_sigma_m[0] = 1000000.0 m")),
    _scn("solve", "transfer-mass-1e300", {"chaser.mass_kg": 1e300},
         ("[chaser] mass_kg = 1e+300 kg",), TRANSFER),
    _scn("solve", "transfer-thrust-1e300", {"actuators.thrust_max_N": 1e300},
         ("[actuators] thrust_max_N[0] = 1e+300 N",), TRANSFER),
    _scn("solve", "transfer-final-far", {"final.position_lvlh_m": [0.0, -1e9, 0.0]},
         ("[final] position_lvlh_m[1]", " m"), TRANSFER),
    _scn("solve", "transfer-fuel-norm", {"objective.fuel_norm": "l3"},
         ("[objective] fuel_norm", "'l3'"), TRANSFER),
    _scn("solve", "transfer-fuel-norm-former-name", {"objective.fuel_norm": "l2"},
         ("[objective] fuel_norm", "'l2'", "euclidean", "per_axis"), TRANSFER),
    _scn("solve", "slew-inertia-1e300", {"spacecraft.inertia_kgm2": [1e300, 1.0, 1.0]},
         ("[spacecraft] inertia_kgm2[0] = 1e+300 kg m^2",), SLEW),
    _scn("solve", "slew-torque-zero", {"actuators.torque_max_Nm": 0.0},
         ("[actuators] torque_max_Nm[0] = 0.0 N m",), SLEW),
    _scn("solve", "slew-rotation", {"final.rotation_deg": 1000.0},
         ("[final] rotation_deg = 1000.0 deg",), SLEW),
    _scn("solve", "slew-initial-rate", {"initial.rate_deg_s": [1e9, 0.0, 0.0]},
         ("[initial] rate_deg_s[0]", "deg/s"), SLEW),
    _scn("nmpc", "nmpc-of-a-slew", {}, ("docking",), SLEW),
]

# --- specifications that a cheap bound refutes (ocp.problems.bounds, docking/precheck.py):
# refused before any build, naming the keys, the bound with its unit and the fix
_TOO_WEAK = {"actuators.thrust_max_N": 1e-4}
_WEAK_WORDS = ("[actuators] thrust_max_N = 0.0001 N", "m/s^2",
               "raise [actuators] thrust_max_N above")  # fmt: skip
ROWS += [
    _scn("solve", "precheck-horizon-too-short", {"horizon.upper_s": 21.0},
         ("[horizon] upper_s = 21 s", "[chaser] position_lvlh_m", "2 sqrt(d/a) = 73.66 s",
          "raise [horizon] upper_s above")),
    _scn("solve", "precheck-thrust-cannot-follow-port", _TOO_WEAK, _WEAK_WORDS),
    _scn("solve", "precheck-start-60-km-away", {"chaser.position_lvlh_m": [10.0, -6e4, 5.0]},
         ("[horizon] upper_s = 1000 s", "6e+04 m", "raise [horizon] upper_s above")),
    _scn("solve", "precheck-torque-cannot-follow-target", {"actuators.torque_max_Nm": 1e-6},
         ("[actuators] torque_max_Nm", "N m", "raise [actuators] torque_max_Nm above")),
    _scn("nmpc", "precheck-nmpc-thrust", _TOO_WEAK, _WEAK_WORDS),
    _scn("track", "precheck-track-thrust", _TOO_WEAK, _WEAK_WORDS),
    _scn("campaign", "precheck-campaign-thrust", _TOO_WEAK, _WEAK_WORDS),
    _scn("solve", "precheck-transfer-horizon", {"horizon.fixed_s": 300.0},
         ("[horizon] fixed_s = 300 s", "[final] position_lvlh_m", "raise [horizon] fixed_s"),
         TRANSFER),
    _scn("solve", "precheck-slew-horizon", {"horizon.upper_s": 5.0},
         ("[horizon] upper_s = 5 s", "[actuators] torque_max_Nm", "raise [horizon] upper_s"),
         SLEW),
]


# --- [actuators] of momentum-exchange units (guidance/scenario/actuators.py): refused at
# load, one line naming the key
ROWS += [
    _scn("solve", "vscmg-type-unknown", {"actuators.type": "magnetorquer"},
         ("[actuators] type", "'magnetorquer'", "'vscmg'"), VSCMG_SLEW),
    _scn("solve", "vscmg-geometry-unknown", {"actuators.geometry": "pyramidal"},
         ("[actuators] geometry", "did you mean 'pyramid'"), VSCMG_SLEW),
    _scn("solve", "vscmg-wheel-speeds-missing", {"actuators.wheel_speeds_rpm": DELETE},
         ("[actuators] wheel_speeds_rpm is missing", "rpm"), VSCMG_SLEW),
    _scn("solve", "vscmg-wheel-speed-outside-bounds", {"actuators.wheel_speeds_rpm": 5000.0},
         ("[actuators] wheel_speeds_rpm", "outside", "3820] rpm"), VSCMG_SLEW),
    _scn("solve", "vscmg-wheel-speed-min-above-max", {"actuators.wheel_speed_min_rpm": 4000.0},
         ("[actuators] wheel_speed_min_rpm = 4000 rpm", "wheel_speed_max_rpm"), VSCMG_SLEW),
    _scn("solve", "vscmg-gimbal-angles-count", {"actuators.gimbal_angles_deg": [0.0, 1.0, 2.0]},
         ("[actuators] gimbal_angles_deg has 3 entries", "4 units"), VSCMG_SLEW),
    _scn("solve", "vscmg-rooftop-starts-singular", {"actuators.geometry": "rooftop"},
         ("[actuators] gimbal_angles_deg", "singularity measure", "singularity_floor = 0.3"),
         VSCMG_SLEW),
    _scn("solve", "vscmg-custom-without-axes", {"actuators.geometry": "custom"},
         ("[actuators] gimbal_axes is missing", "3 numbers per unit"), VSCMG_SLEW),
    _scn("solve", "vscmg-custom-axes-not-perpendicular",
         {"actuators.geometry": "custom", "actuators.gimbal_axes": [0.0, 0.0, 1.0] * 4,
          "actuators.spin_axes": [1.0, 0.0, 1.0] * 4},
         ("[actuators] spin_axes", "not perpendicular", "unit 0"), VSCMG_SLEW),
    _scn("solve", "vscmg-axes-without-custom", {"actuators.gimbal_axes": [0.0, 0.0, 1.0] * 4},
         ("[actuators] gimbal_axes is only used with geometry = 'custom'",), VSCMG_SLEW),
    _scn("solve", "vscmg-orthogonal-gimbals", {"actuators.geometry": "orthogonal"},
         ("[actuators] geometry = 'orthogonal'", "'reaction_wheels'"), VSCMG_SLEW),
    _scn("solve", "vscmg-wheel-inertia-triangle", {"actuators.wheel_spin_inertia_kgm2": 0.05},
         ("[actuators] wheel_spin_inertia_kgm2", "I_s <= 2 I_t"), VSCMG_SLEW),
    _scn("solve", "vscmg-gimbal-rate-zero", {"actuators.gimbal_rate_max_deg_s": 0.0},
         ("[actuators] gimbal_rate_max_deg_s = 0.0 deg/s", "(0, 3600]"), VSCMG_SLEW),
    _scn("solve", "vscmg-backoff-too-large", {"actuators.limit_backoff_fraction": 0.5},
         ("[actuators] limit_backoff_fraction = 0.5", "[0, 0.5)"), VSCMG_SLEW),
    _scn("solve", "vscmg-with-ideal-torque-limit", {"actuators.torque_max_Nm": 0.5},
         ("[actuators] torque_max_Nm", "type = 'ideal_torque'", "gimbal_torque_max_Nm"),
         VSCMG_SLEW),
    _scn("solve", "vscmg-slew-not-rest-to-rest", {"initial.rate_deg_s": [1.0, 0.0, 0.0]},
         ("[initial] rate_deg_s", "rest to rest"), VSCMG_SLEW),
    _scn("solve", "vscmg-reaction-wheel-slew", {"actuators.type": "reaction_wheels"},
         ("[actuators] type = 'reaction_wheels'", "'ideal_torque' and 'vscmg'"), VSCMG_SLEW),
    _scn("solve", "ideal-torque-with-unit-keys", {"actuators.gimbal_rate_max_deg_s": 10.0},
         ("[actuators] gimbal_rate_max_deg_s", "type = 'ideal_torque'"), SLEW),
    _scn("solve", "ideal-torque-without-limit", {"actuators.torque_max_Nm": DELETE},
         ("[actuators] torque_max_Nm is missing", "N m"), SLEW),
    _scn("track", "track-vscmg-reaction-wheels", {"actuators.type": "reaction_wheels",
                                                  "actuators.geometry": "orthogonal",
                                                  "actuators.wheel_speeds_rpm": 0.0},
         ("[actuators] type = 'reaction_wheels'", "'vscmg'")),
    _scn("track", "track-vscmg-chaser-lighter-than-units",
         {"actuators.type": "vscmg", "actuators.wheel_speeds_rpm": 2865.0,
          "actuators.wheel_mass_kg": 60.0},
         ("[chaser] mass_kg = 200 kg", "units' mass 244 kg", "whole vehicle")),
    _scn("nmpc", "nmpc-vscmg-wheel-speeds-missing", {"actuators.type": "vscmg"},
         ("[actuators] wheel_speeds_rpm is missing",)),
    Row("validate-scenario-not-vscmg", ("validate", "--scenario", "{scn}", "--out", "{out}"),
        INPUT, ("--scenario takes a VSCMG slew", "RigidSlewSpec", "slew_vscmg"), {}, SLEW),
    _scn("track", "track-reference-ocp-unknown", {"closed_loop.track.reference_ocp": "vscmg"},
         ("[closed_loop.track] reference_ocp", "'vscmg'", "'actuators'", "'ideal_torque'"),
         VSCMG_DOCKING),
    _scn("campaign", "campaign-vscmg-wheel-index-beyond-units",
         {"dispersion/parameters/actuators.wheel_speeds_rpm.4": {"dist": "uniform",
                                                                 "low": 2800.0,
                                                                 "high": 2900.0}},
         ("'actuators.wheel_speeds_rpm.4'", "has 4 components (0 .. 3)"), VSCMG_DOCKING),
    _scn("campaign", "campaign-vscmg-law-draws-wheel-speed-beyond-bound",
         {"dispersion/parameters/actuators.wheel_speeds_rpm.0": {"dist": "uniform",
                                                                 "low": 2600.0,
                                                                 "high": 4000.0}},
         ("'actuators.wheel_speeds_rpm.0' can draw high = 4000.0",
          "[actuators] wheel_speeds_rpm", "1910, 3820] rpm"), VSCMG_DOCKING),
    _scn("campaign", "campaign-vscmg-dispersed-geometry-singular",
         {"dispersion/parameters/actuators.geometry": "rooftop"},
         ("[actuators] gimbal_angles_deg", "singularity measure", "singularity_floor"),
         VSCMG_DOCKING),
    _scn("solve", "solve-vscmg-plan-limit-fraction-above-one",
         {"actuators.plan_limit_fraction": 1.5}, ("[actuators] plan_limit_fraction", "1.5"),
         VSCMG_DOCKING),
]


# --- output paths that cannot be written, or folders of another kind
def _file(root: Path) -> None:
    (root / "row" / "afile").write_text("not a folder\n")


_SOLVE_OK = ("solve", str(DOCKING))
for cmd, pre in (("solve", _SOLVE_OK), ("nmpc", ("nmpc", str(DOCKING))),
                 ("track", ("track", str(DOCKING))),
                 ("campaign", ("campaign", str(DOCKING), "--runs", "2")),
                 ("simulate", ("simulate",))):
    ROWS += [
        Row(f"{cmd}-out-is-a-file", (*pre, "--out", "{tmp}/afile"), FOLDER,
            ("--out", "afile", "is a file"), setup=_file),
        Row(f"{cmd}-out-under-a-file", (*pre, "--out", "{tmp}/afile/sub"), FOLDER,
            ("--out", "afile/sub", "Not a directory"), setup=_file),
        Row(f"{cmd}-out-unwritable", (*pre, "--out", "/proc/arpo-nope"), FOLDER,
            ("--out", "/proc/arpo-nope", "cannot create")),
    ]
ROWS += [
    Row("solve-into-closed-loop-folder", (*_SOLVE_OK, "--out", "{cl}"), FOLDER,
        ("--out", "arpo nmpc / arpo track", "not of arpo solve")),
    Row("nmpc-into-solve-folder", ("nmpc", str(DOCKING), "--out", "{sv}"), FOLDER,
        ("--out", "arpo solve", "not of arpo nmpc")),
    Row("track-into-solve-folder", ("track", str(DOCKING), "--out", "{sv}"), FOLDER,
        ("--out", "arpo solve",)),
    Row("campaign-into-closed-loop-folder",
        ("campaign", str(DOCKING), "--runs", "2", "--out", "{cl}"), FOLDER,
        ("--out", "arpo nmpc / arpo track", "not of arpo campaign")),
    Row("simulate-into-solve-folder", ("simulate", "--out", "{sv}"), FOLDER,
        ("--out", "arpo solve", "not of arpo simulate")),
    Row("export-out-is-a-folder", ("export", "{sv}", "--to", "csv", "--out", "{tmp}"), FOLDER,
        ("--out", "is a folder")),
    Row("export-out-under-a-file", ("export", "{sv}", "--to", "csv", "--out", "{tmp}/afile/x"),
        FOLDER, ("--out", "afile", "is a file"), setup=_file),
    Row("animate-out-is-a-folder", ("animate", "{cl}", "--out", "{tmp}"), FOLDER,
        ("--out", "is a folder")),
    Row("animate-still-under-a-file", ("animate", "{cl}", "--out", "{tmp}/a.gif", "--still",
                                       "{tmp}/afile/s.png"), FOLDER,
        ("--still", "is a file"), setup=_file),
]


# --- readers: folders that are missing, of another kind, incomplete or inconsistent
def _truncate(name: str, keep: float) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        for folder in (d / "cl", d / "sv"):
            f = folder / name
            if f.is_file():
                data = f.read_bytes()
                f.write_bytes(data[: int(len(data) * keep)])
    return damage


def _remove(name: str) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        for folder in (d / "cl", d / "sv"):
            if (folder / name).is_file():
                (folder / name).unlink()
    return damage


def _manifest_edit(folder: str, **changes: Any) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        path = d / folder / "manifest.json"
        doc = json.loads(path.read_text())
        for k, v in changes.items():
            if v is DELETE:
                doc.pop(k, None)
            else:
                doc[k] = v
        path.write_text(json.dumps(doc))
    return damage


def _random_bytes(name: str, record: bool) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        f = d / "sv" / name
        f.write_bytes(np.random.default_rng(7).bytes(4096))
        if not record:
            _manifest_edit("sv", checksums=DELETE)(d)
    return damage


def _edit_last_row(d: Path) -> None:
    """Same size, one digit changed: only the checksum can tell."""
    f = d / "cl" / "steps.csv"
    text = f.read_text()
    i = text.rindex("\n", 0, len(text) - 1) + 1
    j = i + next(k for k, c in enumerate(text[i:]) if c.isdigit() and c != "9")
    f.write_text(text[:j] + str(int(text[j]) + 1) + text[j + 1:])


def _solve_manifest_into_closed_loop(d: Path) -> None:
    shutil.copy(d / "sv" / "manifest.json", d / "cl" / "manifest.json")


def _fewer_knots(d: Path) -> None:
    """A shorter reference written properly, with its checksum updated: the knot count
    and time span recorded at solve time still disagree."""
    ref = _reference(21)
    write_npz(d / "sv" / "reference.npz", ref)
    doc = json.loads((d / "sv" / "manifest.json").read_text())
    doc["checksums"].update(file_records(d / "sv", ["reference.npz"]))
    (d / "sv" / "manifest.json").write_text(json.dumps(doc))


ROWS += [
    Row("animate-missing-folder", ("animate", "{tmp}/nothere"), FOLDER, ("no such folder",)),
    Row("animate-empty-folder", ("animate", "{tmp}"), FOLDER, ("not an approach folder",)),
    Row("animate-truncated-steps", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("inconsistent folder", "steps.csv holds", "rows up to t =", "status 'docked'",
         "truncated"), setup=_truncate("steps.csv", 0.3)),
    Row("animate-edited-steps", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("inconsistent folder", "steps.csv", "SHA-256"), setup=_edit_last_row),
    Row("animate-no-snapshot", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "snapshot.npz is missing"), setup=_remove("snapshot.npz")),
    Row("animate-no-events", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "events.jsonl is missing"), setup=_remove("events.jsonl")),
    Row("animate-no-manifest", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "no manifest.json"), setup=_remove("manifest.json")),
    Row("animate-manifest-garbage", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("manifest.json", "JSON"),
        setup=lambda d: (d / "cl" / "manifest.json").write_bytes(b"\x00{garbage")),
    Row("animate-vscmg-record-garbage", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("vscmg.csv", "not a VSCMG record's"),
        setup=lambda d: (d / "cl" / "vscmg.csv").write_text("t,alpha\n0,nan\n")),
    Row("animate-still-running", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "running", "--incomplete"),
        setup=_manifest_edit("cl", status="running")),
    Row("animate-rows-disagree", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("inconsistent folder", "records 1000000 rows"),
        setup=_manifest_edit("cl", rows=10**6, checksums=DELETE)),
    Row("animate-mixed-folder", ("animate", "{cl}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "reference.npz is missing"),
        setup=_solve_manifest_into_closed_loop),
    Row("animate-campaign-folder", ("animate", "{tmp}"), FOLDER, ("arpo campaign",),
        setup=lambda d: (d / "row" / "manifest.json").write_text(json.dumps(
            {"format": "arpo-campaign/1"}))),
    Row("animate-solve-no-target", ("animate", "{sv}", "--out", "{tmp}/a.gif"), FOLDER,
        ("incomplete folder", "target_attitude.npz is missing"),
        setup=_remove("target_attitude.npz")),
    Row("export-closed-loop-folder", ("export", "{cl}", "--to", "csv", "--out", "{tmp}/r.csv"),
        FOLDER, ("arpo nmpc / arpo track", "not of arpo solve")),
    Row("export-failed-solve", ("export", "{sv}", "--to", "csv", "--out", "{tmp}/r.csv"),
        FOLDER, ("failed", "IPOPT stopped"),
        setup=_manifest_edit("sv", success=False, failure="IPOPT stopped: max_iter")),
    Row("export-truncated-reference", ("export", "{sv}", "--to", "npz", "--out", "{tmp}/r.npz"),
        FOLDER, ("inconsistent folder", "reference.npz"), setup=_truncate("reference.npz", 0.5)),
    Row("export-random-reference", ("export", "{sv}", "--to", "csv", "--out", "{tmp}/r.csv"),
        FOLDER, ("inconsistent folder", "reference.npz"),
        setup=_random_bytes("reference.npz", record=True)),
    Row("export-random-reference-unrecorded",
        ("export", "{sv}", "--to", "csv", "--out", "{tmp}/r.csv"), FOLDER,
        ("reference.npz", "damaged"), setup=_random_bytes("reference.npz", record=False)),
    Row("export-fewer-knots", ("export", "{sv}", "--to", "csv", "--out", "{tmp}/r.csv"),
        FOLDER, ("inconsistent folder", "21 knots", "41 knots"), setup=_fewer_knots),
    Row("export-no-reference", ("export", "{sv}", "--to", "csv", "--out", "{tmp}/r.csv"),
        FOLDER, ("incomplete folder", "reference.npz is missing"),
        setup=_remove("reference.npz")),
    Row("animate-unknown-suffix", ("animate", "{cl}", "--out", "{tmp}/a.avi"), INPUT,
        ("unknown animation format",)),
    Row("export-oem-without-epoch", ("export", "{sv}", "--to", "oem", "--out", "{tmp}/r.oem"),
        INPUT, ("epoch",)),
    Row("export-missing-folder", ("export", "{tmp}/nothere", "--to", "csv", "--out",
                                  "{tmp}/r.csv"), FOLDER, ("no such folder",)),
    Row("export-not-a-solve-folder", ("export", "{tmp}", "--to", "csv", "--out",
                                      "{tmp}/r.csv"), FOLDER, ("not a folder written by",)),
    Row("export-refinement-of-an-unrefined-solve",
        ("export", "{sv}", "--to", "refinement-md", "--out", "{tmp}/r.md"), INPUT,
        ("no mesh refinement", "[refinement] enabled = true")),
]
ROWS.append(_scn("solve", "transfer-refinement-roll-starts",
                 {"refinement.enabled": True, "refinement.roll_starts": 2},
                 ("[refinement] roll_starts = 2", "docking"), TRANSFER))

# --- [rate_limits] of the docking OCP: the keys' ranges, and limits the start already breaks
ROWS += [
    _scn("solve", "rate-limits-body-zero", {"rate_limits.body_rate_max_deg_s": 0.0},
         ("[rate_limits] body_rate_max_deg_s = 0.0 deg/s",)),
    _scn("solve", "rate-limits-relative-below-start",
         {"rate_limits.relative_rate_max_deg_s": 0.1},
         ("[rate_limits] relative_rate_max_deg_s = 0.1 deg/s", "initial", "raise it above")),
    _scn("solve", "rate-limits-body-below-tumble", {"rate_limits.body_rate_max_deg_s": 1.0},
         ("[rate_limits] body_rate_max_deg_s = 1 deg/s", "tumble", "synchronised")),
    _scn("solve", "line-of-sight-half-angle-90", {"line_of_sight.half_angle_deg": 90.0},
         ("[line_of_sight] half_angle_deg = 90.0 deg",)),
    _scn("solve", "plume-range-zero", {"plume.half_angle_deg": 30.0, "plume.range_m": 0.0},
         ("[plume] range_m = 0.0 m",)),
    _scn("nmpc", "nmpc-without-frame-rotation", {"model.attitude_frame_rotation": False},
         ("[model] attitude_frame_rotation = false", "arpo solve only")),
    _scn("solve", "approach-cone-switch", {"approach_cone.switch": "optimal"},
         ("[approach_cone] switch", "'optimal'")),
    _scn("solve", "approach-cone-free-switch-with-roll-starts",
         {"approach_cone.switch": "free", "refinement.enabled": True,
          "refinement.roll_starts": 2},
         ("[approach_cone] switch = 'free'", "roll_starts")),
]


# --- phases, appendage ellipsoids and the attitude-error limit (scenarios/docking_phases.toml)
PHASES = SCENARIOS / "docking_phases.toml"


def _phase_edit(i: int, **changes: Any) -> list[dict[str, Any]]:
    """The shipped ``[[phases]]`` with entry ``i`` changed (``DELETE`` removes a key)."""
    phases = [dict(p) for p in read_toml(PHASES)["phases"]]
    for k, v in changes.items():
        if v is DELETE:
            phases[i].pop(k, None)
        else:
            phases[i][k] = v
    return phases


_ARRAY = dict(read_toml(PHASES)["keep_out"]["ellipsoids"][0])
ROWS += [
    _scn("solve", "phases-duration-reversed", {"phases": _phase_edit(1, duration_s=[60.0, 10.0])},
         ("[phases[1]] duration_s", "upper bound is below"), PHASES),
    _scn("solve", "phases-duration-zero", {"phases": _phase_edit(0, duration_s=[0.0, 10.0])},
         ("[phases[0]] duration_s[0] = 0.0 s",), PHASES),
    _scn("solve", "phases-beyond-horizon", {"horizon.upper_s": 500.0},
         ("[phases] duration_s", "760", "[horizon]"), PHASES),
    _scn("solve", "phases-N-disagrees", {"discretisation.N": 40},
         ("[discretisation] N = 40", "30 intervals"), PHASES),
    _scn("solve", "phases-unknown-key", {"phases": _phase_edit(2, approach_cone=True)},
         ("[phases[2]]", "unknown key 'approach_cone'"), PHASES),
    _scn("solve", "phases-constraint-without-table",
         {"phases": _phase_edit(0, plume=True)}, ("[phases[0]] plume = true", "[plume]"),
         PHASES),
    _scn("solve", "phases-repeated-name", {"phases": _phase_edit(1, name="approach")},
         ("[phases[1]] name", "'approach'", "repeated"), PHASES),
    _scn("solve", "phases-hold-tolerance-zero",
         {"phases": _phase_edit(1, hold_velocity_tolerance_m_s=0.0)},
         ("[phases[1]] hold_velocity_tolerance_m_s = 0.0 m/s",), PHASES),
    _scn("solve", "phases-with-refinement-roll-starts",
         {"refinement.enabled": True, "refinement.roll_starts": 2},
         ("[refinement] roll_starts", "[[phases]]", "homotopy"), PHASES),
    _scn("nmpc", "nmpc-with-appendage-ellipsoids", {},
         ("[keep_out.ellipsoids]", "solar_array", "closed loop (nmpc)", "does not model"),
         PHASES),
    _scn("track", "track-with-appendage-ellipsoids", {},
         ("[keep_out.ellipsoids]", "solar_array", "closed loop (track)"), PHASES),
    _scn("solve", "phases-with-fuel", {"objective.type": "minimum_fuel"},
         ("[objective] type", "[[phases]]", "fuel"), PHASES),
    _scn("solve", "ellipsoid-contains-start",
         {"keep_out.ellipsoids": [{**_ARRAY, "centre_m": [0.0, 0.0, 0.0],
                                   "semi_axes_m": [70.0, 70.0, 70.0]}]},
         ("[keep_out.ellipsoids[0]] semi_axes_m", "initial position"), PHASES),
    _scn("solve", "ellipsoid-semi-axes-negative",
         {"keep_out.ellipsoids": [{**_ARRAY, "semi_axes_m": [6.0, -1.0, 1.6]}]},
         ("[keep_out.ellipsoids[0]] semi_axes_m[1] = -1.0 m",), PHASES),
    _scn("solve", "ellipsoid-name-reserved",
         {"keep_out.ellipsoids": [{**_ARRAY, "name": "keep_out"}]},
         ("[keep_out.ellipsoids[0]] name", "reserved"), PHASES),
    _scn("solve", "ellipsoid-not-a-table", {"keep_out.ellipsoids": [1.0, 2.0]},
         ("[keep_out.ellipsoids]", "array of tables"), PHASES),
    _scn("solve", "attitude-error-180", {"attitude_error.max_deg": 180.0},
         ("[attitude_error] max_deg = 180.0 deg",), PHASES),
]


# ------------------------------------------------------------------------------ fixtures


def _reference(n: int) -> Reference:
    """A chaser fixed in the tumbling target's body, ``n`` knots over 60 s (LVLH)."""
    t = np.linspace(0.0, 60.0, n)
    Rt = np.stack([exp_so3(TUMBLE * tk) for tk in t])
    b = np.einsum("nij,j->ni", Rt, np.array([0.3, -9.0, 0.2]))
    return Reference.from_arrays(t, b, np.zeros((n, 3)), np.zeros((n, 3)), R=Rt,
                                 frame=ReferenceFrame.TARGET_LVLH,
                                 target_orbit=TargetOrbit(ORBIT))


@pytest.fixture(scope="module")
def solve_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A solve output folder as ``arpo solve`` lays it out (reference, target attitude,
    manifest with kind, checksums and the reference's knots), written by the toolkit's
    writers without solving."""
    d = tmp_path_factory.mktemp("solve") / "sv"
    d.mkdir()
    ref = _reference(41)
    write_npz(d / "reference.npz", ref)
    np.savez(d / "target_attitude.npz", t_s=ref.t, q_lvlh_wxyz=rot_to_quat(ref.R),
             omega_body_rad_s=np.tile(TUMBLE, (len(ref), 1)))
    write_manifest(d / "manifest.json", {
        "kind": "solve", "scenario": {"name": "fixed", "kind": "docking"},
        "scenario_table": {}, "solver_stats": [], "success": True, "verified": True,
        "failure": None, "reference": {"knots": len(ref), "t_span_s": list(ref.t_span)},
        "checksums": file_records(d, ["reference.npz", "target_attitude.npz"]),
    }, versions=False)
    return d


def test_the_solve_folder_fixture_is_accepted(solve_folder: Path, docking_run: Path,  # noqa: F811
                                              tmp_path: Path) -> None:
    """Undamaged, both folders convert and load: the rows below fail because of their one
    damage, not because of the fixtures."""
    from guidance.apps.animate import load_approach

    assert main(["export", str(solve_folder), "--to", "csv", "--out",
                 str(tmp_path / "r.csv")]) == 0
    assert (tmp_path / "r.csv").read_text().count("\n") > 41
    assert load_approach(solve_folder).t.size == 41
    assert load_approach(docking_run).status == "docked"
    # the closed loop's final manifest records what the folder holds
    man = json.loads((docking_run / "manifest.json").read_text())
    lines = (docking_run / "steps.csv").read_text().splitlines()
    rows = [ln for ln in lines if not ln.startswith("#")][1:]  # comments, header, rows
    assert man["kind"] == "closed_loop_run" and man["rows"] == len(rows) == man["steps"] + 1
    assert man["checksums"] == file_records(docking_run, ["steps.csv", "events.jsonl",
                                                          "snapshot.npz"])


@pytest.fixture
def no_nlp(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[str]]:
    """Replace the NLP and QP constructors: a row that reaches them is recorded. The one
    exception is the two-variable ``option_check`` NLP with which ``ocp.solvers`` checks
    the solver options while the scenario is read (milliseconds, no problem in it)."""
    calls: list[str] = []

    def refuse(name: str, real: Callable[..., Any]) -> Callable[..., Any]:
        def f(*args: Any, **kwargs: Any) -> Any:
            if name == "nlpsol" and args and args[0] == "option_check":
                return real(*args, **kwargs)
            calls.append(f"{name}({args[0] if args else ''})")
            raise AssertionError(f"casadi.{name} called: a bad input reached a build")
        return f

    for name in ("nlpsol", "qpsol", "conic"):
        monkeypatch.setattr(casadi, name, refuse(name, getattr(casadi, name)))

    def no_campaign(*args: Any, **kwargs: Any) -> Any:
        # its runs build in worker processes, out of reach of the patches above
        calls.append("run_campaign")
        raise AssertionError("a bad input reached run_campaign")

    monkeypatch.setattr(guidance.apps.campaign, "run_campaign", no_campaign)
    yield calls


# ------------------------------------------------------------------------------ corpus


def test_the_corpus_covers_every_command_and_table() -> None:
    """At least 120 rows; every subcommand appears; every table of every scenario kind and
    every ``[closed_loop.*]`` table is edited by at least one row."""
    from guidance.scenario.closed_loop import CLOSED_LOOP_SECTIONS
    from guidance.scenario.sections import KIND_SECTIONS

    assert len(ROWS) >= 120, len(ROWS)
    assert len({r.id for r in ROWS}) == len(ROWS)
    commands = {r.argv[0] for r in ROWS}
    assert {"solve", "export", "nmpc", "track", "animate", "campaign", "simulate",
            "validate", "bridge"} <= commands
    tables_edited = {p.rsplit(".", 1)[0] for r in ROWS if r.edits for p in r.edits
                     if "/" not in p}
    tables_edited |= {p for r in ROWS if r.edits for p, v in r.edits.items()  # [[a.b]]
                      if isinstance(v, list) and v and isinstance(v[0], Mapping)}
    names = {s.name for sections in KIND_SECTIONS.values() for s in sections}
    names |= {s.name for s in CLOSED_LOOP_SECTIONS}
    assert names - tables_edited - {"target"} <= set(), names - tables_edited
    assert any(r.id.startswith("campaign-") and r.edits and "dispersion" in str(r.edits)
               for r in ROWS)


@pytest.mark.parametrize("row", ROWS, ids=[r.id for r in ROWS])
def test_bad_input(row: Row, tmp_path: Path, docking_run: Path,  # noqa: F811
                   solve_folder: Path, no_nlp: list[str]) -> None:
    """The row's input is refused in one line on stderr with its exit status, names what
    is wrong, within the bound, before any build, leaving no new file behind."""
    tmp = tmp_path / "row"
    tmp.mkdir()
    cl, sv = tmp_path / "cl", tmp_path / "sv"
    shutil.copytree(docking_run, cl)
    shutil.copytree(solve_folder, sv)
    if row.setup is not None:
        row.setup(tmp_path)
    scn = tmp_path / "scenario.toml"
    if row.edits is not None:
        scn.write_text(toml_text(edited(row.base, row.edits)), encoding="utf-8")
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    argv = [a.format(scn=scn, out=tmp / "out", tmp=tmp, cl=cl, sv=sv) for a in row.argv]
    err, out = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with redirect_stderr(err), redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    elapsed = time.perf_counter() - t0
    text = err.getvalue()
    assert code == row.code, f"exit {code} ({EXIT_CODES.get(code)}): {text}{out.getvalue()}"
    lines = text.splitlines()
    assert len(lines) == 1 and text.endswith("\n"), text
    assert re.match(r"arpo( [a-z]+)?: error: ", lines[0]), text
    assert "Traceback" not in text and "Traceback" not in out.getvalue()
    for word in row.words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    assert elapsed < BOUND_S, f"{elapsed:.1f} s"
    assert no_nlp == []
    after = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    new = sorted(str(p.relative_to(tmp_path)) for p in after if p not in before)
    changed = sorted(str(p.relative_to(tmp_path)) for p in after
                     if p in before and after[p] != before[p])
    assert new == [] and changed == [], (new, changed)

