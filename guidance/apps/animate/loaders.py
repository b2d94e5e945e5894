"""Read an approach from disk into one :class:`~guidance.apps.animate.approach.ApproachFrames`.

* :func:`load_closed_loop`: a run folder of :func:`guidance.sim.run_closed_loop`
  (``steps.csv`` + ``manifest.json``, :mod:`guidance.sim.log`): the TRUE states of
  both vehicles (plant layout ``[b, q_wxyz, v, Om]`` chaser then target, inertial position
  and velocity, body rates; :mod:`guidance.plant.truth`), the applied force, the ports and
  the safety monitor's keep-out sphere and approach cone from the manifest; with VSCMG
  units, the units' record ``vscmg.csv`` (:mod:`guidance.plant.vscmg_record`) for the
  inset of gimbal angles and stored momentum.
* :func:`load_solve`: an ``arpo solve`` output folder (``reference.npz``, the chaser's
  reference in the target's LVLH frame, + ``manifest.json`` with the scenario table). The
  reference holds the CHASER only: the target's attitude history must be given
  (``target_R_lvlh``) until the solve output carries it; without it the loader says so.
* :func:`frames_from_reference`: the same from a :class:`~guidance.reference.Reference`
  and the target's attitude at its knots.
* :func:`load_approach`: picks the loader from the folder's content.

Frames (equations.md §0, :mod:`dynamics.frames`): with the target's LVLH -> inertial
rotation ``C = lvlh_rotation(b_t, v_t)`` and its rate ``w = lvlh_angular_velocity(b_t,
v_t)`` (Keplerian, LVLH components),

* LVLH: ``rho = C^T (b_c - b_t)``, ``rho' = C^T (v_c - v_t) - w x rho``, ``R_c -> C^T R_c``,
  ``R_t -> C^T R_t``;
* target body: ``r = R_t^T (b_c - b_t)``, ``r' = R_t^T (v_c - v_t) - Om_t x r`` (transport
  theorem in the tumbling frame), ``R_c -> R_t^T R_c``, ``R_t -> I``.
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dynamics import batched
from dynamics.batched import quat_to_rot
from dynamics.errors import ArpoError
from dynamics.frames import lvlh_angular_velocity, lvlh_rotation
from dynamics.hints import Arr
from guidance.apps.animate.approach import ApproachFrames, DisplayFrame
from guidance.apps.animate.scene import box_from_ports
from guidance.io.export.errors import ExportFormatError
from guidance.io.export.npz import read_npz
from guidance.io.folders import (
    FOLDER_KINDS,
    OutputFolderError,
    check_file_records,
    check_reference_against_manifest,
    folder_kind,
    read_checked_manifest,
    read_solve_manifest,
)
from guidance.io.folders import manifest_number as _num
from guidance.plant.ports import DockingPort
from guidance.plant.vscmg_record import UNIT_LOG_NAME, read_unit_log
from guidance.reference.trajectory import Reference, ReferenceFrame
from guidance.sim.log import FILES, load_log

__all__ = [
    "SOLVE_FILES",
    "frames_from_reference",
    "frames_from_states",
    "load_approach",
    "load_closed_loop",
    "load_solve",
]

#: Files of an ``arpo solve`` output folder that the animation reads.
SOLVE_FILES = {
    "reference": "reference.npz",
    "manifest": "manifest.json",
    "target": "target_attitude.npz",
}



def _ports(manifest: Mapping[str, Any], src: Path) -> tuple[DockingPort | None,
                                                             DockingPort | None]:
    raw = manifest.get("ports")
    if not raw:
        return None, None
    try:
        chaser, target = (DockingPort(p["position_m"], p["axis"], p["roll_reference"],
                                      str(p.get("name", "port"))) for p in raw)
    except (ArpoError, KeyError, TypeError, ValueError) as exc:
        raise ExportFormatError(
            f"{src}: 'ports' must be [chaser port, target port], each with position_m, axis "
            f"and roll_reference ({exc})"
        ) from exc
    return chaser, target


def _box(metadata: Mapping[str, Any], key: str, port: DockingPort | None,
         default: tuple[float, float, float]) -> Arr:
    """Box edges from the manifest metadata ``key`` if given, else from the port."""
    given = metadata.get(key)
    if given is not None:
        try:
            box = np.asarray(given, dtype=float).reshape(3)
            if np.all(np.isfinite(box)) and np.all(box > 0):
                return box
        except (TypeError, ValueError):
            pass
    if port is not None:
        return box_from_ports([port])
    return np.asarray(default, dtype=float)


def frames_from_states(
    t: Arr,
    x_chaser: Arr,
    x_target: Arr,
    thrust_body_N: Arr,
    frame: DisplayFrame | str = DisplayFrame.LVLH,
    **extra: Any,
) -> ApproachFrames:
    """:class:`ApproachFrames` of inertial states in the chosen display frame.

    Args:
        t: sample times [s], ``(N,)``.
        x_chaser, x_target: ``[b, q_wxyz, v, Om]`` per sample ``(N, 13)``: inertial
            position [m] and velocity [m/s], attitude body -> inertial, body rate [rad/s]
            (the truth plant's per-body layout).
        thrust_body_N: force on the chaser [N], chaser body frame, ``(N, 3)``.
        frame: ``LVLH`` or ``TARGET`` (module docstring for the transformations).
        extra: the other :class:`ApproachFrames` fields (ports, cone, title, ...).
    """
    fr = DisplayFrame.parse(frame)
    xc = np.asarray(x_chaser, dtype=float)
    xt = np.asarray(x_target, dtype=float)
    Rc = quat_to_rot(xc[:, 3:7] / np.linalg.norm(xc[:, 3:7], axis=1, keepdims=True))
    Rt = quat_to_rot(xt[:, 3:7] / np.linalg.norm(xt[:, 3:7], axis=1, keepdims=True))
    db = xc[:, 0:3] - xt[:, 0:3]
    dv = xc[:, 7:10] - xt[:, 7:10]
    if fr is DisplayFrame.LVLH:
        n = xt.shape[0]
        F = np.empty((n, 3, 3))  # display -> inertial
        w = np.empty((n, 3))
        for k in range(n):
            F[k] = lvlh_rotation(xt[k, 0:3], xt[k, 7:10])
            w[k] = lvlh_angular_velocity(xt[k, 0:3], xt[k, 7:10])
    else:
        F = Rt
        w = xt[:, 10:13]
    pos = np.einsum("nji,nj->ni", F, db)
    vel = np.einsum("nji,nj->ni", F, dv) - np.cross(w, pos)
    FtRc = np.einsum("nji,njk->nik", F, Rc)
    FtRt = (np.einsum("nji,njk->nik", F, Rt) if fr is DisplayFrame.LVLH
            else np.broadcast_to(np.eye(3), Rt.shape).copy())
    return ApproachFrames(t, pos, FtRc, FtRt, thrust_body_N, frame=fr, chaser_vel_m_s=vel,
                          **extra)


_RERUN_CL = "run arpo nmpc / arpo track again into an empty folder"
_RERUN_SOLVE = "run arpo solve again into an empty folder"


def _check_rows(d: Path, man: Mapping[str, Any], t: Arr) -> None:
    """``steps.csv`` holds the rows up to the end time the (final) manifest records."""
    rows, t_end = man.get("rows"), _num(man.get("t_end_s"))
    n = int(t.size)
    t_last = float(t[-1]) if n else math.nan
    short = isinstance(rows, int) and rows != n
    off = t_end is not None and not (n and abs(t_last - t_end) <= 1e-9 * max(1.0, abs(t_end)))
    if short or off:
        raise ExportFormatError(
            f"{d}: inconsistent folder: {FILES['steps']} holds {n} rows up to t = "
            f"{t_last:g} s but the manifest (status {man.get('status')!r}) records "
            f"{str(rows) + ' rows' if isinstance(rows, int) else 'rows'} up to t = "
            f"{t_end:g} s: it was "
            f"truncated or changed after the run; {_RERUN_CL}"
        )


def load_closed_loop(
    directory: str | os.PathLike[str],
    frame: DisplayFrame | str = DisplayFrame.LVLH,
    allow_incomplete: bool = False,
) -> ApproachFrames:
    """The approach of a closed-loop run folder (module docstring), in ``frame``.

    Rows whose true state is not finite are skipped. The force drawn is ``u_applied``
    (what acted on the chaser, after saturation and misalignment). Ports come from the
    manifest's ``ports``, the keep-out radius and approach cone from its ``safety``; box
    sizes from its ``metadata`` keys ``chaser_box_m`` / ``target_box_m`` [m] if present,
    else from the port positions (:func:`~guidance.apps.animate.scene.box_from_ports`). A
    run with VSCMG units has ``vscmg.csv`` (read strictly, sampled at the log's times) for
    the inset of the gimbal angles and the stored momentum. The outcome shown is the
    manifest's status. The folder is checked against its manifest
    first (:func:`guidance.io.folders.read_checked_manifest`: sizes and SHA-256 of the log
    files, then the row count and end time of ``steps.csv``), so a truncated or mixed
    folder is never drawn as the run the manifest describes. A run whose manifest still
    says ``running`` (killed, or not finished yet) is refused unless ``allow_incomplete``
    (then its status reads ``"incomplete"``).

    Raises:
        ExportFormatError: not a run folder, a log file is malformed, or no sample.
        OutputFolderError: the folder is missing, of another kind, incomplete or
            inconsistent with its manifest.
    """
    d = Path(directory)
    if not (d / FILES["steps"]).is_file() and d.is_dir() and folder_kind(d) is None:
        raise ExportFormatError(
            f"{d}: not a closed-loop run folder (no {FILES['steps']}; write one with "
            "guidance.sim.run_closed_loop(..., record=RecordOptions(DIR)))"
        )
    checked = read_checked_manifest(d, "closed_loop_run", (), _RERUN_CL)
    running = checked.get("status") == "running"
    if running and not allow_incomplete:
        raise OutputFolderError(
            f"{d}: incomplete folder: its manifest still says 'running' (the run was killed "
            "or has not finished); animate it once it has ended, or pass --incomplete to "
            "draw it labelled INCOMPLETE"
        )
    log = load_log(d)
    if not running:  # rows and end time first: the clearer message for a truncated log
        _check_rows(d, checked, np.asarray(log["t_s"], dtype=float))
        check_file_records(d, checked, FILES.values(), _RERUN_CL)
    x = log["x_truth"]
    ok = np.all(np.isfinite(x), axis=1)
    if not np.any(ok):
        raise ExportFormatError(f"{d}: the run log holds no sample with a finite state")
    t = log["t_s"][ok]
    thrust = log["u_applied"][ok, 0:3]
    man: Mapping[str, Any] = log.manifest or {}
    meta = man.get("metadata") or {}
    if not isinstance(meta, Mapping):
        meta = {}
    port_c, port_t = _ports(man, d / FILES["manifest"])
    safety = man.get("safety") or {}
    keep_out = _num(safety.get("keep_out_radius_m")) if isinstance(safety, Mapping) else None
    cone = safety.get("approach_cone") if isinstance(safety, Mapping) else None
    half = apex = axis = None
    if isinstance(cone, Mapping):
        half = _num(cone.get("half_angle_rad"))
        apex, axis = cone.get("apex_m"), cone.get("axis")
    status = str(man.get("status", ""))
    if status == "running":  # the manifest of a killed or still-running run
        status = "incomplete"
    title = f"{man.get('controller', 'closed loop')} run  {d.name}"
    units = (read_unit_log(d / UNIT_LOG_NAME).sample(t) if (d / UNIT_LOG_NAME).is_file()
             else None)  # fmt: skip
    try:
        return frames_from_states(
            t, x[ok, 0:13], x[ok, 13:26], thrust, frame,
            chaser_port=port_c, target_port=port_t, keep_out_radius_m=keep_out,
            cone_half_angle_rad=half, cone_apex_m=apex if half is not None else None,
            cone_axis=axis if half is not None else None,
            chaser_box_m=_box(meta, "chaser_box_m", port_c, (1.6, 1.2, 1.2)),
            target_box_m=_box(meta, "target_box_m", port_t, (3.0, 3.0, 3.0)),
            title=title, status=status, units=units,
        )
    except ExportFormatError:
        raise
    except ArpoError as exc:
        raise ExportFormatError(f"{d}: the run log cannot be animated: {exc}") from exc


def frames_from_reference(
    reference: Reference,
    target_R_lvlh: Any,
    frame: DisplayFrame | str = DisplayFrame.LVLH,
    **extra: Any,
) -> ApproachFrames:
    """:class:`ApproachFrames` of a chaser reference and the target's attitude.

    Args:
        reference: the chaser's reference; an ``INERTIAL`` one is first converted to
            ``TARGET_LVLH`` (:meth:`~guidance.reference.Reference.to_frame`, needs its
            ``target_orbit``). Its knots are the samples: ``b`` = ``rho`` [m], ``R`` chaser
            body -> LVLH, ``rho' = R nu`` [m/s], the force [N] body frame.
        target_R_lvlh: target body -> LVLH rotation at each knot, ``(N, 3, 3)``.
        frame: ``LVLH``, or ``TARGET`` (``r = R_t^T rho``, ``R_c -> R_t^T R_c``; the speed
            then comes from finite differences of ``r``).
        extra: the other :class:`ApproachFrames` fields (ports, cone, title, ...).
    """
    if not isinstance(reference, Reference):
        raise ExportFormatError(
            f"frames_from_reference: expected a Reference, got {type(reference).__name__}"
        )
    ref = (reference if reference.frame is ReferenceFrame.TARGET_LVLH
           else reference.to_frame(ReferenceFrame.TARGET_LVLH))
    n = len(ref)
    Rt = np.asarray(target_R_lvlh, dtype=float)
    if Rt.shape != (n, 3, 3):
        raise ExportFormatError(
            f"target_R_lvlh: expected shape {(n, 3, 3)} (one rotation per reference knot), "
            f"got {Rt.shape}"
        )
    fr = DisplayFrame.parse(frame)
    if fr is DisplayFrame.LVLH:
        vel = np.einsum("nij,nj->ni", ref.R, ref.nu)
        return ApproachFrames(ref.t, ref.b, ref.R, Rt, ref.force, frame=fr,
                              chaser_vel_m_s=vel, **extra)
    pos = np.einsum("nji,nj->ni", Rt, ref.b)
    Rc = np.einsum("nji,njk->nik", Rt, ref.R)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    return ApproachFrames(ref.t, pos, Rc, eye, ref.force, frame=fr, **extra)


def _solve_geometry(manifest: Mapping[str, Any]) -> dict[str, Any]:
    """Ports, keep-out radius and cone half-angle from a solve manifest's scenario table
    (``[ports.chaser]``, ``[ports.target]``, ``[keep_out] radius_m``, ``[approach_cone]
    half_angle_deg``; equations.md §0 units, degrees converted here)."""
    table = manifest.get("scenario_table") or {}
    out: dict[str, Any] = {}
    ports = table.get("ports") if isinstance(table, Mapping) else None
    if isinstance(ports, Mapping):
        for key, name in (("chaser", "chaser_port"), ("target", "target_port")):
            p = ports.get(key)
            if isinstance(p, Mapping):
                try:
                    out[name] = DockingPort(p["position_m"], p["axis"], p["roll_reference"],
                                            f"{key} port")
                except (ArpoError, KeyError, TypeError, ValueError):
                    pass
    ko = table.get("keep_out") if isinstance(table, Mapping) else None
    if isinstance(ko, Mapping) and _num(ko.get("radius_m")) is not None:
        out["keep_out_radius_m"] = _num(ko.get("radius_m"))
    cone = table.get("approach_cone") if isinstance(table, Mapping) else None
    if isinstance(cone, Mapping) and _num(cone.get("half_angle_deg")) is not None:
        out["cone_half_angle_rad"] = math.radians(float(cone["half_angle_deg"]))
    return out


def load_solve(
    directory: str | os.PathLike[str],
    frame: DisplayFrame | str = DisplayFrame.LVLH,
    target_R_lvlh: Any = None,
) -> ApproachFrames:
    """The approach of an ``arpo solve`` output folder (module docstring), in ``frame``.

    ``target_R_lvlh`` is the target body -> LVLH rotation at each knot of the reference
    ``(N, 3, 3)``; by default it is read from the folder's ``target_attitude.npz`` (the
    target's predicted tumble that ``arpo solve`` writes for docking scenarios).

    The folder is checked against its manifest first
    (:func:`guidance.io.folders.read_solve_manifest`,
    :func:`~guidance.io.folders.check_reference_against_manifest`).

    Raises:
        ExportFormatError: its reference cannot be read, or the target's attitude is not
            available.
        OutputFolderError: the folder is missing, of another kind, the solve failed, or the
            files do not match the manifest.
    """
    d = Path(directory)
    manifest: Mapping[str, Any] = read_solve_manifest(d)
    npz = d / SOLVE_FILES["reference"]
    ref = read_npz(npz)
    check_reference_against_manifest(d, manifest, ref)
    tgt = d / SOLVE_FILES["target"]
    if target_R_lvlh is None and tgt.is_file():
        try:
            with np.load(tgt, allow_pickle=False) as data:
                t_tgt, q_tgt = np.asarray(data["t_s"]), np.asarray(data["q_lvlh_wxyz"])
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ExportFormatError(
                f"{tgt}: not a readable target attitude file (damaged, or no t_s / "
                f"q_lvlh_wxyz arrays); {_RERUN_SOLVE}"
            ) from exc
        if t_tgt.shape != ref.t.shape or np.max(np.abs(t_tgt - ref.t)) > 1e-9:
            raise ExportFormatError(
                f"{tgt}: its time grid does not match {npz.name}'s knots; re-run arpo solve"
            )
        target_R_lvlh = batched.quat_to_rot(q_tgt)
    if target_R_lvlh is None:
        raise ExportFormatError(
            f"{d}: this solve output has no target attitude history ({npz.name} holds the "
            "chaser's reference only), so the tumbling target cannot be drawn; animate a "
            "closed-loop run folder instead"
        )
    geo = _solve_geometry(manifest)
    sc = manifest.get("scenario") or {}
    name = sc.get("name", d.name) if isinstance(sc, Mapping) else d.name
    status = ("verified" if manifest.get("verified") else "") if manifest else ""
    try:
        return frames_from_reference(
            ref, target_R_lvlh, frame, title=f"optimal approach  {name}", status=status,
            chaser_box_m=box_from_ports([geo["chaser_port"]]) if "chaser_port" in geo
            else (1.6, 1.2, 1.2),
            target_box_m=box_from_ports([geo["target_port"]]) if "target_port" in geo
            else (3.0, 3.0, 3.0),
            **geo,
        )
    except ExportFormatError:
        raise
    except ArpoError as exc:
        raise ExportFormatError(f"{d}: the solve output cannot be animated: {exc}") from exc


def load_approach(
    directory: str | os.PathLike[str],
    frame: DisplayFrame | str = DisplayFrame.LVLH,
    allow_incomplete: bool = False,
) -> ApproachFrames:
    """Load ``directory`` with the loader its content calls for: a closed-loop run folder
    (``steps.csv``) with :func:`load_closed_loop`, a solve output (``reference.npz``) with
    :func:`load_solve` (which fails until the solve output records the target's attitude).

    Raises:
        ExportFormatError: the folder is missing or of no known kind.
    """
    d = Path(directory)
    if not d.is_dir():
        raise OutputFolderError(f"{d}: no such folder; give a closed-loop run folder or an "
                                "arpo solve output folder")  # fmt: skip
    kind = folder_kind(d)
    if kind == "closed_loop_run":
        return load_closed_loop(d, frame, allow_incomplete)
    if kind == "solve":
        return load_solve(d, frame)
    if kind is not None:
        raise OutputFolderError(f"{d}: holds the output of {FOLDER_KINDS[kind]}, which has no "
                                "approach to animate; give a closed-loop run folder or an "
                                "arpo solve output folder")  # fmt: skip
    raise ExportFormatError(
        f"{d}: not an approach folder: expected a closed-loop run folder "
        f"({FILES['steps']} + {FILES['manifest']}) or an arpo solve output "
        f"({SOLVE_FILES['reference']} + {SOLVE_FILES['manifest']})"
    )
