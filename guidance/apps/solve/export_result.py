"""Optimal-control results as :class:`~guidance.reference.Reference` trajectories.

The OCP solution is sampled on ``knots_per_interval`` knots per NLP interval
(:meth:`ocp.OcpResult.sample`: the transcription's own interpolation, so the knots are the
NLP trajectory); the control of each knot is the one held on the interval that STARTS
there (zero-order hold; the last knot takes the last interval's), and the accelerations
are the model's right-hand side at the knot with that control.

Docking (:func:`reference_from_docking_result`), pose in the target's LVLH frame. The OCP
state (:mod:`ocp.problems.docking.model`) carries the chaser attitude ``R`` body -> LVLH and
its angular velocity ``Om_I`` w.r.t. INERTIAL space, but a ``Reference``'s ``Om`` is
relative to the frame of its pose (``R' = R Om^``, equations.md §5), so with the LVLH rate
``w`` and ``w'`` (LVLH components, :meth:`guidance.reference.TargetOrbit.kinematics`) and
``w_B = R^T w``:

    Om_L = Om_I - w_B,          Om_L' = Om_I' + Om_L x w_B - R^T w'
    b = rho,   nu = R^T rho',   nu' = R^T rho'' - Om_L x nu

(the same relations as :meth:`Reference.to_frame`); force = the body-fixed thrust [N],
moment = the body torque [N m].

Transfer (:func:`reference_from_transfer_result`): translation only; the attitude is
LVLH-aligned (``R = I``, ``Om = 0`` relative to LVLH), ``nu = rho'``, force = ``m u``
(LVLH = body axes), moment 0 (the small torque that keeps an LVLH-aligned attitude,
``w x J w``, is not modelled).

Slew (:func:`reference_from_slew_result`): attitude only, INERTIAL frame, ``R`` body ->
inertial, ``Om`` the body rate; position and velocity are zero (no orbit in a slew
scenario: do not export it to OEM); moment = the torque.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynamics.batched import mat_t_vec, quat_to_rot
from dynamics.errors import ArpoError
from dynamics.hints import Arr
from guidance.apps.solve.vscmg_slew import reference_from_vscmg_slew
from guidance.io.export import (
    ExportGrid,
    ExportTolerance,
    read_npz,
    write_aem,
    write_csv,
    write_npz,
    write_oem,
)
from guidance.io.export._meta import orbit_fields
from guidance.io.export.ccsds_aem import AEM_VERSION
from guidance.io.export.refinement import (
    read_refinement_npz,
    write_history_csv,
    write_history_markdown,
)
from guidance.io.folders import (
    check_file_records,
    check_reference_against_manifest,
    read_solve_manifest,
)
from guidance.reference.trajectory import (
    ARRAY_FIELDS,
    Reference,
    ReferenceFrame,
    ReferenceMetadata,
    TargetOrbit,
)
from guidance.scenario import Scenario
from ocp.mesh import Mesh
from ocp.problems import DockingProblem, RigidBodySlew, TransferProblem, VscmgSlew
from ocp.result import OcpResult

__all__ = [
    "EXPORT_FORMATS",
    "ExportRequestError",
    "ccsds_manifest",
    "convert_result",
    "interval_consistency",
    "knot_grid",
    "reference_from_docking_result",
    "reference_from_result",
    "reference_from_slew_result",
    "reference_from_transfer_result",
    "reference_target_orbit",
]



class ExportRequestError(ArpoError, ValueError):
    """The reference cannot be written in the format asked for (an OEM of an attitude-only
    slew, an AEM of a transfer, an unknown format): a bad request, not a bad file."""


def knot_grid(result: OcpResult, per_interval: int,
              mesh: Mesh | None = None) -> tuple[Arr, NDArray[np.intp]]:  # fmt: skip
    """``(t, k)``: ``per_interval`` equally spaced knots per interval on ``[0, T]`` [s] and
    the index of the control interval held at each knot (the interval starting there);
    ``mesh``: the non-uniform mesh of a refined solve (``None``: uniform intervals)."""
    N = result.nlp.N
    n = N * per_interval + 1
    t = np.linspace(0.0, result.T, n)
    if mesh is not None:  # the same knots in the warped NLP's uniform time, mapped back
        t = np.interp(t / result.T, np.linspace(0.0, 1.0, N + 1), mesh.fractions) * result.T
    k = np.minimum(np.arange(n) // per_interval, N - 1)
    return t, k


def interval_consistency(ref: Reference, per_interval: int) -> dict[str, float]:
    """Worst :meth:`Reference.consistency_error` residuals over the control intervals.

    Each interval's ``per_interval`` knots (those holding its control) are checked on their
    own: the motion is smooth there, so the residuals are the finite-difference truncation
    O(h^2) of the knot spacing. Across the intervals the controls jump (bang-bang), and the
    residuals of the whole reference are O(h x jump) there, which says nothing about its
    consistency.
    """
    n = (len(ref) - 1) // per_interval
    worst = {"Om_rad_s": 0.0, "nu_m_s": 0.0, "Om_dot_rad_s2": 0.0, "nu_dot_m_s2": 0.0}
    if per_interval < 2:
        return worst
    for k in range(n):
        sl = slice(k * per_interval, (k + 1) * per_interval)
        c = ref.replace(**{f: getattr(ref, f)[sl] for f in ARRAY_FIELDS}).consistency_error()
        for key in worst:
            worst[key] = max(worst[key], float(getattr(c, key)))
    return worst


def _metadata(scenario: Scenario) -> ReferenceMetadata:
    return ReferenceMetadata(
        scenario=scenario.name, epoch_utc=scenario.epoch_utc,
        chaser=scenario.chaser_name or "chaser", target=scenario.target_name or "target",
    )  # fmt: skip


def reference_target_orbit(scenario: Scenario) -> TargetOrbit | None:
    """The target's orbit of a docking or transfer scenario (elements at ``t = 0``)."""
    if scenario.orbit_elements is None:
        return None
    return TargetOrbit(scenario.orbit_elements, 0.0, scenario.mu_m3_s2)


def _rhs(ode: Any, X: Arr, U: Arr) -> Arr:
    """``ode(x, u, p)`` at every row of ``X (n, nx)`` with the matching row of ``U (n, nu)``;
    returns ``(n, nx)`` (the mapped CasADi Function takes one column per sample)."""
    n = X.shape[0]
    f = ode.map(n)
    return np.asarray(f(X.T, U.T, np.zeros((ode.size1_in(2), n))), dtype=float).T


def _samples(result: OcpResult, per_interval: int,
             mesh: Mesh | None = None) -> tuple[Arr, Arr, Arr]:  # fmt: skip
    """Physical knot times [s], the states there and the held controls; a refined solve's
    NLP is time-warped onto ``mesh``, so it is sampled at the knots' uniform time."""
    t, k = knot_grid(result, per_interval, mesh)
    s = t if mesh is None else mesh.uniform_time(t, result.T)
    X = result.sample(s).states
    return t, X, result.U[k]


def target_attitude_from_docking_result(
    problem: DockingProblem,
    result: OcpResult,
    scenario: Scenario,
    knots_per_interval: int | None = None,
    mesh: Mesh | None = None,
) -> tuple[Arr, Arr, Arr]:
    """The target's predicted tumble at the knots of :func:`reference_from_docking_result`.

    Returns ``(t [s], q_wxyz (N, 4) target body -> LVLH, Om (N, 3) inertial rate in target
    body axes [rad/s])``: the uncontrolled target states of the docking OCP, needed to draw
    or check the approach relative to the target (e.g. ``arpo animate``).
    """
    m = knots_per_interval or scenario.output.knots_per_interval
    t, X, _ = _samples(result, m, mesh)
    sl = problem.model.slices
    return t, X[:, sl["q_t"]].copy(), X[:, sl["Om_t"]].copy()


def reference_from_docking_result(
    problem: DockingProblem,
    result: OcpResult,
    scenario: Scenario,
    knots_per_interval: int | None = None,
    t_offset_s: float = 0.0,
    mesh: Mesh | None = None,
) -> Reference:
    """The chaser's reference (``TARGET_LVLH``) of a docking solution (module docstring);
    ``t_offset_s`` [s]: the simulated time at which the solution starts (a re-plan), its
    knots placed at ``t_offset_s + t`` and the target orbit evaluated there; ``mesh``: the
    mesh of a refined solve (``None``: uniform)."""
    m = knots_per_interval or scenario.output.knots_per_interval
    t, X, U = _samples(result, m, mesh)
    t = t + float(t_offset_s)
    sl = problem.model.slices
    orbit = reference_target_orbit(scenario)
    if orbit is None:  # pragma: no cover - a docking scenario always has an orbit
        raise ValueError("a docking reference needs the scenario's orbit")
    q = X[:, sl["q_c"]]
    q = q / np.linalg.norm(q, axis=1)[:, None]
    R = quat_to_rot(q)
    xdot = _rhs(problem.ode, X, U)
    _, _, _, _, w, w_dot = orbit.kinematics(t)
    w_B = mat_t_vec(R, w)
    Om_I, Om_I_dot = X[:, sl["Om_c"]], xdot[:, sl["Om_c"]]
    Om_L = Om_I - w_B
    Om_L_dot = Om_I_dot + np.cross(Om_L, w_B) - mat_t_vec(R, w_dot)
    nu = mat_t_vec(R, X[:, sl["v"]])
    nu_dot = mat_t_vec(R, xdot[:, sl["v"]]) - np.cross(Om_L, nu)
    return Reference.from_arrays(
        t, X[:, sl["rho"]], Om_L, nu, q_wxyz=q, Om_dot=Om_L_dot, nu_dot=nu_dot,
        force=U[:, 0:3], moment=problem.body_torque(X, U), frame=ReferenceFrame.TARGET_LVLH,
        target_orbit=orbit, metadata=_metadata(scenario),
    )  # fmt: skip


def reference_from_transfer_result(
    problem: TransferProblem,
    result: OcpResult,
    scenario: Scenario,
    knots_per_interval: int | None = None,
    mesh: Mesh | None = None,
) -> Reference:
    """The chaser's reference (``TARGET_LVLH``, LVLH-aligned attitude) of a transfer
    (``mesh``: of a refined solve, ``None``: uniform)."""
    m = knots_per_interval or scenario.output.knots_per_interval
    t, X, U = _samples(result, m, mesh)
    orbit = reference_target_orbit(scenario)
    xdot = _rhs(problem.ode, X, U)
    n = t.size
    zeros = np.zeros((n, 3))
    mass = scenario.chaser_mass_kg or 0.0
    return Reference.from_arrays(
        t, X[:, 0:3], zeros, X[:, 3:6], R=np.repeat(np.eye(3)[None], n, axis=0),
        Om_dot=zeros, nu_dot=xdot[:, 3:6], force=mass * U, moment=zeros,
        frame=ReferenceFrame.TARGET_LVLH, target_orbit=orbit, metadata=_metadata(scenario),
    )  # fmt: skip


def reference_from_slew_result(
    problem: RigidBodySlew | VscmgSlew,
    result: OcpResult,
    scenario: Scenario,
    knots_per_interval: int | None = None,
    mesh: Mesh | None = None,
) -> Reference:
    """The spacecraft's attitude reference (``INERTIAL``, zero position) of a slew (of a
    VSCMG slew: :func:`guidance.apps.solve.vscmg_slew.reference_from_vscmg_slew`;
    ``mesh``: of a refined solve, ``None``: uniform)."""
    m = knots_per_interval or scenario.output.knots_per_interval
    t, X, U = _samples(result, m, mesh)
    xdot = _rhs(problem.ode, X, U)
    if isinstance(problem, VscmgSlew):
        return reference_from_vscmg_slew(problem, result, scenario, t, X, U, xdot,
                                         _metadata(scenario))  # fmt: skip
    q = X[:, 0:4]
    q = q / np.linalg.norm(q, axis=1)[:, None]
    zeros = np.zeros((t.size, 3))
    return Reference.from_arrays(
        t, zeros, X[:, 4:7], zeros, q_wxyz=q, Om_dot=xdot[:, 4:7], nu_dot=zeros, force=zeros,
        moment=U, frame=ReferenceFrame.INERTIAL, metadata=_metadata(scenario),
    )  # fmt: skip


def reference_from_result(
    problem: DockingProblem | TransferProblem | RigidBodySlew | VscmgSlew,
    result: OcpResult,
    scenario: Scenario,
    knots_per_interval: int | None = None,
    mesh: Mesh | None = None,
) -> Reference:
    """Dispatch on the problem's family (``mesh``: of a refined solve)."""
    if isinstance(problem, DockingProblem):
        return reference_from_docking_result(problem, result, scenario, knots_per_interval,
                                             mesh=mesh)  # fmt: skip
    if isinstance(problem, TransferProblem):
        return reference_from_transfer_result(problem, result, scenario, knots_per_interval,
                                              mesh)  # fmt: skip
    return reference_from_slew_result(problem, result, scenario, knots_per_interval, mesh)


#: Formats of ``arpo export --to``: the reference's, and the mesh-refinement history's
#: table (``refinement-csv``, ``refinement-md``) of a solve with ``[refinement]``.
EXPORT_FORMATS = ("csv", "npz", "oem", "aem", "refinement-csv", "refinement-md")


def ccsds_manifest(ref: Reference, grid: ExportGrid) -> dict[str, Any]:
    """What a consumer of the OEM/AEM must assume, for the manifest's ``ccsds`` entry.

    The sampling and interpolation (:meth:`ExportGrid.as_dict`: samples, subdivision,
    tolerance, estimated errors), the GM [m^3/s^2] the trajectory was computed with and the
    target's Keplerian elements (SI, as in the NPZ header), or ``None`` without an orbit.
    """
    orbit = ref.target_orbit
    doc = grid.as_dict()
    doc["gm_m3_s2"] = None if orbit is None else orbit.mu
    doc["target_orbit"] = orbit_fields(orbit)
    doc["oem_interpolation"] = "INTERPOLATION = HERMITE, INTERPOLATION_DEGREE = 1"
    doc["aem_interpolation"] = "INTERPOLATION_METHOD = HERMITE, INTERPOLATION_DEGREE = 1"
    return doc


def _convert_refinement(src: Path, manifest: dict[str, Any], fmt: str, dest: Path) -> Path:
    """The refinement history of the solve in ``src`` as CSV or markdown."""
    name = "refinement.npz"
    if "refinement" not in manifest or not (src / name).is_file():
        raise ExportRequestError(
            f"{src}: this solve has no mesh refinement ({name} is absent): set "
            "[refinement] enabled = true in the scenario and solve again"
        )
    check_file_records(src, manifest, [name], "solve the scenario again into an empty folder")
    rec = read_refinement_npz(src / name)
    if fmt == "refinement-csv":
        return write_history_csv(dest, rec)
    return write_history_markdown(dest, rec)


def convert_result(
    result_dir: str | os.PathLike[str],
    to: str,
    out: str | os.PathLike[str],
    *,
    aem_version: str = AEM_VERSION,
    tolerance: ExportTolerance | None = None,
) -> Path:
    """Write the reference saved by ``arpo solve`` in ``result_dir`` as ``to`` into ``out``
    (``refinement-csv`` / ``refinement-md``: the mesh-refinement history of
    ``refinement.npz`` as a table, :mod:`guidance.io.export.refinement`).

    Reads ``reference.npz`` and ``manifest.json``, after checking the folder against the
    manifest (``guidance.io.folders.read_solve_manifest``: kind, a successful
    solve, file sizes and SHA-256, knots and time span). ``to`` is one of
    :data:`EXPORT_FORMATS`;
    ``oem`` needs a trajectory (not a slew: its reference is attitude only) and ``aem`` an
    attitude (not a transfer: its attitude is the LVLH-aligned convention, not data); both
    need the scenario's ``epoch_utc``, and both are sampled so that their stated
    interpolation reproduces the reference within ``tolerance`` (default
    :class:`ExportTolerance`: 1e-6 m, 1e-6 m/s, 1e-6 rad). ``aem_version`` is ``"2.0"``
    (``QUATERNION/ANGVEL``) or ``"1.0"`` (``QUATERNION/RATE``, for ADM v1 readers).
    Raises ``ExportFormatError`` (a file that is not of its format), ``ExportRequestError``
    (a format the reference cannot fill, an unknown format), ``OutputFolderError`` (not a
    solve folder, a failed solve, files that do not match the manifest) or
    ``ModelParameterError`` (no epoch, an AEM version not written), each one line.
    """
    src = Path(result_dir)
    fmt = str(to).lower()
    if fmt not in EXPORT_FORMATS:
        raise ExportRequestError(
            f"export: --to {to!r} is not one of {', '.join(EXPORT_FORMATS)}"
        )
    npz_path = src / "reference.npz"
    manifest = read_solve_manifest(src)
    if fmt.startswith("refinement-"):
        return _convert_refinement(src, manifest, fmt, Path(out))
    kind = (manifest.get("scenario") or {}).get("kind")
    if fmt == "oem" and kind == "slew":
        raise ExportRequestError(
            f"{src}: a slew reference is attitude only (no trajectory): export it as aem, "
            "csv or npz"
        )
    if fmt == "aem" and kind == "transfer":
        raise ExportRequestError(
            f"{src}: a transfer reference has no attitude of its own (LVLH-aligned by "
            "convention): export it as oem, csv or npz"
        )
    ref = read_npz(npz_path)
    check_reference_against_manifest(src, manifest, ref)
    dest = Path(out)
    if fmt == "csv":
        return write_csv(dest, ref)
    if fmt == "npz":
        return write_npz(dest, ref)
    tol = tolerance if tolerance is not None else ExportTolerance()
    if fmt == "oem":
        return write_oem(dest, ref, tolerance=tol)
    return write_aem(dest, ref, version=aem_version, tolerance=tol)
