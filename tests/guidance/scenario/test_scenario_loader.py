"""Scenario files -> validated problem specs (guidance.scenario.loader), and their docs.

Every shipped scenario loads into the spec of its family with the values of the file in SI
(degrees and km converted once); every bad input the issue names is rejected at LOAD time
(no NLP is built) with ONE line naming the file and the ``[table] key``: inconsistent
ports, a cone half-angle outside (0, 90) deg, a keep-out region not smaller than the
initial separation, N < 1, non-positive horizons, wrong keys, types, units and ranges.
``docs/scenario-schema.md`` is the generator's output (it cannot drift from the loader).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.errors import ScenarioError
from dynamics.gravity import EARTH
from dynamics.quaternion import quat_to_rot
from guidance.scenario import ScenarioKind, load_scenario, read_toml, scenario_from_dict
from guidance.scenario.docs import schema_document
from ocp.problems import DockingSpec, KeepOutFrame, RigidSlewSpec, TransferSpec

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
SHIPPED = ("docking_tumbling.toml", "cw_transfer.toml", "min_time_slew.toml")
DOCKING = SCENARIOS / "docking_tumbling.toml"


def _docking_raw() -> dict[str, Any]:
    return read_toml(DOCKING)


def _reject(raw: dict[str, Any], match: str) -> str:
    with pytest.raises(ScenarioError, match=match) as info:
        scenario_from_dict(raw, "docking_tumbling.toml")
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert msg.startswith("docking_tumbling.toml: "), msg
    return msg


# ------------------------------------------------------------------------------ shipped
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads(name: str) -> None:
    """Each file under scenarios/ (except the bridge's own format) gives its family's spec,
    an epoch (so OEM/AEM are written) and the IPOPT configuration."""
    sc = load_scenario(SCENARIOS / name)
    spec_type = {ScenarioKind.DOCKING: DockingSpec, ScenarioKind.TRANSFER: TransferSpec,
                 ScenarioKind.SLEW: RigidSlewSpec}[sc.kind]  # fmt: skip
    assert isinstance(sc.spec, spec_type)
    assert sc.name == Path(name).stem and sc.epoch_utc == "2025-03-01T12:00:00Z"
    assert sc.solver.plugin == "ipopt" and sc.solver.options["tol"] == 1e-8
    assert sc.raw == read_toml(SCENARIOS / name)


def test_docking_scenario_values_are_si() -> None:
    """The docking file's numbers reach the spec converted: a = R_E + 400 km, the tumble
    2.3 deg/s about (0.5, 2, 1) in rad/s, the 20 deg cone and its 1 deg margin in rad; the
    ports and limits as written; the keep-out sphere of 8 m fixed in the target body."""
    sc = load_scenario(DOCKING)
    s = sc.spec
    assert isinstance(s, DockingSpec)
    assert s.orbit.semi_major_axis_m == EARTH.radius + 400e3 and s.orbit.eccentricity == 0.0
    w = np.array([0.5, 2.0, 1.0])
    np.testing.assert_allclose(s.target_state.omega_body_rad_s,
                               np.radians(2.3) * w / np.linalg.norm(w), rtol=1e-15)
    cone = s.constraints.approach_cone
    assert cone is not None and cone.half_angle_rad == pytest.approx(math.radians(20.0))
    assert cone.margin_rad == pytest.approx(math.radians(1.0))
    ko = s.constraints.keep_out
    assert ko is not None and ko.is_sphere and ko.semi_axes_m[0] == 8.0
    assert ko.frame is KeepOutFrame.TARGET_BODY
    np.testing.assert_array_equal(s.chaser_port.position_m, [0.8, 0.0, 0.0])
    np.testing.assert_array_equal(s.target_port.axis, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(s.actuators.thrust_max_N, [5.0, 5.0, 5.0])
    assert s.horizon.is_free and s.objective.time_weight == 1.0
    assert s.discretisation.N == 40 and s.discretisation.n_substeps == 4
    el = sc.orbit_elements
    assert el is not None and el.i == pytest.approx(math.radians(51.6))
    assert sc.chaser_name == "CHASER" and sc.target_name == "TARGET"
    assert sc.verification.capture_radius_m == 0.005


def test_transfer_and_slew_scenarios_convert_thrust_and_attitude() -> None:
    """Transfer: acceleration bound = thrust / mass (0.3 N / 150 kg). Slew: the final
    attitude is the initial one turned by 90 deg about (1, 1, 1)/sqrt(3) (body axis)."""
    tr = load_scenario(SCENARIOS / "cw_transfer.toml").spec
    assert isinstance(tr, TransferSpec) and tr.model == "cw"
    np.testing.assert_allclose(tr.accel_max_m_s2, 0.3 / 150.0, rtol=1e-15)
    np.testing.assert_array_equal(tr.x0, [100.0, -1500.0, 50.0, 0.0, 0.0, 0.0])
    sl = load_scenario(SCENARIOS / "min_time_slew.toml").spec
    assert isinstance(sl, RigidSlewSpec)
    R = np.asarray(quat_to_rot(sl.qf_wxyz), dtype=float)
    e = np.ones(3) / math.sqrt(3.0)
    np.testing.assert_allclose(R @ e, e, atol=1e-15)  # the axis is fixed
    assert math.degrees(math.acos((np.trace(R) - 1.0) / 2.0)) == pytest.approx(90.0)


def test_schema_document_is_committed_and_current() -> None:
    """docs/scenario-schema.md equals the generator's output (regenerate with
    ``python -m guidance.scenario.docs docs/scenario-schema.md``)."""
    committed = (ROOT / "docs" / "scenario-schema.md").read_text(encoding="utf-8")
    assert committed == schema_document()
    for table in ("[ports.chaser]", "[keep_out]", "[approach_cone]", "[final]", "[spacecraft]"):
        assert f"`{table}`" in committed


def test_dispersion_table_is_accepted_and_ignored() -> None:
    """``[dispersion]`` belongs to ``arpo campaign``: present, it changes nothing here."""
    raw = _docking_raw()
    raw["dispersion"] = {"seed": 1, "parameters": {"target.tumble_rate_deg_s": 3.0}}
    sc = scenario_from_dict(raw, "x.toml")
    assert sc.raw["dispersion"]["seed"] == 1 and sc.name == "docking_tumbling"


def test_overrides_revalidate_and_tumble_as_magnitude() -> None:
    """``with_overrides`` reloads from the raw table (N, solver); a tumble given as a
    vector equals the magnitude-and-axis form; giving both forms is an error."""
    sc = load_scenario(DOCKING)
    other = sc.with_overrides(N=12, solver="fatrop")
    assert other.spec.discretisation.N == 12 and other.solver.plugin == "fatrop"
    assert sc.spec.discretisation.N == 40  # the original is unchanged
    raw = _docking_raw()
    w = np.array([0.5, 2.0, 1.0])
    both = copy.deepcopy(raw)
    both["target"]["rate_deg_s"] = list(w)
    _reject(both, r"\[target\]: give at most one of rate_deg_s, tumble_axis")
    del raw["target"]["tumble_rate_deg_s"], raw["target"]["tumble_axis"]
    raw["target"]["rate_deg_s"] = list(2.3 * w / np.linalg.norm(w))
    s2 = scenario_from_dict(raw, "x.toml").spec
    assert isinstance(s2, DockingSpec) and isinstance(sc.spec, DockingSpec)
    np.testing.assert_allclose(s2.target_state.omega_body_rad_s,
                               sc.spec.target_state.omega_body_rad_s, rtol=1e-14)


# ------------------------------------------------------------------------------ rejections
def _set(path: str, value: Any) -> dict[str, Any]:
    raw = _docking_raw()
    node = raw
    *parents, key = path.split(".")
    for p in parents:
        node = node[p]
    node[key] = value
    return raw


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("ports.chaser.roll_reference", [0.6, 0.8, 0.0],
         r"\[ports.chaser\] roll_reference = .* is not perpendicular to axis"),
        ("ports.target.roll_reference", [0.0, 1.0, 0.1],
         r"\[ports.target\] roll_reference .* not perpendicular"),
        ("ports.target.axis", [0.0, 0.0, 0.0], r"\[ports.target\] axis = .* is zero"),
        ("ports.chaser.position_m", [0.8, 0.0], r"\[ports.chaser\] position_m has 2 entries"),
    ],
)
def test_inconsistent_ports_are_rejected(path: str, value: Any, match: str) -> None:
    """A roll reference must lie on the port face (perpendicular to the axis); axes are
    directions (normalised, not zero); positions are 3-vectors."""
    _reject(_set(path, value), match)


@pytest.mark.parametrize("angle", [0.0, 90.0, 120.0, -10.0])
def test_cone_half_angle_outside_open_interval_is_rejected(angle: float) -> None:
    """The half-angle lies in (0, 90) deg, exclusive."""
    msg = _reject(_set("approach_cone.half_angle_deg", angle),
                  r"\[approach_cone\] half_angle_deg = .* deg is out of range")  # fmt: skip
    assert "valid (0, 90) deg" in msg


def test_cone_margin_not_below_half_angle_is_rejected() -> None:
    """The NLP tightening must leave a cone (margin < half-angle): named by the key, both
    angles in the degrees the file is written in (20 deg is the scenario's half-angle)."""
    _reject(_set("approach_cone.margin_deg", 25.0),
            r"\[approach_cone\] margin_deg = 25 deg must be smaller than half_angle_deg = 20 deg")


@pytest.mark.parametrize("extra", [0.0, 5.0])
def test_keep_out_not_smaller_than_initial_separation_is_rejected(extra: float) -> None:
    """The chaser starts |(10, -60, 5)| = 61.03 m away: a radius equal to it, or larger,
    puts the chaser inside the keep-out region at t = 0."""
    sep = float(np.linalg.norm([10.0, -60.0, 5.0]))
    msg = _reject(_set("keep_out.radius_m", sep + extra),
                  r"\[keep_out\] radius_m = .* m is not smaller than the initial separation")
    assert "61.03" in msg and "[chaser] position_lvlh_m" in msg


def test_keep_out_inflated_past_the_chaser_is_rejected_by_the_spec_with_the_key() -> None:
    """Just below the separation, the 3 % NLP inflation still reaches the chaser: the
    spec's own check (naming its field) is re-raised with the TOML key."""
    _reject(_set("keep_out.radius_m", 60.0), r"\[keep_out\] radius_m: keep_out.semi_axes_m")


def test_keep_out_ellipsoid_in_the_target_frame_containing_the_chaser_is_rejected() -> None:
    """An ellipsoid is checked in its own frame (target body, rotated by q_t): semi-axes
    twice the chaser's target-frame coordinates contain it (level 1/2)."""
    raw = _docking_raw()
    del raw["keep_out"]["radius_m"]
    Rt = np.asarray(quat_to_rot(np.array(raw["target"]["q_lvlh_wxyz"])), dtype=float)
    c = Rt.T @ np.array(raw["chaser"]["position_lvlh_m"])
    raw["keep_out"]["semi_axes_m"] = list(2.0 * np.abs(c) + 0.1)
    _reject(raw, r"\[keep_out\] semi_axes_m = .* is not smaller than the initial separation")


@pytest.mark.parametrize("N", [0, -3])
def test_n_below_one_is_rejected(N: int) -> None:
    """[discretisation] N in [1, 10000]."""
    _reject(_set("discretisation.N", N),
            r"\[discretisation\] N = -?\d is out of range: valid \[1, 10000\]")


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"fixed_s": 0.0}, r"\[horizon\] fixed_s = 0.0 s is out of range: valid \(0, 1e\+07\] s"),
        ({"fixed_s": -100.0}, r"\[horizon\] fixed_s = -100.0 s is out of range"),
        ({"lower_s": 0.0, "upper_s": 100.0}, r"\[horizon\] lower_s = 0.0 s is out of range"),
        ({"lower_s": 10.0, "upper_s": -1.0}, r"\[horizon\] upper_s = -1.0 s is out of range"),
        ({"lower_s": 100.0, "upper_s": 10.0}, r"\[horizon\] upper_s = 10 s is below lower_s"),
        ({"lower_s": 10.0}, r"\[horizon\] upper_s is missing"),
        ({"fixed_s": 10.0, "upper_s": 20.0}, r"\[horizon\]: give at most one of fixed_s, upper_s"),
        ({"lower_s": 10.0, "upper_s": 20.0, "guess_s": 30.0}, r"\[horizon\] guess_s = 30 s"),
    ],
)
def test_non_positive_or_inconsistent_horizons_are_rejected(table: dict, match: str) -> None:
    """Horizons are > 0; a free horizon needs lower_s <= guess_s <= upper_s."""
    raw = _docking_raw()
    raw["horizon"] = table
    _reject(raw, match)


def test_time_objective_on_fixed_horizon_is_rejected() -> None:
    """Minimum time needs a free horizon; the message says which keys to use."""
    raw = _docking_raw()
    raw["horizon"] = {"fixed_s": 200.0}
    _reject(raw, r"\[objective\] type = 'minimum_time' has a time term but \[horizon\] is fixed")


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("chaser.mass_kg", "200", r"\[chaser\] mass_kg = '200' is a str; expected a number in kg"),
        ("chaser.mass_kg", -1.0,
         r"\[chaser\] mass_kg = -1.0 kg is out of range: valid \[0.1, 1e\+06\] kg"),
        ("orbit.eccentricity", 1.2,
         r"\[orbit\] eccentricity = 1.2 is out of range: valid \[0, 1\)"),
        ("orbit.altitude_km", -100.0, r"\[orbit\] altitude_km = -100.0 km is out of range"),
        ("objective.type", "min_time", r"\[objective\] type = 'min_time' is not valid"),
        ("model.relative_motion", "clohessy", r"\[model\] relative_motion = 'clohessy'"),
        ("target.q_lvlh_wxyz", [1.0, 1.0, 0.0, 0.0], r"\[target\] q_lvlh_wxyz = .* has norm 1.41"),
        ("chaser.inertia_kgm2", [30.0, 35.0, 100.0],
         r"\[chaser\] inertia_kgm2: .*triangle"),
        ("actuators.thrust_max_N", [5.0, 5.0], r"\[actuators\] thrust_max_N has 2 entries"),
        ("scenario.epoch_utc", "2025-13-01T00:00:00Z", r"\[scenario\] epoch_utc: "),
        ("scenario.kind", "rendezvous", r"\[scenario\] kind = 'rendezvous' is not valid"),
        ("solver.name", "snopt", r"\[solver\] name = 'snopt' is not valid"),
    ],
)
def test_wrong_type_unit_or_range_is_one_line_naming_the_key(path: str, value: Any,
                                                             match: str) -> None:  # fmt: skip
    """Types, ranges, choices, unit quaternions, physical inertias, epochs."""
    _reject(_set(path, value), match)


def test_unknown_keys_and_tables_suggest_the_right_name() -> None:
    """A key with the wrong unit suffix (``half_angle_rad``), a misspelt table, a wrong
    port owner, and a nested table where a value is expected."""
    raw = _docking_raw()
    raw["approach_cone"]["half_angle_rad"] = raw["approach_cone"].pop("half_angle_deg")
    _reject(raw, r"\[approach_cone\]: unknown key 'half_angle_rad'; did you mean 'half_angle_deg'")
    raw = _docking_raw()
    raw["keepout"] = raw.pop("keep_out")
    _reject(raw, r"\[keepout\]: unknown table for a docking scenario; did you mean \[keep_out\]")
    raw = _docking_raw()
    raw["ports"]["chasr"] = raw["ports"].pop("chaser")
    _reject(raw, r"\[ports\]: unknown entry 'chasr'; did you mean \[ports.chaser\]")
    raw = _docking_raw()
    raw["chaser"]["extra"] = {"x": 1}
    _reject(raw, r"\[chaser\] extra is a table")


def test_solver_options_are_checked_by_the_solver() -> None:
    """An option IPOPT does not know is rejected at load time, naming [solver] options."""
    raw = _docking_raw()
    raw["solver"]["options"] = {"max_iterations": 10}
    _reject(raw, r"\[solver\] options: solver option 'max_iterations'")


def test_unreadable_and_invalid_toml_files(tmp_path: Path) -> None:
    """A missing file and a TOML syntax error are one-line ScenarioErrors with the path."""
    with pytest.raises(ScenarioError, match=r"nope.toml: cannot read the scenario file"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario\nkind = 1\n")
    with pytest.raises(ScenarioError, match=r"bad.toml: not valid TOML"):
        load_scenario(bad)


def test_raw_table_is_a_copy() -> None:
    """Mutating the table after loading does not change the scenario's raw copy."""
    raw = _docking_raw()
    sc = scenario_from_dict(raw, "x.toml")
    keep = copy.deepcopy(sc.raw)
    raw["chaser"]["mass_kg"] = 1.0
    assert sc.raw == keep
