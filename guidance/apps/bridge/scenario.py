"""The Basilisk-bridge example: a chaser in LEO following an SE(3) reference inside Basilisk.

:class:`ApproachSlew` is a short closed-form reference in the inertial frame: the chaser
rides a circular LEO orbit (radius ``a``, mean motion ``n``) at an along-track offset that
shrinks smoothly (quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``) while slewing about a
body axis, attitude and position both given in the orbit's LVLH frame ``C(t) = [r_hat,
h_hat x r_hat, h_hat]`` (equations.md §0):

    b_r(t) = a r_hat(t) + C(t) (d0 + s (d1 - d0)),   R_r(t) = C(t) exp(s theta e^)

The twist, its rate and the feed-forward wrench follow exactly by automatic
differentiation (``guidance.control.AnalyticReference``) and are stored at knots in a
``guidance.reference.Reference`` (so it exports with ``guidance.io.export.write_npz``).

:class:`BridgeScenario` holds everything of one run (chaser, orbit, reference or an exported
NPZ, gains, Basilisk settings); :meth:`BridgeScenario.from_toml` reads the documented keys
of ``scenarios/basilisk_bridge.toml``; :meth:`BridgeScenario.run` flies it and returns the
:class:`BridgeResult` (errors and the stated bound).

**A reference from** ``arpo solve``: ``[reference] solve_dir`` (or ``arpo bridge --solve
DIR``) names the output folder of ``arpo solve`` on a docking scenario
(:mod:`guidance.apps.bridge.solved`): its ``reference.npz`` (target LVLH, placed in
Basilisk's inertial frame with the target orbit of its metadata) is flown with the chaser
of the solved scenario (mass and inertia; ``[chaser]`` and ``[orbit]`` of the bridge file
are not used). ``[chaser] attitude_actuator = "vscmg"`` (``--attitude-actuator vscmg``)
flies the solved scenario's VSCMG units with Basilisk's ``vscmgStateEffector`` and the
toolkit's steering law and servo as the torque allocation, every ``[basilisk]
allocation_step_s`` (:mod:`guidance.apps.bridge.basilisk_vscmg`). Every run is flown a
second time by the toolkit's own loop (:mod:`guidance.apps.bridge.own_loop`) and the two
are compared (:mod:`guidance.apps.bridge.comparison`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from dynamics.errors import ModelParameterError, ScenarioError
from dynamics.gravity import EARTH, GravityModel
from dynamics.hints import Arr, ParseableEnum
from dynamics.orbits import OrbitElements, mean_motion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from dynamics.so3 import exp_so3
from dynamics.validation import as_vector, check_inertia, check_positive
from guidance.apps.bridge.basilisk_tracker import (
    BridgeRun,
    run_tracker_in_basilisk,
    spacecraft_on_reference,
)
from guidance.apps.bridge.basilisk_vscmg import run_vscmg_tracker_in_basilisk
from guidance.apps.bridge.bounds import TrackingBound, stated_bound
from guidance.apps.bridge.comparison import LoopComparison, compare_loops
from guidance.apps.bridge.own_loop import OwnLoopRun, fly_own_loop, rigid_loop_ode, vscmg_loop
from guidance.apps.bridge.solved import SolvedDocking, load_solved_docking
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg
from guidance.control.se3_tracker import SE3Tracker, SE3TrackerGains, TranslationErrorFrame
from guidance.reference.adapter import ReferenceAdapter
from guidance.reference.analytic import AnalyticReference
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit
from guidance.scenario.actuators import MomentumActuators
from guidance.scenario.loader import read_toml
from guidance.validation.basilisk_sim import BasiliskGravity, BasiliskRun, BasiliskSpacecraft
from guidance.validation.conventions import basilisk_to_ours

__all__ = ["ApproachSlew", "AttitudeActuator", "BridgeResult", "BridgeScenario", "leo_orbit"]


def leo_orbit(
    altitude_m: float = 500e3,
    inclination_rad: float = math.radians(51.6),
    raan_rad: float = 0.3,
    arg_latitude_rad: float = 0.5,
) -> OrbitElements:
    """Circular Earth orbit (``e = 0``, ``argp = 0``, ``nu`` = argument of latitude)."""
    return OrbitElements(
        EARTH.radius + check_positive(altitude_m, "altitude_m", "m"),
        0.0,
        inclination_rad,
        raan_rad,
        0.0,
        arg_latitude_rad,
    )


class AttitudeActuator(ParseableEnum, error=ScenarioError,
                       label="[chaser] attitude_actuator"):  # fmt: skip
    """What turns the tracker's body torque into torque on the Basilisk hub."""

    IDEAL = "ideal"
    """``extForceTorque`` applies the commanded torque as it is."""
    VSCMG = "vscmg"
    """Basilisk's ``vscmgStateEffector`` with the solved scenario's units, the toolkit's
    steering law and servo as the torque allocation (needs ``solve_dir`` of a scenario
    with ``[actuators] type = "vscmg"``)."""


def _smoothstep(tau: Any) -> Any:
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclass(frozen=True)
class ApproachSlew:
    """Closed-form approach-and-slew reference on a circular orbit (module docstring).

    Attributes:
        orbit: circular orbit (``e = 0``) of the moving LVLH frame; ``nu`` at ``t = 0``.
        duration_s: span ``[0, duration_s]`` [s].
        start_lvlh_m: offset ``d0`` from the orbit point at ``t = 0`` [m], LVLH.
        end_lvlh_m: offset ``d1`` at the end [m], LVLH.
        slew_axis: body axis of the slew (unit after normalisation).
        slew_rad: slew angle ``theta`` [rad].
        knot_step_s: knot spacing of the stored ``Reference`` [s].
    """

    orbit: OrbitElements = field(default_factory=leo_orbit)
    duration_s: float = 20.0
    start_lvlh_m: tuple[float, float, float] = (0.0, -30.0, 0.0)
    end_lvlh_m: tuple[float, float, float] = (0.0, -20.0, 0.0)
    slew_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    slew_rad: float = math.radians(30.0)
    knot_step_s: float = 0.1

    def __post_init__(self) -> None:
        if self.orbit.e != 0.0:
            raise ModelParameterError(
                f"ApproachSlew: the orbit must be circular (e = 0), got e = {self.orbit.e:g}"
            )
        check_positive(self.duration_s, "duration_s", "s")
        check_positive(self.knot_step_s, "knot_step_s", "s")
        n = self.duration_s / self.knot_step_s
        if abs(n - round(n)) > 1e-9:
            raise ModelParameterError(
                f"ApproachSlew: duration_s = {self.duration_s:g} s must be a whole number of "
                f"knot_step_s = {self.knot_step_s:g} s"
            )
        axis = as_vector(self.slew_axis, 3, "slew_axis")
        if float(np.linalg.norm(axis)) == 0.0:
            raise ModelParameterError("ApproachSlew: slew_axis must be non-zero")

    def pose(self, t: Any) -> tuple[Any, Any]:
        """``(R_r, b_r)`` as CasADi expressions of ``t`` [s] (module docstring)."""
        el = self.orbit
        n = mean_motion(el.a, EARTH.mu)
        cO, sO, ci, si = math.cos(el.raan), math.sin(el.raan), math.cos(el.i), math.sin(el.i)
        P = ca.DM([cO, sO, 0.0])
        Q = ca.DM([-sO * ci, cO * ci, si])
        u = el.nu + n * t
        r_hat = ca.cos(u) * P + ca.sin(u) * Q
        y_hat = -ca.sin(u) * P + ca.cos(u) * Q
        C = ca.horzcat(r_hat, y_hat, ca.cross(P, Q))
        s = _smoothstep(t / self.duration_s)
        d0, d1 = ca.DM(self.start_lvlh_m), ca.DM(self.end_lvlh_m)
        b = el.a * r_hat + C @ (d0 + s * (d1 - d0))
        axis = np.asarray(self.slew_axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        R = C @ exp_so3(ca.DM(axis) * (s * self.slew_rad))
        return R, b

    def reference(
        self,
        model: RigidBody6DOF,
        frame: ReferenceFrame = ReferenceFrame.TARGET_LVLH,
        scenario: str = "basilisk_bridge",
    ) -> Reference:
        """The stored (knot) reference with the feed-forward of ``model``.

        Built at the knots in the inertial frame (exact, by AD) and, for ``TARGET_LVLH``
        (default), converted knot by knot to the orbit's LVLH frame (``target_orbit`` =
        ``orbit``). In LVLH the body velocity is the slow approach (~1 m/s) instead of the
        orbital 7.6 km/s, so the knot interpolation of ``Reference.sample`` is far more
        accurate (the inertial body-frame velocity turns with the slew: its linearly
        interpolated rate is off by ~0.04 m/s^2 at 0.1 s knots, against 2e-5 in LVLH).
        """
        ar = AnalyticReference(self.pose, model)
        k = round(self.duration_s / self.knot_step_s)
        t = np.linspace(0.0, self.duration_s, k + 1)
        rows = [ar.sample_at(float(tk)) for tk in t]

        def col(i: int) -> Arr:
            return np.array([np.asarray(r[i], dtype=float) for r in rows])

        ref = Reference(
            t=t,
            R=col(0),
            b=col(1),
            Om=col(2),
            nu=col(3),
            Om_dot=col(4),
            nu_dot=col(5),
            force=col(6),
            moment=col(7),
            frame=ReferenceFrame.INERTIAL,
            target_orbit=TargetOrbit(self.orbit),
            metadata=ReferenceMetadata(scenario=scenario),
        )
        return ref.to_frame(frame)


@dataclass(frozen=True, eq=False)
class BridgeResult:
    """One bridge run with its stated bound and, when flown, the toolkit's own loop on the
    same reference and the comparison of the two."""

    run: BridgeRun
    bound: TrackingBound
    scenario: BridgeScenario
    own: OwnLoopRun | None = None
    comparison: LoopComparison | None = None

    @property
    def within_bound(self) -> bool:
        """Position, velocity and attitude errors all within the stated bound. With VSCMG
        actuation only the translational bound is stated (the thrust acts as commanded;
        the units realise the torque through the steering law, the servo and the drive
        limits, which the ideal-torque certificate does not cover)."""
        w = self.run.worst()
        translation = (w["position_error"] <= self.bound.position_m
                       and w["velocity_error"] <= self.bound.velocity_mps)  # fmt: skip
        if self.scenario.attitude_actuator is AttitudeActuator.VSCMG:
            return translation
        return translation and w["attitude_state"] <= self.bound.attitude

    def summary(self) -> list[str]:
        """Human-readable lines: what was flown, worst errors against the bound, the
        comparison with the toolkit's own loop."""
        w = self.run.worst()
        b = self.bound
        vscmg = self.scenario.attitude_actuator is AttitudeActuator.VSCMG
        att = ("not stated with VSCMGs" if vscmg else f"bound {b.attitude:.3g}")
        return [
            *self.scenario.describe(),
            f"worst position error {w['position_error']:.4g} m (bound {b.position_m:.4g}), "
            f"velocity error {w['velocity_error']:.4g} m/s (bound {b.velocity_mps:.4g}), "
            f"attitude |(e_R, omega)| {w['attitude_state']:.3g} ({att}), "
            f"attitude angle {w['attitude_error']:.3g} rad",
            *b.describe(),
            *(self.comparison.summary() if self.comparison is not None else []),
            "within the stated bound: " + ("yes" if self.within_bound else "NO"),
        ]


def _vec3(d: dict[str, Any], key: str, default: Any) -> tuple[float, float, float]:
    v = as_vector(d.get(key, default), 3, key)
    return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True, eq=False)
class BridgeScenario:
    """Everything of one Basilisk-bridge run (SI; see ``scenarios/basilisk_bridge.toml``).

    Attributes:
        mass_kg, inertia_kgm2: the chaser (Basilisk hub and the tracker's model).
        approach: the built-in reference (used unless ``reference_npz`` is given).
        reference_npz: an exported reference (``guidance.io.export.write_npz``) to follow.
        gains: the tracker's gains.
        translation_frame: the tracker's translational loop.
        compensate_j2: the tracker's model includes J2 (else point mass only, and the
            plant's J2 is a disturbance).
        plant_gravity: Basilisk's gravity on the chaser.
        step_s: Basilisk task step = control period [s]; sample_s: recorder interval [s].
        duration_s: run length [s] (default: the whole reference).
        position_offset_m: initial position error, reference body frame [m].
        solve_dir: an ``arpo solve`` folder of a docking scenario whose reference (and
            chaser) to fly instead (module docstring; takes precedence over
            ``reference_npz``).
        attitude_actuator: :class:`AttitudeActuator` (strings accepted).
        allocation_step_s: with VSCMGs, the Basilisk task step [s] at which the module
            runs the torque allocation (``step_s`` must be a whole multiple of it).
        units: with VSCMGs, the units to fly (Python only, no TOML key); ``None``: the
            solved scenario's ``[actuators]``.
    """

    mass_kg: float = 150.0
    inertia_kgm2: Any = field(default_factory=lambda: np.diag([12.0, 15.0, 18.0]))
    approach: ApproachSlew = field(default_factory=ApproachSlew)
    reference_npz: Path | None = None
    gains: SE3TrackerGains = field(
        default_factory=lambda: SE3TrackerGains.from_natural_frequencies(0.5, 1.0, 1.0, 1.0)
    )
    translation_frame: TranslationErrorFrame = TranslationErrorFrame.REFERENCE_BODY
    compensate_j2: bool = False
    plant_gravity: BasiliskGravity = BasiliskGravity.J2
    step_s: float = 0.1
    sample_s: float = 0.5
    duration_s: float | None = None
    position_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    solve_dir: Path | None = None
    attitude_actuator: AttitudeActuator = AttitudeActuator.IDEAL
    allocation_step_s: float = 0.01
    units: MomentumActuators | None = None

    def __post_init__(self) -> None:
        check_positive(self.mass_kg, "mass_kg", "kg")
        object.__setattr__(self, "inertia_kgm2", check_inertia(self.inertia_kgm2, "inertia"))
        object.__setattr__(self, "plant_gravity", BasiliskGravity(self.plant_gravity))
        object.__setattr__(
            self, "translation_frame", TranslationErrorFrame.parse(self.translation_frame)
        )
        act = AttitudeActuator.parse(self.attitude_actuator)
        object.__setattr__(self, "attitude_actuator", act)
        check_positive(self.step_s, "step_s", "s")
        check_positive(self.allocation_step_s, "allocation_step_s", "s")
        if act is AttitudeActuator.VSCMG:
            if self.solve_dir is None:
                raise ScenarioError(
                    "[chaser] attitude_actuator = \"vscmg\" flies the units of a solved "
                    "docking scenario: set [reference] solve_dir (or arpo bridge --solve DIR) "
                    "to an arpo solve folder of a scenario with [actuators] type = \"vscmg\""
                )
            for big, small, why in (("step_s", "allocation_step_s", "the tracker runs every "
                                     "so many allocation steps"),
                                    ("sample_s", "step_s", "the own loop records on the "
                                     "tracker's steps")):  # fmt: skip
                ratio = getattr(self, big) / getattr(self, small)
                if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                    raise ScenarioError(
                        f"[basilisk] {big} = {getattr(self, big):g} s must be a whole "
                        f"multiple of {small} = {getattr(self, small):g} s ({why})"
                    )

    # -------------------------------------------------------------- the vehicle flown
    @cached_property
    def solved(self) -> SolvedDocking | None:
        """The ``arpo solve`` folder's reference and scenario (``None`` without one)."""
        return None if self.solve_dir is None else load_solved_docking(self.solve_dir)

    @cached_property
    def vscmg(self) -> BridgeVscmg | None:
        """The VSCMG chaser flown (``attitude_actuator = "vscmg"``), else ``None``.

        Raises:
            ScenarioError: the solved scenario has no VSCMG units.
        """
        if self.attitude_actuator is not AttitudeActuator.VSCMG or self.solved is None:
            return None
        units = self.units if self.units is not None else self.solved.units
        if units is None:
            raise ScenarioError(
                f"{self.solved.folder}: the solved scenario has an ideal torque (no "
                "[actuators] type); attitude_actuator = \"vscmg\" needs one solved with "
                "[actuators] type = \"vscmg\" (e.g. docking_vscmg), or use \"ideal\""
            )
        return BridgeVscmg.from_units(units)

    def chaser_params(self) -> RigidBodyParams:
        """The rigid body the tracker's model takes the chaser for: with VSCMGs the whole
        vehicle at its initial gimbal angles, else the solved scenario's chaser, else
        ``mass_kg`` and ``inertia_kgm2``."""
        if self.vscmg is not None:
            return self.vscmg.whole_vehicle()
        if self.solved is not None:
            return self.solved.chaser
        return RigidBodyParams(self.mass_kg, self.inertia_kgm2, name="chaser")

    def describe(self) -> list[str]:
        """What is flown: the reference's source and the attitude actuation."""
        p = self.chaser_params()
        if self.solved is not None:
            ref = self.solved.reference
            span = ref.t_span[1] - ref.t_span[0]
            ver = "verified" if self.solved.verified else "NOT verified by its CVODES check"
            src = (f"reference of arpo solve folder {self.solved.folder} (scenario "
                   f"{self.solved.scenario.name}, {ver}, {len(ref)} knots over {span:.4g} s, "
                   "target LVLH placed in inertial space with its target orbit)")  # fmt: skip
        elif self.reference_npz is not None:
            src = f"reference {self.reference_npz}"
        else:
            src = "built-in approach-and-slew reference"
        if self.vscmg is not None:
            act = (f"Basilisk vscmgStateEffector with {self.vscmg.n} units, steering law + "
                   f"servo allocation every {self.allocation_step_s:g} s, tracker every "
                   f"{self.step_s:g} s")  # fmt: skip
        else:
            act = f"ideal torque (extForceTorque), tracker every {self.step_s:g} s"
        return [f"flying the {src}", f"chaser {p.mass_kg:g} kg; attitude: {act}"]

    # -------------------------------------------------------------- construction
    def model(self) -> RigidBody6DOF:
        """The tracker's model: point mass (+ J2 when ``compensate_j2``), controlled, with
        :meth:`chaser_params`."""
        return RigidBody6DOF(
            self.chaser_params(),
            gravity=GravityModel.J2 if self.compensate_j2 else GravityModel.POINT_MASS,
            controlled=True,
            disturbance=False,
        )

    def reference(self) -> Reference:
        """The reference: the solve folder's, else the NPZ file, else the built-in
        approach."""
        if self.solved is not None:
            return self.solved.reference
        if self.reference_npz is not None:
            from guidance.io.export import read_npz

            return read_npz(self.reference_npz)
        return self.approach.reference(self.model())

    def build(self) -> tuple[SE3Tracker, ReferenceAdapter, Any, BasiliskRun]:
        """``(tracker, adapter, craft, run)`` ready for ``run_tracker_in_basilisk``."""
        adapter = ReferenceAdapter(self.reference())
        tracker = SE3Tracker(
            self.model(),
            self.gains,
            reference=adapter,
            translation_frame=self.translation_frame,
        )
        p = self.chaser_params()
        craft = spacecraft_on_reference(
            adapter,
            p.mass_kg,
            p.inertia_kgm2,
            position_offset_m=self.position_offset_m,
            gravity=self.plant_gravity,
        )
        t0, t1 = adapter.t_span
        duration = (t1 - t0) if self.duration_s is None else self.duration_s
        step = self.allocation_step_s if self.vscmg is not None else self.step_s
        run = BasiliskRun(duration_s=duration, step_s=step, sample_s=self.sample_s)
        return tracker, adapter, craft, run

    def run(self) -> BridgeResult:
        """Fly the scenario in Basilisk and in the toolkit's own loop; the bound from
        :func:`stated_bound`."""
        tracker, adapter, craft, run = self.build()
        vscmg = self.vscmg
        if vscmg is not None:
            every = round(self.step_s / self.allocation_step_s)
            result = run_vscmg_tracker_in_basilisk(tracker, vscmg, craft, run, every)
        else:
            result = run_tracker_in_basilisk(tracker, craft, run)
        own = self.fly_own(tracker, craft, run, adapter.t_span[0])
        bound = stated_bound(tracker, adapter, self.step_s, self.plant_gravity)
        return BridgeResult(result, bound, self, own, compare_loops(result, own, vscmg))

    def fly_own(self, tracker: SE3Tracker, craft: BasiliskSpacecraft, run: BasiliskRun,
                t0: float) -> OwnLoopRun:  # fmt: skip
        """The toolkit's own loop (:func:`~guidance.apps.bridge.own_loop.fly_own_loop`) from
        Basilisk's initial state, recorded at Basilisk's sample times."""
        x0 = np.asarray(basilisk_to_ours(craft.sigma_BN, craft.omega_BN_B, craft.r_BN_N,
                                         craft.v_BN_N), dtype=float).reshape(13)  # fmt: skip
        vscmg = self.vscmg
        alloc = None
        if vscmg is not None:
            ode, alloc = vscmg_loop(vscmg, self.plant_gravity,
                                    round(self.step_s / self.allocation_step_s))  # fmt: skip
            x0 = np.concatenate([x0, vscmg.internal0])
        else:
            ode = rigid_loop_ode(self.chaser_params(), self.plant_gravity)
        n_steps = round(run.stop_ns / round(self.step_s * 1e9))
        every = round(self.sample_s / self.step_s)
        return fly_own_loop(tracker, ode, x0, t0, self.step_s, n_steps, every, alloc)

    def with_options(self, **changes: Any) -> BridgeScenario:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    # -------------------------------------------------------------- TOML
    @classmethod
    def from_toml(cls, path: str | Path) -> BridgeScenario:
        """Read a scenario file (keys documented in ``scenarios/basilisk_bridge.toml``).

        Degrees and kilometres at this boundary only; unknown tables or keys raise
        ``ScenarioError`` naming them.
        """
        src = Path(path)
        data = read_toml(src)
        allowed = {
            "chaser": {"mass_kg", "inertia_kgm2", "attitude_actuator"},
            "orbit": {"altitude_km", "inclination_deg", "raan_deg", "arg_latitude_deg"},
            "reference": {
                "npz",
                "solve_dir",
                "duration_s",
                "knot_step_s",
                "start_lvlh_m",
                "end_lvlh_m",
                "slew_axis",
                "slew_deg",
            },
            "tracker": {
                "omega_translation_rad_s",
                "zeta_translation",
                "omega_attitude_rad_s",
                "zeta_attitude",
                "translation_frame",
                "compensate_j2",
            },
            "basilisk": {"gravity", "step_s", "sample_s", "duration_s", "allocation_step_s"},
            "initial_error": {"position_m"},
        }
        for table, body in data.items():
            if table not in allowed or not isinstance(body, dict):
                raise ScenarioError(
                    f"{src}: unknown table [{table}]; valid: {', '.join(sorted(allowed))}"
                )
            bad = sorted(set(body) - allowed[table])
            if bad:
                raise ScenarioError(
                    f"{src}: unknown key(s) {bad} in [{table}]; valid: {sorted(allowed[table])}"
                )
        ch, ob = data.get("chaser", {}), data.get("orbit", {})
        rf, tr = data.get("reference", {}), data.get("tracker", {})
        bs, ie = data.get("basilisk", {}), data.get("initial_error", {})
        try:
            orbit = leo_orbit(
                1e3 * float(ob.get("altitude_km", 500.0)),
                math.radians(float(ob.get("inclination_deg", 51.6))),
                math.radians(float(ob.get("raan_deg", math.degrees(0.3)))),
                math.radians(float(ob.get("arg_latitude_deg", math.degrees(0.5)))),
            )
            approach = ApproachSlew(
                orbit=orbit,
                duration_s=float(rf.get("duration_s", 20.0)),
                start_lvlh_m=_vec3(rf, "start_lvlh_m", (0.0, -30.0, 0.0)),
                end_lvlh_m=_vec3(rf, "end_lvlh_m", (0.0, -20.0, 0.0)),
                slew_axis=_vec3(rf, "slew_axis", (0.0, 0.0, 1.0)),
                slew_rad=math.radians(float(rf.get("slew_deg", 30.0))),
                knot_step_s=float(rf.get("knot_step_s", 0.1)),
            )
            npz = rf.get("npz") or None
            solve_dir = rf.get("solve_dir") or None
            gains = SE3TrackerGains.from_natural_frequencies(
                float(tr.get("omega_translation_rad_s", 0.5)),
                float(tr.get("zeta_translation", 1.0)),
                float(tr.get("omega_attitude_rad_s", 1.0)),
                float(tr.get("zeta_attitude", 1.0)),
            )
            scen = cls(
                mass_kg=float(ch.get("mass_kg", 150.0)),
                inertia_kgm2=np.asarray(
                    ch.get("inertia_kgm2", np.diag([12.0, 15.0, 18.0]).tolist()), dtype=float
                ),
                approach=approach,
                reference_npz=None if npz is None else (src.parent / str(npz)),
                gains=gains,
                translation_frame=TranslationErrorFrame.parse(
                    tr.get("translation_frame", "reference_body")
                ),
                compensate_j2=bool(tr.get("compensate_j2", False)),
                plant_gravity=BasiliskGravity(str(bs.get("gravity", "j2"))),
                step_s=float(bs.get("step_s", 0.1)),
                sample_s=float(bs.get("sample_s", 0.5)),
                duration_s=None if "duration_s" not in bs else float(bs["duration_s"]),
                position_offset_m=_vec3(ie, "position_m", (0.0, 0.0, 0.0)),
                solve_dir=None if solve_dir is None else (src.parent / str(solve_dir)),
                attitude_actuator=AttitudeActuator.parse(ch.get("attitude_actuator", "ideal")),
                allocation_step_s=float(bs.get("allocation_step_s", 0.01)),
            )
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{src}: invalid scenario value: {exc}") from exc
        return scen
