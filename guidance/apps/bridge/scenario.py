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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from dynamics.errors import ModelParameterError, ScenarioError
from dynamics.gravity import EARTH, GravityModel
from dynamics.hints import Arr
from dynamics.orbits import OrbitElements, mean_motion
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from dynamics.so3 import exp_so3
from dynamics.validation import as_vector, check_inertia, check_positive
from guidance.apps.bridge.basilisk_tracker import (
    BridgeRun,
    run_tracker_in_basilisk,
    spacecraft_on_reference,
)
from guidance.apps.bridge.bounds import TrackingBound, stated_bound
from guidance.control.se3_tracker import SE3Tracker, SE3TrackerGains, TranslationErrorFrame
from guidance.reference.adapter import ReferenceAdapter
from guidance.reference.analytic import AnalyticReference
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit
from guidance.scenario.loader import read_toml
from guidance.validation.basilisk_sim import BasiliskGravity, BasiliskRun

__all__ = ["ApproachSlew", "BridgeResult", "BridgeScenario", "leo_orbit"]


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
    """One bridge run with its stated bound."""

    run: BridgeRun
    bound: TrackingBound
    scenario: BridgeScenario

    @property
    def within_bound(self) -> bool:
        """Position, velocity and attitude errors all within the stated bound."""
        w = self.run.worst()
        return (
            w["position_error"] <= self.bound.position_m
            and w["velocity_error"] <= self.bound.velocity_mps
            and w["attitude_state"] <= self.bound.attitude
        )

    def summary(self) -> list[str]:
        """Human-readable lines: worst errors against the bound."""
        w = self.run.worst()
        b = self.bound
        return [
            f"worst position error {w['position_error']:.4g} m (bound {b.position_m:.4g}), "
            f"velocity error {w['velocity_error']:.4g} m/s (bound {b.velocity_mps:.4g}), "
            f"attitude |(e_R, omega)| {w['attitude_state']:.3g} (bound {b.attitude:.3g}), "
            f"attitude angle {w['attitude_error']:.3g} rad",
            *b.describe(),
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

    def __post_init__(self) -> None:
        check_positive(self.mass_kg, "mass_kg", "kg")
        object.__setattr__(self, "inertia_kgm2", check_inertia(self.inertia_kgm2, "inertia"))
        object.__setattr__(self, "plant_gravity", BasiliskGravity(self.plant_gravity))
        object.__setattr__(
            self, "translation_frame", TranslationErrorFrame.parse(self.translation_frame)
        )

    # -------------------------------------------------------------- construction
    def model(self) -> RigidBody6DOF:
        """The tracker's model: point mass (+ J2 when ``compensate_j2``), controlled."""
        return RigidBody6DOF(
            RigidBodyParams(self.mass_kg, self.inertia_kgm2, name="chaser"),
            gravity=GravityModel.J2 if self.compensate_j2 else GravityModel.POINT_MASS,
            controlled=True,
            disturbance=False,
        )

    def reference(self) -> Reference:
        """The reference: the NPZ file if given, else the built-in approach."""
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
        craft = spacecraft_on_reference(
            adapter,
            self.mass_kg,
            self.inertia_kgm2,
            position_offset_m=self.position_offset_m,
            gravity=self.plant_gravity,
        )
        t0, t1 = adapter.t_span
        duration = (t1 - t0) if self.duration_s is None else self.duration_s
        run = BasiliskRun(duration_s=duration, step_s=self.step_s, sample_s=self.sample_s)
        return tracker, adapter, craft, run

    def run(self) -> BridgeResult:
        """Fly the scenario in Basilisk; the bound from :func:`stated_bound`."""
        tracker, adapter, craft, run = self.build()
        result = run_tracker_in_basilisk(tracker, craft, run)
        bound = stated_bound(tracker, adapter, self.step_s, self.plant_gravity)
        return BridgeResult(result, bound, self)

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
            "chaser": {"mass_kg", "inertia_kgm2"},
            "orbit": {"altitude_km", "inclination_deg", "raan_deg", "arg_latitude_deg"},
            "reference": {
                "npz",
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
            "basilisk": {"gravity", "step_s", "sample_s", "duration_s"},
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
            )
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{src}: invalid scenario value: {exc}") from exc
        return scen
