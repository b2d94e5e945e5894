"""The sections of a scenario file, per problem family (docking, transfer, slew).

Each ``[table]`` of a scenario TOML file is a :class:`~guidance.scenario.schema.Section`;
the key names carry their user units (``altitude_km``, ``rate_deg_s``, ``half_angle_deg``),
which :func:`~guidance.scenario.schema.read_section` converts to SI once. The same objects
generate ``docs/scenario-schema.md`` (:mod:`guidance.scenario.docs`), so the documentation
cannot drift from the loader.

Frames (equations.md §0): LVLH of the target (x radial outward, y along-track, z orbit
normal); quaternions scalar first ``(w, x, y, z)``, body -> frame; body rates are w.r.t.
inertial space in body axes.
"""

from __future__ import annotations

import math

from dynamics.gravity import EARTH
from guidance.scenario.schema import Key, KeyType, Section

__all__ = [
    "ATTITUDE_ACTUATOR_KEYS",
    "ATTITUDE_ERROR",
    "COMMON_OPTIONAL",
    "FAULT_KINDS",
    "FAULT_SECTIONS",
    "DOCKING_SECTIONS",
    "IGNORED_TABLES",
    "KEEP_OUT_ELLIPSOID",
    "KIND_SECTIONS",
    "NAVIGATION_DOC",
    "NAVIGATION_SECTIONS",
    "LINE_OF_SIGHT",
    "PHASES",
    "PLUME",
    "RATE_LIMITS",
    "REFINEMENT",
    "SCENARIO",
    "SLEW_SECTIONS",
    "TRANSFER_SECTIONS",
]

DEG = math.pi / 180.0
KM = 1000.0

F, I, B, S, C, V, T = (KeyType.FLOAT, KeyType.INT, KeyType.BOOL, KeyType.STR, KeyType.CHOICE,
                       KeyType.VECTOR, KeyType.TABLE)  # fmt: skip

#: Tables a scenario may carry that this loader does not read (``arpo campaign`` reads
#: ``[dispersion]``; ``arpo nmpc``/``arpo track`` read ``[closed_loop]``, see
#: :mod:`guidance.scenario.closed_loop`, and ``[navigation]``, see
#: :mod:`guidance.scenario.navigation`).
IGNORED_TABLES = ("dispersion", "closed_loop", "navigation")

# ------------------------------------------------------------------------------ common
SCENARIO = Section(
    "scenario",
    (
        Key("kind", C, "problem family", choices=("docking", "transfer", "slew")),
        Key("name", S, "scenario name written into every export (default: the file's stem)",
            default=None),
        Key("description", S, "free text copied into the manifest", default=None),
        Key("epoch_utc", S, "UTC time of t = 0, ISO-8601 (`2025-03-01T12:00:00Z`); needed "
            "for the CCSDS OEM/AEM files (without it they are not written)", default=None),
    ),
    "What the scenario is. `kind` selects the problem family and so the other tables.",
)

ORBIT = Section(
    "orbit",
    (
        Key("altitude_km", F, "altitude of the target's orbit above the Earth's equatorial "
            "radius: a = 6378.137 km + altitude_km", "km", KM, minimum=100.0, maximum=1e5),
        Key("semi_major_axis_km", F, "semi-major axis of the target's orbit", "km", KM,
            minimum=6478.137, maximum=1e5),
        Key("eccentricity", F, "eccentricity (> 0 needs `relative_motion = \"nonlinear\"`)",
            default=0.0, minimum=0.0, maximum=1.0, exclusive_maximum=True),
        Key("inclination_deg", F, "inclination (places the LVLH frame in inertial space for "
            "the OEM/AEM)", "deg", DEG, 0.0, minimum=0.0, maximum=180.0),
        Key("raan_deg", F, "right ascension of the ascending node", "deg", DEG, 0.0,
            minimum=-360.0, maximum=360.0),
        Key("arg_perigee_deg", F, "argument of perigee (circular orbit: adds to the true "
            "anomaly, i.e. the argument of latitude)", "deg", DEG, 0.0, minimum=-360.0,
            maximum=360.0),
        Key("true_anomaly_deg", F, "target's true anomaly at t = 0", "deg", DEG, 0.0,
            minimum=-360.0, maximum=360.0),
        Key("mu_m3_s2", F, "gravitational parameter of the Earth", "m^3/s^2", 1.0, EARTH.mu,
            minimum=1e9, maximum=2e20),
    ),
    "The target's Keplerian orbit; its LVLH frame is the frame of the relative motion.",
    one_of=(("altitude_km", "semi_major_axis_km"),),
)

HORIZON = Section(
    "horizon",
    (
        Key("fixed_s", F, "fixed horizon length", "s",
            minimum=0.0, maximum=1e7, exclusive_minimum=True),
        Key("lower_s", F, "free horizon: lower bound", "s",
            minimum=0.0, maximum=1e7, exclusive_minimum=True),
        Key("upper_s", F, "free horizon: upper bound", "s",
            minimum=0.0, maximum=1e7, exclusive_minimum=True),
        Key("guess_s", F, "free horizon: initial guess (default: the problem estimates one)",
            "s", default=None, minimum=0.0, maximum=1e7, exclusive_minimum=True),
    ),
    "Give `fixed_s`, or `lower_s` and `upper_s` for a free horizon (a time objective needs "
    "a free horizon).",
    exclusive=(("fixed_s", "lower_s"), ("fixed_s", "upper_s"), ("fixed_s", "guess_s")),
)

DISCRETISATION = Section(
    "discretisation",
    (
        Key("N", I, "number of control intervals (controls constant on each)", default=40,
            minimum=1, maximum=10000),
        Key("method", C, "transcription", default="multiple_shooting",
            choices=("multiple_shooting", "collocation")),
        Key("n_substeps", I, "RK steps per interval (multiple shooting)", default=4,
            minimum=1, maximum=1000),
        Key("rk_method", C, "explicit RK method (multiple shooting)", default="rk4",
            choices=("euler", "midpoint", "heun", "rk3", "rk4", "rk38")),
        Key("degree", I, "collocation polynomial degree", default=3, minimum=1, maximum=5),
        Key("scheme", C, "collocation points", default="radau", choices=("radau", "legendre")),
        Key("build", C, "how the NLP is built: `auto` (compiled stage library when cached, "
            "else interpreted stages while it compiles in the background), `stages`, "
            "`compiled` (compile now), `flat` (one SX graph)", default="auto",
            choices=("auto", "stages", "compiled", "flat")),
        Key("integrator", C, "interval map of multiple shooting: `rk` (the explicit "
            "`rk_method`) or `rkmk` (Runge-Kutta-Munthe-Kaas with that tableau: the "
            "attitude quaternions stay unit to round-off; slews and docking: the chaser's "
            "and the target's)", default="rk",
            choices=("rk", "rkmk")),
    ),
    "How the continuous problem becomes an NLP.",
    required=False,
)

SOLVER = Section(
    "solver",
    (
        Key("name", C, "NLP solver", default="ipopt", choices=("ipopt", "fatrop", "sqp")),
        Key("qpsol", C, "QP solver of `sqp`", default=None,
            choices=("hpipm", "qpoases", "osqp", "qrqp")),
        Key("options", T, "the solver's own options as a table (IPOPT: `max_iter`, `tol`, "
            "...); unknown names are rejected. IPOPT starts from tol 1e-8, max_iter 1000, "
            "mu_strategy adaptive", default=None),
    ),
    "The NLP solver (`ocp.solvers.SolverConfig`).",
    required=False,
)

OUTPUT = Section(
    "output",
    (
        Key("plots", B, "write the PNG plots", default=True),
        Key("knots_per_interval", I, "reference knots per NLP interval (the exported "
            "reference samples the solution this finely)", default=4, minimum=1, maximum=50),
        Key("ccsds", B, "write the CCSDS OEM/AEM files (needs `[scenario] epoch_utc`)",
            default=True),
    ),
    "What `arpo solve` writes besides `reference.npz`, `reference.csv` and `manifest.json`.",
    required=False,
)

# ------------------------------------------------------------------------------ docking
DOCKING_CHASER = Section(
    "chaser",
    (
        Key("name", S, "chaser name (OBJECT_NAME of the CCSDS files)", default="chaser"),
        Key("mass_kg", F, "mass", "kg", minimum=0.1, maximum=1e6),
        Key("inertia_kgm2", V, "inertia about the centre of mass, body axes: 3 principal "
            "moments or a 3x3 matrix", "kg m^2", sizes=(3, 9), minimum=-1e9, maximum=1e9),
        Key("position_lvlh_m", V, "initial centre of mass relative to the target's, LVLH",
            "m", sizes=(3,), minimum=-1e6, maximum=1e6),
        Key("velocity_lvlh_m_s", V, "initial velocity as seen in the rotating LVLH frame",
            "m/s", default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-1000.0, maximum=1000.0),
        Key("q_lvlh_wxyz", V, "initial attitude, body -> LVLH, unit quaternion scalar first",
            default=[1.0, 0.0, 0.0, 0.0], sizes=(4,), minimum=-1.5, maximum=1.5),
        Key("rate_deg_s", V, "initial angular velocity w.r.t. inertial space (or LVLH: "
            "`rates_frame`), body axes", "deg/s", DEG, [0.0, 0.0, 0.0], sizes=(3,),
            minimum=-180.0, maximum=180.0),
        Key("rates_frame", C, "what `rate_deg_s` is relative to: inertial space or the "
            "rotating LVLH frame (`w_inertial = w_lvlh + R^T [0, 0, n]`)",
            default="inertial", choices=("inertial", "lvlh")),
    ),
    "The controlled chaser and its state at t = 0.",
)

DOCKING_TARGET = Section(
    "target",
    (
        Key("name", S, "target name", default="target"),
        Key("mass_kg", F, "mass; optional for `arpo solve` (the target's motion is "
            "prescribed: only its inertia enters the OCP), required by the closed loop "
            "(`arpo nmpc`, `track`, `campaign`)", "kg", default=None, minimum=0.1,
            maximum=1e6),
        Key("inertia_kgm2", V, "inertia about the centre of mass, body axes: 3 principal "
            "moments or a 3x3 matrix", "kg m^2", sizes=(3, 9), minimum=-1e9, maximum=1e9),
        Key("q_lvlh_wxyz", V, "attitude at t = 0, body -> LVLH, unit quaternion scalar first",
            default=[1.0, 0.0, 0.0, 0.0], sizes=(4,), minimum=-1.5, maximum=1.5),
        Key("rate_deg_s", V, "tumble: angular velocity w.r.t. inertial space, body axes",
            "deg/s", DEG, sizes=(3,), minimum=-180.0, maximum=180.0),
        Key("tumble_rate_deg_s", F, "tumble given as a magnitude (with `tumble_axis`)",
            "deg/s", DEG, minimum=0.0, maximum=180.0),
        Key("tumble_axis", V, "body-axis direction of the tumble (normalised)",
            default=[0.0, 0.0, 1.0], sizes=(3,), minimum=-1000.0, maximum=1000.0),
        Key("rates_frame", C, "what the tumble (`rate_deg_s` or `tumble_rate_deg_s`) is "
            "relative to: inertial space or the rotating LVLH frame", default="inertial",
            choices=("inertial", "lvlh")),
    ),
    "The uncontrolled, tumbling target (torque-free; optionally gravity gradient).",
    exclusive=(("rate_deg_s", "tumble_axis"),),
    one_of=(("rate_deg_s", "tumble_rate_deg_s"),),
)


def _port(owner: str) -> Section:
    return Section(
        f"ports.{owner}",
        (
            Key("position_m", V, f"port centre relative to the {owner}'s centre of mass, "
                "body axes", "m", sizes=(3,), minimum=-100.0, maximum=100.0),
            Key("axis", V, "outward port axis, body axes (normalised; not zero)", sizes=(3,),
                minimum=-1000.0, maximum=1000.0),
            Key("roll_reference", V, "roll reference on the port face, body axes "
                "(normalised; perpendicular to `axis`); required by the terminal sets "
                "`port_roll` and `synchronised` ([terminal] set), unused otherwise",
                default=None, sizes=(3,), minimum=-1000.0, maximum=1000.0),
        ),
        f"The {owner}'s docking port. Docked: ports coincide, axes anti-parallel, roll "
        "references aligned, equal inertial rates.",
    )


PORT_CHASER = _port("chaser")
PORT_TARGET = _port("target")

RPM = 2.0 * math.pi / 60.0
#: Allowed lengths of per-unit vectors (1: every unit) and of stacked axes (3 per unit).
_PER_UNIT_SIZES = (1, 2, 3, 4, 5, 6)
_AXES_SIZES = (3, 6, 9, 12, 15, 18)

#: Keys of the attitude actuation (``[actuators] type`` and the momentum-exchange units),
#: read by :mod:`guidance.scenario.actuators`. Inertias of the units about their own centres
#: of mass; axes in the spacecraft body frame.
ATTITUDE_ACTUATOR_KEYS: tuple[Key, ...] = (
    Key("type", C, "attitude actuation: `ideal_torque` (a body torque bounded by "
        "`torque_max_Nm`), `reaction_wheels` (gimbals locked), `cmg` (constant-speed "
        "single-gimbal CMGs), `vscmg` (variable-speed CMGs: gimbal and wheel motors)",
        default="ideal_torque", choices=("ideal_torque", "reaction_wheels", "cmg", "vscmg")),
    Key("geometry", C, "array of the units (Wie, Space Vehicle Dynamics and Control, "
        "sec. 7.7): `pyramid` (4 units, gimbal axes normal to the faces of a square pyramid), "
        "`rooftop` (2 pairs of parallel gimbals), `orthogonal` (3 wheels on the body axes), "
        "`custom` (`gimbal_axes`, `spin_axes`)", default="pyramid",
        choices=("pyramid", "rooftop", "orthogonal", "custom")),
    Key("skew_angle_deg", F, "`pyramid`: face inclination beta (54.74 = acos(1/sqrt 3), a "
        "nearly spherical momentum envelope)", "deg", DEG, math.degrees(math.acos(3**-0.5)),
        minimum=0.0, maximum=90.0, exclusive_minimum=True, exclusive_maximum=True),
    Key("roof_angle_deg", F, "`rooftop`: inclination of the gimbal axes from body z", "deg",
        DEG, 45.0, minimum=0.0, maximum=90.0, exclusive_minimum=True, exclusive_maximum=True),
    Key("gimbal_axes", V, "`custom`: gimbal axis of each unit, body axes, 3 numbers per unit "
        "(normalised)", default=None, sizes=_AXES_SIZES, minimum=-1000.0, maximum=1000.0),
    Key("spin_axes", V, "`custom`: wheel spin axis of each unit at gimbal angle 0, body "
        "axes, 3 numbers per unit (normalised; perpendicular to its gimbal axis)",
        default=None, sizes=_AXES_SIZES, minimum=-1000.0, maximum=1000.0),
    Key("mount_radius_m", F, "distance of the gimbal centres of mass from the hub centre of "
        "mass (array constructors' placement)", "m", default=0.0, minimum=0.0, maximum=10.0),
    Key("gimbal_inertia_kgm2", V, "gimbal structure (without wheel) inertia about its centre "
        "of mass, principal moments in the gimbal frame (g, beta, g x beta)", "kg m^2",
        default=[0.010, 0.008, 0.008], sizes=(3,), minimum=0.0, maximum=1000.0),
    Key("wheel_spin_inertia_kgm2", F, "wheel inertia about its spin axis I_s", "kg m^2",
        default=0.020, minimum=0.0, maximum=1000.0, exclusive_minimum=True),
    Key("wheel_transverse_inertia_kgm2", F, "wheel inertia about a transverse axis I_t "
        "(I_s <= 2 I_t)", "kg m^2", default=0.011, minimum=0.0, maximum=1000.0,
        exclusive_minimum=True),
    Key("gimbal_mass_kg", F, "gimbal mass", "kg", default=1.0, minimum=0.0, maximum=1000.0),
    Key("wheel_mass_kg", F, "wheel mass", "kg", default=2.0, minimum=0.0, maximum=1000.0),
    Key("rotor_offset_m", F, "wheel centre of mass offset along the spin axis from the "
        "gimbal centre of mass (0: the classical CMG); the slew NLP omits it, the CVODES "
        "verification includes it", "m", default=0.0, minimum=-1.0, maximum=1.0),
    Key("gimbal_viscous_Nms_rad", F, "gimbal bearing viscous friction c_g (thesis eq. 69)",
        "N m s/rad", default=0.0, minimum=0.0, maximum=100.0),
    Key("gimbal_coulomb_Nm", F, "gimbal bearing Coulomb friction f_g (tanh-smoothed)", "N m",
        default=0.0, minimum=0.0, maximum=100.0),
    Key("wheel_viscous_Nms_rad", F, "wheel bearing viscous friction c_r", "N m s/rad",
        default=0.0, minimum=0.0, maximum=100.0),
    Key("wheel_coulomb_Nm", F, "wheel bearing Coulomb friction f_r (tanh-smoothed)", "N m",
        default=0.0, minimum=0.0, maximum=100.0),
    Key("friction_smoothing_rad_s", F, "rate scale of the tanh smoothing of Coulomb friction",
        "rad/s", default=0.01, minimum=0.0, maximum=10.0, exclusive_minimum=True),
    Key("wheel_speed_min_rpm", F, "lowest wheel speed (default: -wheel_speed_max_rpm)",
        "rpm", RPM, None, minimum=-1e5, maximum=1e5),
    Key("wheel_speed_max_rpm", F, "highest wheel speed", "rpm", RPM, 6000.0, minimum=0.0,
        maximum=1e5, exclusive_minimum=True),
    Key("wheel_torque_max_Nm", F, "wheel motor torque limit", "N m", default=0.05,
        minimum=0.0, maximum=100.0, exclusive_minimum=True),
    Key("wheel_accel_max_rpm_s", F, "wheel speed servo limit |Omega'|", "rpm/s", RPM,
        955.0, minimum=0.0, maximum=1e6, exclusive_minimum=True),
    Key("gimbal_rate_max_deg_s", F, "gimbal rate limit", "deg/s", DEG, 57.3, minimum=0.0,
        maximum=3600.0, exclusive_minimum=True),
    Key("gimbal_torque_max_Nm", F, "gimbal motor torque limit", "N m", default=1.0,
        minimum=0.0, maximum=1000.0, exclusive_minimum=True),
    Key("gimbal_accel_max_deg_s2", F, "gimbal rate servo limit |alpha''|", "deg/s^2", DEG,
        573.0, minimum=0.0, maximum=1e6, exclusive_minimum=True),
    Key("gimbal_angles_deg", V, "initial gimbal angles: one number (every unit) or one per "
        "unit", "deg", DEG, [0.0], sizes=_PER_UNIT_SIZES, minimum=-360.0, maximum=360.0),
    Key("wheel_speeds_rpm", V, "initial wheel speeds: one number or one per unit (needed by "
        "every type but `ideal_torque`)", "rpm", RPM, None, sizes=_PER_UNIT_SIZES,
        minimum=-1e5, maximum=1e5),
    Key("singularity_floor", F, "lower bound on the singularity measure m = det(C C^T) of "
        "the gimbal-torque directions C = [g_i x beta_i] (unit columns; det(C_h C_h^T)/h^6 "
        "for C_h = h C, the gimbal-torque Jacobian of equal wheel momenta h): 0 at a "
        "singular gimbal configuration; 32/27 for the 54.74 deg pyramid at zero gimbal "
        "angles, 0 for the rooftop there",
        default=0.1, minimum=0.0, maximum=10.0),
    Key("singularity_weight", F, "slew cost weight w of w int 1 / (m + 0.01) dt (0: none)",
        default=0.0, minimum=0.0, maximum=1e6),
    Key("limit_backoff_fraction", F, "slew NLP: tightening b of the motor-torque limits "
        "((1 - b) limit) and of the singularity floor ((1 + b) floor), so the re-simulated "
        "motion keeps the true limits between the nodes", default=0.1, minimum=0.0,
        maximum=0.5, exclusive_maximum=True),
)

#: Keys of ATTITUDE_ACTUATOR_KEYS a docking scenario takes (the slew's cost weight is left
#: out; the servo limits and the back-off are the VSCMG docking NLP's too).
DOCKING_UNIT_KEYS = frozenset(k.name for k in ATTITUDE_ACTUATOR_KEYS) - {
    "singularity_weight",
}

DOCKING_ACTUATORS = Section(
    "actuators",
    (
        Key("thrust_max_N", V, "body-fixed thrust limit: one number (all axes) or 3 per axis",
            "N", sizes=(1, 3), minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("torque_max_Nm", V, "body torque limit: one number or 3 per axis", "N m",
            sizes=(1, 3), minimum=0.0, maximum=10000.0, exclusive_minimum=True),
        Key("thrust_limit", C, "shape of the thrust limit", default="per_axis",
            choices=("per_axis", "norm")),
        Key("torque_limit", C, "shape of the torque limit", default="per_axis",
            choices=("per_axis", "norm")),
        *(k for k in ATTITUDE_ACTUATOR_KEYS if k.name in DOCKING_UNIT_KEYS),
        Key("gimbal_angle_sigma_deg", F, "closed loop (`type = \"vscmg\"`): gimbal-angle "
            "sensor noise, 1 sigma, seen by the on-board steering", "deg", DEG, 0.0,
            minimum=0.0, maximum=10.0),
        Key("stored_momentum_max_Nms", F, "`type = \"vscmg\"`: bound of the units' stored "
            "momentum |h| = |sum_i (I_s Omega_i beta_i + G_g alpha'_i g_i)| (body axes, "
            "relative to the hub) in the docking OCP, and the capacity the closed loop's "
            "momentum management desaturates against (default: the wheels' summed capacity "
            "sum_i I_s max|Omega|)", "N m s", default=None, minimum=0.0, maximum=1e5,
            exclusive_minimum=True),
        Key("torque_backoff_fraction", F, "`type = \"vscmg\"`, `arpo solve`: tightening b_L "
            "of the units' equivalent body-torque bound in the VSCMG docking NLP "
            "((1 - b_L) torque_max_Nm at each interval's start, midpoint and end), so the "
            "re-simulated torque keeps torque_max_Nm between them", default=0.03,
            minimum=0.0, maximum=0.5, exclusive_maximum=True),
        Key("desaturation", B, "closed loop (`type = \"vscmg\"`): momentum management: "
            "thruster couples tau_d = -k h (per-axis limited) fire while the stored momentum "
            "|h| is above desaturation_start_fraction of the capacity until it falls to "
            "desaturation_stop_fraction, and the units take L - tau_d so the vehicle still "
            "gets the commanded torque L", default=False),
        Key("desaturation_start_fraction", F, "firing starts at |h| >= this x the capacity "
            "(stored_momentum_max_Nms)", default=0.8, minimum=0.0, maximum=1.0,
            exclusive_minimum=True),
        Key("desaturation_stop_fraction", F, "firing stops at |h| <= this x the capacity "
            "(below desaturation_start_fraction: hysteresis)", default=0.3, minimum=0.0,
            maximum=1.0, exclusive_minimum=True, exclusive_maximum=True),
        Key("desaturation_gain_1_s", F, "gain k of the thruster torque tau_d = -k h", "1/s",
            default=0.05, minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("desaturation_torque_max_Nm", F, "per-axis limit of the thruster torque tau_d",
            "N m", default=0.1, minimum=0.0, maximum=1e4, exclusive_minimum=True),
        Key("plan_limit_fraction", F, "`type = \"vscmg\"`, `arpo solve`: the share of the "
            "units' authority the VSCMG docking plan may use: its equivalent body-torque "
            "bound torque_max_Nm, the gimbal-rate limit and the gimbal and wheel motor-torque "
            "limits are multiplied by it in the OCP (the wheel-speed, stored-momentum and "
            "singularity bounds are kept: they bound states, not authority); the rest is left "
            "to the tracking feedback, which the steering law realises (`arpo bridge --solve`)",
            default=0.3, minimum=0.0, maximum=1.0, exclusive_minimum=True),
    ),
    "Chaser actuator limits (body axes). A `norm` limit takes one number. With `type = "
    "\"vscmg\"` `arpo solve` solves the VSCMG docking OCP (the units' states and servo "
    "accelerations, their limits, the equivalent body torque within `torque_max_Nm`), "
    "`arpo track` tracks that OCP's reference (`[closed_loop.track] reference_ocp`) and the "
    "closed loops (`arpo track`, `arpo nmpc`) realise the controller's body torque with the "
    "units (steering law and gimbal servo on the full VSCMG dynamics); `[chaser]` mass and "
    "inertia are then the whole vehicle's, units included.",
)

KEEP_OUT = Section(
    "keep_out",
    (
        Key("radius_m", F, "keep-out sphere radius about the target's centre of mass (for "
            "the chaser's); must be smaller than the initial separation", "m",
            minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("semi_axes_m", V, "keep-out ellipsoid semi-axes", "m", sizes=(3,),
            minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("frame", C, "frame of the ellipsoid's axes", default="target_body",
            choices=("target_body", "lvlh")),
        Key("margin_fraction", F, "NLP inflation of the semi-axes so the motion between the "
            "nodes keeps out of the true region", default=0.03, minimum=0.0, maximum=0.5),
    ),
    "Keep-out region, enforced before the final (cone) phase; without `[approach_cone]` on "
    "every node but the docking point. Appendages (solar arrays, antennas) are further "
    "ellipsoids `[[keep_out.ellipsoids]]` enforced on the same nodes; with them the table "
    "may omit `radius_m` / `semi_axes_m` (then only the appendages are kept out of).",
    required=False,
    one_of=(("radius_m", "semi_axes_m"),),
)

KEEP_OUT_ELLIPSOID = Section(
    "keep_out.ellipsoids",
    (
        Key("name", S, "identifier of the zone: its constraint group is `keep_out_<name>` "
            "and its margin `keep_out_margin_<name>` (letters, digits, `_`)"),
        Key("semi_axes_m", V, "semi-axes of the ellipsoid (one number: a sphere)", "m",
            sizes=(1, 3), minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("centre_m", V, "centre of the ellipsoid from the target's centre of mass, in "
            "`frame` axes", "m", default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-1e5,
            maximum=1e5),
        Key("frame", C, "frame of the centre and the axes (`target_body`: fixed on the "
            "tumbling target, as an appendage is)", default="target_body",
            choices=("target_body", "lvlh")),
        Key("margin_fraction", F, "NLP inflation of the semi-axes so the motion between the "
            "nodes keeps out of the true ellipsoid", default=0.03, minimum=0.0, maximum=0.5),
    ),
    "Array of tables `[[keep_out.ellipsoids]]`: appendage keep-out ellipsoids (docking, "
    "`arpo solve`), each enforced on the nodes where `[keep_out]` is (or on the phases "
    "with `keep_out = true`); the CVODES verification reports each one's margin between "
    "the nodes (`keep_out_margin_<name>`; `keep_out_margin` is the smallest of all).",
    required=False,
)

ATTITUDE_ERROR = Section(
    "attitude_error",
    (
        Key("max_deg", F, "largest angle between the chaser port's outward axis and the "
            "docked direction, opposite the target port's axis (`-a_t`, the axis error the "
            "terminal set `port_axis` drives to zero), at the nodes of the final phase (those "
            "of the approach cone) or of the phases with `attitude_error = true`", "deg", DEG,
            minimum=0.0, maximum=180.0, exclusive_minimum=True, exclusive_maximum=True),
        Key("margin_deg", F, "NLP tightening of the limit (the motion between the nodes "
            "stays within `max_deg`); smaller than `max_deg`", "deg", DEG, 1.0, minimum=0.0,
            maximum=45.0),
    ),
    "Attitude-error limit of the docking OCP (`arpo solve`): `-a_c . a_t >= cos(max_deg)` "
    "as a path constraint, checked between the nodes by the CVODES verification "
    "(`attitude_error_margin`).",
    required=False,
)

PHASES = Section(
    "phases",
    (
        Key("name", S, "identifier of the phase (letters, digits, `_`)"),
        Key("N", I, "control intervals of the phase (`[discretisation] N` becomes their "
            "sum)", minimum=1, maximum=10000),
        Key("duration_s", V, "duration: `[lower, upper]` (free within the bounds) or one "
            "number (fixed); the bounds' sums must lie within `[horizon]`", "s",
            sizes=(1, 2), minimum=0.0, maximum=1e7, exclusive_minimum=True),
        Key("keep_out", B, "the keep-out zones (`[keep_out]` and its ellipsoids) hold on the "
            "phase's nodes", default=False),
        Key("cone", B, "the approach cone holds (`[approach_cone]`)", default=False),
        Key("line_of_sight", B, "the line of sight holds (`[line_of_sight]`)", default=False),
        Key("plume", B, "the plume constraint holds (`[plume]`)", default=False),
        Key("rate_limits", B, "the angular-speed limits hold (`[rate_limits]`)",
            default=False),
        Key("attitude_error", B, "the attitude-error limit holds (`[attitude_error]`)",
            default=False),
        Key("hold_station_m", V, "a hold: the chaser port kept at this point of the target's "
            "port frame (target body axes, from the target port; e.g. `[0, 10, 0]` 10 m out "
            "on a +y port axis) during the whole phase", "m", default=None, sizes=(3,),
            minimum=-1e5, maximum=1e5),
        Key("hold_position_tolerance_m", F, "hold: largest distance of the chaser port from "
            "the station at the nodes", "m", default=0.05, minimum=0.0, maximum=100.0,
            exclusive_minimum=True),
        Key("hold_velocity_tolerance_m_s", F, "hold: largest speed of the chaser port "
            "relative to the rotating target port frame at the nodes", "m/s", default=0.005,
            minimum=0.0, maximum=10.0, exclusive_minimum=True),
    ),
    "Array of tables `[[phases]]` (docking, `arpo solve`): the docking flown as this "
    "ordered sequence of phases of free (or fixed) durations, each applying the "
    "constraints it names (any subset; junction nodes take both neighbours' sets, the "
    "keep-out skips the initial node and the cone, line of sight and attitude error the "
    "docking node), the first from the initial state, the last to the terminal set "
    "(`ocp.problems.docking.sequence`). Replaces the node-fraction split of "
    "`[approach_cone] final_phase_fraction`; time or energy objectives, ideal torque; "
    "`[refinement]` refines each phase on its own mesh (`roll_starts` = 1).",
    required=False,
)

APPROACH_CONE = Section(
    "approach_cone",
    (
        Key("half_angle_deg", F, "cone half-angle about the target port's (rotating) axis, "
            "apex at the target port", "deg", DEG, minimum=0.0, maximum=90.0,
            exclusive_minimum=True, exclusive_maximum=True),
        Key("margin_deg", F, "NLP tightening of the half-angle", "deg", DEG, 1.0,
            minimum=0.0, maximum=45.0),
        Key("smoothing_m", F, "smoothing length of the cone constraint at its apex", "m",
            default=1e-3, minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("final_phase_fraction", F, "fraction of the nodes in the final phase (cone "
            "enforced; the keep-out holds before)", default=0.3, minimum=0.0, maximum=1.0,
            exclusive_minimum=True, exclusive_maximum=True),
        Key("switch", C, "`fixed`: the final phase starts at `final_phase_fraction` of the "
            "horizon; `free` (`arpo solve`): the approach and the final approach are two "
            "phases of free durations, the switching time optimised "
            "(`ocp.problems.docking.phased`; time or energy objectives, ideal torque; "
            "`[refinement]` refines the two phases as phases, each on its own mesh)",
            default="fixed", choices=("fixed", "free")),
    ),
    "Approach corridor for the final phase.",
    required=False,
)

RATE_LIMITS = Section(
    "rate_limits",
    (
        Key("body_rate_max_deg_s", F, "largest angular speed of the chaser w.r.t. inertial "
            "space, |Om_c|, at every node (docked `synchronised`: at least the target's "
            "tumble)", "deg/s", DEG, default=None, minimum=0.0, maximum=180.0,
            exclusive_minimum=True),
        Key("relative_rate_max_deg_s", F, "largest angular speed of the chaser relative to "
            "the target, |R_c Om_c - R_t Om_t|, at every node", "deg/s", DEG, default=None,
            minimum=0.0, maximum=180.0, exclusive_minimum=True),
    ),
    "Angular-speed limits of the docking OCP (`arpo solve`): path constraints at every node, "
    "checked between the nodes by the CVODES verification (`body_rate_margin`, "
    "`relative_rate_margin`). An initial state over a limit is refused before any build.",
    required=False,
)

LINE_OF_SIGHT = Section(
    "line_of_sight",
    (
        Key("half_angle_deg", F, "the target port stays within this angle of the chaser "
            "port's outward axis (a sensor boresighted along it) at the nodes of the final "
            "phase (those of the approach cone, `[approach_cone] final_phase_fraction`)",
            "deg", DEG, minimum=0.0, maximum=90.0, exclusive_minimum=True,
            exclusive_maximum=True),
    ),
    "Line of sight of the docking OCP (`arpo solve`): a path constraint in the final phase, "
    "checked between the nodes by the CVODES verification (`line_of_sight_margin`).",
    required=False,
)

PLUME = Section(
    "plume",
    (
        Key("half_angle_deg", F, "within `range_m` of the target, the thrust exhaust (opposite "
            "the body-fixed thrust) points at least this angle away from the direction to "
            "the target", "deg", DEG, minimum=0.0, maximum=90.0, exclusive_minimum=True,
            exclusive_maximum=True),
        Key("range_m", F, "distance of the chaser's centre of mass from the target's within "
            "which the plume constraint applies (a smooth gate, 5 % wide)", "m",
            minimum=0.0, maximum=1e5, exclusive_minimum=True),
    ),
    "Plume impingement of the docking OCP (`arpo solve`): a path constraint at every node, "
    "checked between the nodes by the CVODES verification (`plume_margin`).",
    required=False,
)

DOCKING_OBJECTIVE = Section(
    "objective",
    (
        Key("type", C, "what to minimise (each term in seconds: time T, L1 thrust impulse / "
            "F_max, normalised control energy)",
            choices=("minimum_time", "minimum_fuel", "minimum_energy", "weighted")),
        Key("regularisation", F, "energy weight added to minimum_time (default 0) or "
            "minimum_fuel (default 0.01)", default=None, minimum=0.0, maximum=1e6),
        Key("fuel_norm", C, "norm of the fuel term: `per_axis` (sum of the absolute thrust "
            "components over their limits: body-fixed thruster pairs) or `euclidean` (thrust "
            "magnitude over the largest limit: one steerable thruster); the former `l1` / "
            "`l2` are refused", default="per_axis", choices=("per_axis", "euclidean")),
        Key("time_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
        Key("fuel_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
        Key("energy_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
    ),
    "The objective (`ocp.problems.DockingObjective`).",
)

DOCKING_MODEL = Section(
    "model",
    (
        Key("relative_motion", C, "translation model (`cw` needs a circular orbit)",
            default="nonlinear", choices=("nonlinear", "cw")),
        Key("target_gravity_gradient", B, "gravity-gradient moment on the target's tumble",
            default=False),
        Key("chaser_gravity_gradient", B, "gravity-gradient moment on the chaser",
            default=False),
        Key("attitude_frame_rotation", B, "`true`: body rates are inertial and the attitude "
            "kinematics subtract the LVLH rotation (exact); `false`: both attitudes move as "
            "if LVLH were inertial (the model of Michael, Chudej, Gerdts & Pannek 2013; "
            "`arpo solve` only, the closed-loop commands refuse it)", default=True),
    ),
    "Model options.",
    required=False,
)

DOCKING_TERMINAL = Section(
    "terminal",
    (
        Key("set", C, "what docked means at t = T: `port` (port positions coincide and move "
            "together), `port_axis` (and the port axes anti-parallel), `port_roll` (and the "
            "roll references aligned), `synchronised` (and equal inertial rates)",
            default="synchronised", choices=("port", "port_axis", "port_roll",
                                             "synchronised")),
        Key("shape", C, "capture envelope: `ball` (the error's norm) or `box` (each "
            "component, target body axes)", default="ball", choices=("ball", "box")),
        Key("position_tolerance_m", F, "port position error allowed at T (0: equality)",
            "m", default=0.0, minimum=0.0, maximum=100.0),
        Key("velocity_tolerance_m_s", F, "port relative velocity allowed at T (0: equality)",
            "m/s", default=0.0, minimum=0.0, maximum=10.0),
        Key("angle_tolerance_deg", F, "axis misalignment (`port_axis`) or relative-attitude "
            "error angle (`port_roll`, `synchronised`) allowed at T (0: equality)", "deg",
            DEG, 0.0, minimum=0.0, maximum=180.0, exclusive_maximum=True),
        Key("rate_tolerance_deg_s", F, "inertial rate difference allowed at T "
            "(`synchronised`; 0: equality)", "deg/s", DEG, 0.0, minimum=0.0, maximum=180.0),
    ),
    "The terminal set and its capture envelope (`ocp.problems.TerminalConditions`) of the "
    "OCP (`arpo solve`): tolerances turn the equalities into inequalities. The closed loop "
    "(`arpo nmpc`, `track`) docks synchronised whatever this table says.",
    required=False,
)

DOCKING_VERIFICATION = Section(
    "verification",
    (
        Key("per_interval", I, "CVODES output points per NLP interval", default=20,
            minimum=1, maximum=1000),
        Key("capture_radius_m", F, "the cone margin is measured where the port-to-port "
            "distance exceeds this (the cone's apex is the docking point)", "m", default=0.01,
            minimum=0.0, maximum=10.0),
        Key("position_tolerance_m", F, "terminal port position error allowed", "m",
            default=0.01, minimum=0.0, maximum=1000.0, exclusive_minimum=True),
        Key("velocity_tolerance_m_s", F, "terminal port velocity error allowed", "m/s",
            default=1e-3, minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("angle_tolerance_deg", F, "terminal axis and roll errors allowed", "deg", DEG,
            0.1, minimum=0.0, maximum=180.0, exclusive_minimum=True),
    ),
    "Pass criteria of the CVODES re-simulation between the nodes. Path constraints "
    "(keep-out, cone, limits) must hold with margin >= -1e-6 (relative to the limit for "
    "actuators).",
    required=False,
)

# ------------------------------------------------------------------------------ transfer
TRANSFER_CHASER = Section(
    "chaser",
    (
        Key("name", S, "chaser name (OBJECT_NAME of the OEM)", default="chaser"),
        Key("mass_kg", F, "mass (thrust limit -> acceleration; feed-forward force)", "kg",
            minimum=0.1, maximum=1e6),
        Key("position_lvlh_m", V, "initial position relative to the target, LVLH", "m",
            sizes=(3,), minimum=-1e6, maximum=1e6),
        Key("velocity_lvlh_m_s", V, "initial velocity seen in LVLH", "m/s",
            default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-1000.0, maximum=1000.0),
    ),
    "The chaser (a point mass) and its state at t = 0.",
)

TRANSFER_TARGET = Section(
    "target",
    (Key("name", S, "target name", default="target"),),
    "The target whose LVLH frame the transfer is written in.",
    required=False,
)

TRANSFER_FINAL = Section(
    "final",
    (
        Key("position_lvlh_m", V, "final position relative to the target, LVLH", "m",
            sizes=(3,), minimum=-1e6, maximum=1e6),
        Key("velocity_lvlh_m_s", V, "final velocity seen in LVLH", "m/s",
            default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-1000.0, maximum=1000.0),
    ),
    "The state to reach at the end of the horizon.",
)

TRANSFER_ACTUATORS = Section(
    "actuators",
    (
        Key("thrust_max_N", V, "thrust limit, LVLH axes: one number or 3 per axis (absent: "
            "unbounded; needed by a time objective)", "N", default=None, sizes=(1, 3),
            minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("thrust_limit", C, "shape of the thrust limit", default="per_axis",
            choices=("per_axis", "norm")),
    ),
    "Thrust limits (divided by the mass for the acceleration bound).",
    required=False,
)

TRANSFER_OBJECTIVE = Section(
    "objective",
    (
        Key("type", C, "what to minimise: T [s], int |u|^2 dt [m^2/s^3] or int |u| dt [m/s] "
            "(u the thrust acceleration)",
            choices=("minimum_time", "minimum_fuel", "minimum_energy", "weighted")),
        Key("fuel_norm", C, "norm of the fuel term: `euclidean` (2-norm of u, the delta-v) or "
            "`per_axis` (sum of the absolute components); the former `l2` / `l1` are refused",
            default="euclidean", choices=("euclidean", "per_axis")),
        Key("time_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
        Key("energy_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
        Key("fuel_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
    ),
    "The objective (`ocp.problems.TransferObjective`).",
)

TRANSFER_MODEL = Section(
    "model",
    (
        Key("relative_motion", C, "relative-motion model (`cw` needs a circular orbit)",
            default="nonlinear", choices=("nonlinear", "cw")),
    ),
    "Model options.",
    required=False,
)

TRANSFER_VERIFICATION = Section(
    "verification",
    (
        Key("per_interval", I, "CVODES output points per NLP interval", default=10,
            minimum=1, maximum=1000),
        Key("position_tolerance_m", F, "terminal position error allowed", "m", default=0.1,
            minimum=0.0, maximum=1000.0, exclusive_minimum=True),
        Key("velocity_tolerance_m_s", F, "terminal velocity error allowed", "m/s",
            default=1e-3, minimum=0.0, maximum=10.0, exclusive_minimum=True),
    ),
    "Pass criteria of the CVODES re-simulation.",
    required=False,
)

# ------------------------------------------------------------------------------ slew
SLEW_SPACECRAFT = Section(
    "spacecraft",
    (
        Key("name", S, "spacecraft name (OBJECT_NAME of the AEM)", default="chaser"),
        Key("inertia_kgm2", V, "inertia about the centre of mass, body axes: 3 principal "
            "moments or a 3x3 matrix", "kg m^2", sizes=(3, 9), minimum=-1e9, maximum=1e9),
        Key("mass_kg", F, "hub mass (with momentum-exchange units only: reported, it does "
            "not enter the attitude dynamics about the hub centre of mass)", "kg",
            default=100.0, minimum=0.0, maximum=1e6, exclusive_minimum=True),
    ),
    "The rigid spacecraft (attitude only).",
)

SLEW_INITIAL = Section(
    "initial",
    (
        Key("q_wxyz", V, "initial attitude, body -> inertial, unit quaternion scalar first",
            default=[1.0, 0.0, 0.0, 0.0], sizes=(4,), minimum=-1.5, maximum=1.5),
        Key("rate_deg_s", V, "initial body rate", "deg/s", DEG, [0.0, 0.0, 0.0], sizes=(3,),
            minimum=-180.0, maximum=180.0),
    ),
    "Attitude and rate at t = 0.",
    required=False,
)

SLEW_FINAL = Section(
    "final",
    (
        Key("q_wxyz", V, "final attitude, body -> inertial, unit quaternion scalar first",
            sizes=(4,), minimum=-1.5, maximum=1.5),
        Key("rotation_axis", V, "or: the final attitude as a rotation of the initial one "
            "about this body axis (normalised)", sizes=(3,), minimum=-1000.0, maximum=1000.0),
        Key("rotation_deg", F, "... by this angle", "deg", DEG, minimum=-360.0, maximum=360.0),
        Key("rate_deg_s", V, "final body rate", "deg/s", DEG, [0.0, 0.0, 0.0], sizes=(3,),
            minimum=-180.0, maximum=180.0),
    ),
    "Attitude and rate to reach: `q_wxyz`, or `rotation_axis` with `rotation_deg`.",
    exclusive=(("q_wxyz", "rotation_axis"), ("q_wxyz", "rotation_deg")),
)

SLEW_ACTUATORS = Section(
    "actuators",
    (
        Key("torque_max_Nm", V, "per-axis torque limit: one number or 3 (`ideal_torque`; "
            "required there)", "N m", default=None, sizes=(1, 3), minimum=0.0,
            maximum=10000.0, exclusive_minimum=True),
        *ATTITUDE_ACTUATOR_KEYS,
    ),
    "Attitude actuation (body axes): an ideal torque with per-axis limits (default), or "
    "momentum-exchange units (`type`); `arpo solve` solves the slew of `ideal_torque` and "
    "`vscmg` (`ocp.problems.VscmgSlew`: the gimbal and wheel servo accelerations are the "
    "controls, the motor torques, gimbal rates, wheel speeds and the singularity measure "
    "are bounded). With units, `[spacecraft] inertia_kgm2` is the hub's, without them.",
)

SLEW_OBJECTIVE = Section(
    "objective",
    (
        Key("type", C, "what to minimise: T [s] or int sum (tau_i / tau_max_i)^2 dt [s]",
            choices=("minimum_time", "minimum_energy", "weighted")),
        Key("time_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
        Key("energy_weight", F, "`weighted` only", default=None, minimum=0.0, maximum=1e6),
    ),
    "The objective (`ocp.problems.SlewObjective`).",
)

SLEW_VERIFICATION = Section(
    "verification",
    (
        Key("per_interval", I, "CVODES output points per NLP interval", default=10,
            minimum=1, maximum=1000),
        Key("attitude_tolerance_deg", F, "terminal attitude error allowed", "deg", DEG, 0.01,
            minimum=0.0, maximum=180.0, exclusive_minimum=True),
        Key("rate_tolerance_deg_s", F, "terminal rate error allowed", "deg/s", DEG, 0.01,
            minimum=0.0, maximum=180.0, exclusive_minimum=True),
    ),
    "Pass criteria of the CVODES re-simulation.",
    required=False,
)

REFINEMENT = Section(
    "refinement",
    (
        Key("enabled", B, "refine the mesh after the solve (`ocp.refinement`)", default=False),
        Key("defect_tol", F, "largest CVODES defect per interval accepted (states divided by "
            "their scaling)", default=1e-6, minimum=0.0, maximum=1.0, exclusive_minimum=True),
        Key("constraint_tol", F, "largest path-constraint violation between the nodes "
            "accepted (scaled like the NLP's rows)", default=1e-5, minimum=0.0, maximum=1.0,
            exclusive_minimum=True),
        Key("objective_rtol", F, "largest relative objective change of the last refinement",
            default=1e-4, minimum=0.0, maximum=1.0, exclusive_minimum=True),
        Key("max_iterations", I, "re-solves at most", default=4, minimum=1, maximum=50),
        Key("max_intervals", I, "the mesh never grows beyond this many intervals",
            default=2000, minimum=2, maximum=100000),
        Key("strategy", C, "`h` splits the intervals over the tolerances, `p` raises the "
            "collocation degree, `hp` chooses per iteration", default="hp",
            choices=("h", "p", "hp")),
        Key("roll_starts", I, "docked rolls about the port axis tried on the first mesh "
            "before refining the best (docking only; terminal sets `port`, `port_axis`); 1: "
            "the homotopy solve", default=1, minimum=1, maximum=36),
    ),
    "Mesh refinement after the solve (docking, transfer, slew): the CVODES defect of every "
    "interval and the path constraints between the nodes drive h / p refinement, re-solved "
    "warm until they and the objective change are within tolerance; `arpo solve` prints "
    "the history (one row per solve) and records it in the manifest (`refinement`), and "
    "the refined solution, on its non-uniform mesh, is the one verified, exported and "
    "plotted, with `refinement.npz` (the mesh, the defect per interval before and after, "
    "the history), `refinement.csv` / `refinement.md` (the history table) and "
    "`refinement.png`.",
    required=False,
)

#: Optional tables every kind accepts.
COMMON_OPTIONAL = (DISCRETISATION, SOLVER, OUTPUT)

DOCKING_SECTIONS: tuple[Section, ...] = (
    SCENARIO, ORBIT, DOCKING_CHASER, DOCKING_TARGET, PORT_CHASER, PORT_TARGET,
    DOCKING_ACTUATORS, KEEP_OUT, APPROACH_CONE, DOCKING_OBJECTIVE, HORIZON, DOCKING_MODEL,
    *COMMON_OPTIONAL, DOCKING_VERIFICATION, DOCKING_TERMINAL, REFINEMENT, RATE_LIMITS,
    LINE_OF_SIGHT, PLUME, KEEP_OUT_ELLIPSOID, ATTITUDE_ERROR, PHASES,
)  # fmt: skip
TRANSFER_SECTIONS: tuple[Section, ...] = (
    SCENARIO, ORBIT, TRANSFER_CHASER, TRANSFER_TARGET, TRANSFER_FINAL, TRANSFER_ACTUATORS,
    TRANSFER_OBJECTIVE, HORIZON, TRANSFER_MODEL, *COMMON_OPTIONAL, TRANSFER_VERIFICATION,
    REFINEMENT,
)  # fmt: skip
SLEW_SECTIONS: tuple[Section, ...] = (
    SCENARIO, SLEW_SPACECRAFT, SLEW_INITIAL, SLEW_FINAL, SLEW_ACTUATORS, SLEW_OBJECTIVE,
    HORIZON, *COMMON_OPTIONAL, SLEW_VERIFICATION, REFINEMENT,
)  # fmt: skip

#: Sections of each kind, in the order of the documentation.
KIND_SECTIONS: dict[str, tuple[Section, ...]] = {
    "docking": DOCKING_SECTIONS,
    "transfer": TRANSFER_SECTIONS,
    "slew": SLEW_SECTIONS,
}

# ------------------------------------------------------------------------------ navigation
NAVIGATION = Section(
    "navigation",
    (
        Key("mode", C, "what the controller is fed: `ekf`, the estimate of the multiplicative "
            "EKF from the sensors below; `mhe`, the same EKF predicting the tumble with the "
            "target inertia ratios of the moving-horizon estimator (`[navigation.mhe]`) once "
            "they are observable; `ideal`, the `[closed_loop.sensors]` measurement "
            "(truth plus its noise) as before", default="ideal",
            choices=("ideal", "ekf", "mhe")),
        Key("seed", I, "seed of the navigation sensors' noise (default: `[closed_loop.sensors] "
            "seed`, so `--seed` and campaigns vary it too)", default=None, minimum=0,
            maximum=2**63 - 1),
    ),
    "Relative navigation of `arpo nmpc` / `arpo track` (`guidance.navigation`): sensors on "
    "the truth plant, a multiplicative EKF (relative translation, target attitude and rate, "
    "chaser attitude and gyro bias), the estimate fed to the controller.",
    required=False,
)

NAV_POSE = Section(
    "navigation.pose",
    (
        Key("kind", C, "`pose`: the target's position and attitude in chaser axes (lidar or "
            "vision); `range_bearing`: range, azimuth and elevation only (the target's "
            "attitude is then not observed)", default="pose", choices=("pose", "range_bearing")),
        Key("rate_hz", F, "sample rate; its period must be a whole number of `[closed_loop] "
            "sample_time_s`", "Hz", default=1.0, minimum=0.01, maximum=100.0),
        Key("position_sigma_m", F, "position (or range) noise at zero range, 1 sigma per "
            "chaser axis", "m", default=0.01, minimum=0.0, maximum=100.0,
            exclusive_minimum=True),
        Key("range_sigma_per_m", F, "growth of the position noise with range: sigma = "
            "position_sigma_m + range_sigma_per_m * range", "m/m", default=0.0, minimum=0.0,
            maximum=1.0),
        Key("attitude_sigma_deg", F, "target attitude noise (rotation vector, target axes)",
            "deg", DEG, default=0.3, minimum=0.0, maximum=90.0, exclusive_minimum=True),
        Key("bearing_sigma_deg", F, "azimuth and elevation noise (`range_bearing`)", "deg",
            DEG, default=0.1, minimum=0.0, maximum=90.0, exclusive_minimum=True),
        Key("position_bias_m", F, "position bias, every chaser axis (not estimated)", "m",
            default=0.0, minimum=-100.0, maximum=100.0),
        Key("attitude_bias_deg", F, "attitude bias, every axis (not estimated)", "deg", DEG,
            default=0.0, minimum=-90.0, maximum=90.0),
        Key("dropout_probability", F, "probability that a sample is lost", default=0.0,
            minimum=0.0, maximum=1.0, exclusive_maximum=True),
        Key("outlier_probability", F, "probability that a sample is an outlier", default=0.0,
            minimum=0.0, maximum=1.0, exclusive_maximum=True),
        Key("outlier_sigma_m", F, "size of an outlier's position error (1 sigma)", "m",
            default=1.0, minimum=0.0, maximum=1000.0),
        Key("outlier_sigma_deg", F, "size of an outlier's attitude error (1 sigma)", "deg",
            DEG, default=10.0, minimum=0.0, maximum=180.0),
        Key("latency_s", F, "age of a sample when it reaches the filter; a whole number of "
            "`[closed_loop] sample_time_s`", "s", default=0.0, minimum=0.0, maximum=60.0),
        Key("outages_s", V, "scheduled outages of this sensor (the star tracker and gyro "
            "keep working): `[t_start, t_end]` pairs of plant time, inclusive, e.g. "
            "`[[130.0, 170.0]]`", "s", default=None, minimum=0.0, maximum=1e7,
            sizes=(2, 4, 6, 8)),
        Key("outlier_bursts_s", V, "scheduled outlier bursts: every sample of this sensor "
            "in a `[t_start, t_end]` window of plant time (inclusive) is an outlier "
            "(`outlier_sigma_m`, `outlier_sigma_deg` added), e.g. `[[100.0, 103.0]]`", "s",
            default=None, minimum=0.0, maximum=1e7, sizes=(2, 4, 6, 8)),
    ),
    "The relative sensor on the chaser.",
    required=False,
)

NAV_GYRO = Section(
    "navigation.gyro",
    (
        Key("arw_rad_s_sqrt_hz", F, "angle random walk sigma_v (white rate noise density)",
            "rad/s/sqrt(Hz)", default=1e-5, minimum=0.0, maximum=0.1),
        Key("bias_rw_rad_s2_sqrt_hz", F, "rate random walk sigma_u (bias drift density)",
            "rad/s^2/sqrt(Hz)", default=1e-7, minimum=0.0, maximum=0.01),
        Key("initial_bias_deg_s", F, "true bias at t = 0, every axis", "deg/s", DEG,
            default=0.00573, minimum=-10.0, maximum=10.0),
    ),
    "The chaser's rate gyro (Farrenkopf model), sampled every loop sample.",
    required=False,
)

NAV_STAR = Section(
    "navigation.star_tracker",
    (
        Key("sigma_deg", F, "attitude noise (rotation vector, chaser axes), 1 sigma", "deg",
            DEG, default=0.00573, minimum=0.0, maximum=90.0, exclusive_minimum=True),
    ),
    "The chaser's star tracker (attitude to LVLH, the orbit known), every loop sample.",
    required=False,
)

NAV_EKF = Section(
    "navigation.ekf",
    (
        Key("accel_psd_m2_s3", F, "translational white-acceleration PSD (unmodelled gravity, "
            "thrust errors)", "m^2/s^3", default=1e-6, minimum=0.0, maximum=1.0),
        Key("target_alpha_psd_rad2_s3", F, "target angular-acceleration PSD (its inertia "
            "error)", "rad^2/s^3", default=1e-8, minimum=0.0, maximum=1.0),
        Key("chaser_alpha_psd_rad2_s3", F, "chaser angular-acceleration PSD (torque and "
            "inertia errors)", "rad^2/s^3", default=1e-6, minimum=0.0, maximum=1.0),
        Key("gate_probability", F, "chi-square gate: a relative-sensor sample whose NIS is "
            "beyond this quantile is rejected", default=0.9973, minimum=0.5, maximum=1.0,
            exclusive_maximum=True),
        Key("initial_velocity_sigma_m_s", F, "initial relative-velocity uncertainty (the "
            "filter starts at zero velocity)", "m/s", default=0.05, minimum=0.0, maximum=100.0,
            exclusive_minimum=True),
        Key("initial_rate_sigma_deg_s", F, "initial target-rate uncertainty (the filter starts "
            "at zero rate)", "deg/s", DEG, default=3.0, minimum=0.0, maximum=180.0,
            exclusive_minimum=True),
        Key("initial_bias_sigma_deg_s", F, "initial gyro-bias uncertainty", "deg/s", DEG,
            default=0.03, minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("n_substeps", I, "RK4 steps per filter step", default=2, minimum=1, maximum=100),
        Key("reinitialize_after", I, "consecutive relative-sensor samples gated out after "
            "which the filter restarts from the newest one (a first sample that was an "
            "outlier would otherwise gate out every good one); 0: never", default=5,
            minimum=0, maximum=10000),
    ),
    "Tuning of the multiplicative EKF; the first relative-sensor sample sets the initial "
    "position and attitudes (their uncertainty from the sensors' sigmas).",
    required=False,
)

NAV_MHE = Section(
    "navigation.mhe",
    (
        Key("window", I, "relative-sensor intervals per window (window + 1 attitude samples)",
            default=30, minimum=2, maximum=1000),
        Key("every", I, "relative-sensor samples between two solves (each warm-started from "
            "the previous one)", default=10, minimum=1, maximum=1000),
        Key("observable_sigma", F, "1-sigma of the log inertia ratios (a window's "
            "information plus its arrival cost) below which they are observable and handed "
            "to the EKF (0.1: 10 %)", default=0.1,
            minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("prior_sigma_log", F, "1-sigma of the first window's arrival cost on the log "
            "ratios about the nominal inertia's", default=0.5, minimum=0.0, maximum=10.0,
            exclusive_minimum=True),
    ),
    "The inertia-ratio moving-horizon estimator of `mode = \"mhe\"`: one CasADi NLP "
    "(IPOPT) built once, over a window of the pose sensor's target attitudes; a spin about "
    "a principal axis is reported unobservable in `summary.json` and the EKF keeps the "
    "nominal inertia.",
    required=False,
)

NAV_HOLD = Section(
    "navigation.hold",
    (
        Key("position_sigma_m", F, "hold while the estimated relative position's 1-sigma "
            "(sqrt of the trace of its covariance) exceeds this", "m", default=None,
            minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("attitude_sigma_deg", F, "hold while the estimated target attitude's 1-sigma "
            "exceeds this", "deg", DEG, default=None, minimum=0.0, maximum=180.0,
            exclusive_minimum=True),
        Key("resume_fraction", F, "resume once both 1-sigmas are below this fraction of "
            "their thresholds", default=0.5, minimum=0.0, maximum=1.0,
            exclusive_minimum=True),
    ),
    "Covariance-driven hold of `arpo nmpc` on the estimate: while the estimate is too "
    "uncertain the approach holds at its hold point outside the keep-out zone (it may not "
    "start, and leaves, its final phase) and resumes when the covariance has shrunk. "
    "`arpo track` holds on the same rule: where its reference is inside the keep-out sphere "
    "it leaves it for the hold point on the target port axis (`[closed_loop.nmpc] "
    "hold_standoff_m`, at `approach_speed_m_s`), then docks along the axis at that speed. "
    "Without a threshold there is no hold.",
    required=False,
)

#: The ``[navigation]`` table's sections, in documentation order.
NAVIGATION_SECTIONS: tuple[Section, ...] = (NAVIGATION, NAV_POSE, NAV_GYRO, NAV_STAR, NAV_EKF,
                                            NAV_MHE, NAV_HOLD)

#: Introduction of the ``[navigation]`` part of ``docs/scenario-schema.md``.
NAVIGATION_DOC = (
    "Docking scenarios may carry a `[navigation]` table for `arpo nmpc` and `arpo track`. "
    "With `mode = \"ekf\"` the controller is fed the estimate of a multiplicative EKF "
    "(Lefferts, Markley & Shuster 1982) from a relative pose sensor, a gyro and a star "
    "tracker sampled on the truth plant, instead of the `[closed_loop.sensors]` "
    "measurement; `mode = \"ideal\"` (the default when the table is absent) keeps that "
    "measurement. The run folder then also holds `navigation.csv` (estimation errors, "
    "1-sigma, NEES, NIS per sample), a `navigation` block in `summary.json` and "
    "`navigation.png`."
)
# ------------------------------------------------------------------------------ faults
# Fault injection into the closed loop (`guidance.sim.faults`, read by
# `guidance.scenario.faults`): `[closed_loop.faults]` holds the seeded random draw, and each
# fault kind is an array of tables `[[closed_loop.faults.<kind>]]` (several per kind).


def _window(kind: str, what: str) -> Section:
    return Section(
        f"closed_loop.faults.{kind}",
        (
            Key("t_start_s", F, "start of the window (plant time)", "s", minimum=0.0, maximum=1e7),
            Key("t_end_s", F, "end of the window (inclusive; >= t_start_s)", "s",
                minimum=0.0, maximum=1e7),
        ),
        f"Array of tables `[[closed_loop.faults.{kind}]]`: {what}",
        required=False,
    )


FAULT_KINDS = ("dropout", "frozen", "bias", "solver_failure", "deadline_miss",
               "stuck_thruster", "saturation")  # fmt: skip

CL_FAULTS = Section(
    "closed_loop.faults",
    (
        Key("random_count", I, "faults drawn at random per run, seeded by the run's "
            "`[closed_loop.sensors] seed` (so `--seed` and campaigns draw a new set), added "
            "to the listed ones", default=0, minimum=0, maximum=50),
        Key("random_kind", C, "kind of the drawn faults (`any`: each drawn uniformly among "
            "the seven kinds)", default="any", choices=("any", *FAULT_KINDS)),
        Key("random_t_start_s", V, "drawn start times: uniform in [low, high]", "s",
            default=[10.0, 200.0], sizes=(2,), minimum=0.0, maximum=1e7),
        Key("random_duration_s", V, "drawn window lengths (dropout, frozen, solver failure, "
            "deadline miss): uniform in [low, high]", "s", default=[1.0, 10.0], sizes=(2,),
            minimum=0.0, maximum=3600.0),
        Key("random_bias_position_m", F, "drawn bias jumps: position bias uniform in +-this "
            "per LVLH axis", "m", default=0.05, minimum=0.0, maximum=10.0),
        Key("random_bias_attitude_deg", F, "drawn bias jumps: attitude bias uniform in "
            "+-this per body axis", "deg", DEG, default=0.5, minimum=0.0, maximum=30.0),
        Key("random_bias_rate_deg_s", F, "drawn bias jumps: rate bias uniform in +-this per "
            "body axis", "deg/s", DEG, default=0.01, minimum=0.0, maximum=5.0),
        Key("random_stuck_force_fraction", F, "drawn stuck thrusters: half fail off (0 N), "
            "half stick at a force uniform in +-this fraction of the axis limit",
            default=0.2, minimum=0.0, maximum=1.0),
        Key("random_derating_fraction", V, "drawn saturations: remaining fraction of the "
            "force and torque limits, uniform in [low, high]", default=[0.5, 0.9],
            sizes=(2,), minimum=0.0, maximum=1.0, exclusive_minimum=True),
        Key("detection_latency_s", F, "thruster FDIR: a stuck or failed thruster and a "
            "derating are declared to the controllers this long after their onset (their "
            "command bounds follow the report)", "s", default=3.0, minimum=0.0,
            maximum=600.0),
        Key("fault_hold", B, "on a declared stuck or failed thruster, abandon the docking "
            "and retreat out of the keep-out sphere along the corridor, then hold outside it "
            "(`guidance.control.fault_hold`); false: the controller flies on with the stuck "
            "axis in its bounds", default=True),
    ),
    "Faults injected into `arpo nmpc`, `arpo track` and campaign runs "
    "(`guidance.sim.faults`): the listed `[[closed_loop.faults.<kind>]]` tables plus "
    "`random_count` seeded draws. Every fault and every fallback is an event of "
    "`events.jsonl` and a count of `summary.json`.",
    required=False,
)

FAULT_SECTIONS: tuple[Section, ...] = (
    CL_FAULTS,
    _window("dropout", "sensor dropout, every measured quantity is NaN in the window (the "
            "loop's guard and the controller's dropout handling act)."),
    _window("frozen", "frozen measurement, the last value before the window is repeated."),
    Section(
        "closed_loop.faults.bias",
        (
            Key("t_s", F, "time of the jump (the bias stays for the rest of the run)", "s",
                minimum=0.0, maximum=1e7),
            Key("position_m", V, "relative position bias added, LVLH", "m",
                default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-100.0, maximum=100.0),
            Key("attitude_deg", V, "attitude bias added (rotation vector, body frame; chaser "
                "and target)", "deg", DEG, default=[0.0, 0.0, 0.0], sizes=(3,),
                minimum=-90.0, maximum=90.0),
            Key("rate_deg_s", V, "body-rate bias added (chaser and target)", "deg/s", DEG,
                default=[0.0, 0.0, 0.0], sizes=(3,), minimum=-10.0, maximum=10.0),
        ),
        "Array of tables `[[closed_loop.faults.bias]]`: a bias jump of the measurement.",
        required=False,
    ),
    _window("solver_failure", "the controller's solve fails every sample of the window: "
            "its fallback chain acts (NMPC: shifted plan, then the safe PD hold; tracker: "
            "the reference open loop, then the safe hold)."),
    _window("deadline_miss", "the controller's decision arrives after each sample of the "
            "window and is discarded: the same fallback chain acts."),
    Section(
        "closed_loop.faults.stuck_thruster",
        (
            Key("axis", C, "body force axis of the thruster pair", choices=("x", "y", "z")),
            Key("t_start_s", F, "from this time on (for the rest of the run)", "s",
                minimum=0.0, maximum=1e7),
            Key("force_N", F, "the stuck force on that axis (0: failed off); within the "
                "`[actuators]` thrust limit", "N", default=0.0, minimum=-1e5, maximum=1e5),
        ),
        "Array of tables `[[closed_loop.faults.stuck_thruster]]`: the plant's actuator "
        "model (`guidance.plant.actuator_faults`) replaces that axis' force.",
        required=False,
    ),
    Section(
        "closed_loop.faults.saturation",
        (
            Key("t_start_s", F, "from this time on (for the rest of the run)", "s",
                minimum=0.0, maximum=1e7),
            Key("force_fraction", F, "remaining fraction of the thrust limits", default=1.0,
                minimum=0.0, maximum=1.0, exclusive_minimum=True),
            Key("torque_fraction", F, "remaining fraction of the torque limits", default=1.0,
                minimum=0.0, maximum=1.0, exclusive_minimum=True),
        ),
        "Array of tables `[[closed_loop.faults.saturation]]`: reduced actuator limits "
        "(the plant's actuator model saturates at them).",
        required=False,
    ),
)  # fmt: skip
