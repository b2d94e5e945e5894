"""The ``arpo simulate`` job: a chaser and a tumbling target propagated about the Earth.

Both bodies are thesis-form 6-DOF rigid bodies (thesis eqs. 1-6) under two-body + J2
gravity with the full-body second-order potential, so the gravity-gradient moment couples
their attitude to the orbit (equations.md §3). They are propagated in inertial space with
CVODES; the chaser's motion is then expressed in the target's LVLH frame and compared with
the Clohessy-Wiltshire prediction from the same initial relative state (equations.md §4).
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dynamics.cw import ClohessyWiltshire
from dynamics.frames import inertial_to_lvlh, lvlh_rotation, lvlh_to_inertial
from dynamics.gravity import EARTH, GravityModel
from dynamics.hints import Arr
from dynamics.integrators import propagate
from dynamics.orbits import OrbitElements, elements_to_cartesian
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams, TumblingTarget
from dynamics.validation import check_positive
from guidance.io.atomic import atomic_open, atomic_path


@dataclass(frozen=True)
class SimulateConfig:
    """Settings of the simulate job (SI units).

    Attributes:
        duration_s: simulated time [s].
        step_s: output sample interval [s].
        altitude_m: altitude of the target's circular orbit above the equatorial radius [m].
        inclination_rad: orbit inclination [rad].
        tumble_rate_rad_s: magnitude of the target's initial body rate [rad/s].
        rel_position_lvlh_m: chaser position relative to the target, LVLH [m].
        chaser_mass_kg, target_mass_kg: masses [kg].
        chaser_inertia_kgm2, target_inertia_kgm2: principal moments [kg m^2].
    """

    duration_s: float = 5700.0
    step_s: float = 5.0
    altitude_m: float = 500e3
    inclination_rad: float = math.radians(51.6)
    tumble_rate_rad_s: float = math.radians(3.0)
    rel_position_lvlh_m: tuple[float, float, float] = (20.0, -100.0, 10.0)
    chaser_mass_kg: float = 150.0
    chaser_inertia_kgm2: tuple[float, float, float] = (12.0, 15.0, 18.0)
    target_mass_kg: float = 800.0
    target_inertia_kgm2: tuple[float, float, float] = (300.0, 450.0, 600.0)

    def __post_init__(self) -> None:
        check_positive(self.duration_s, "duration_s", "s")
        check_positive(self.step_s, "step_s", "s")
        check_positive(self.altitude_m, "altitude_m", "m")
        check_positive(self.tumble_rate_rad_s, "tumble_rate_rad_s", "rad/s")


@dataclass(frozen=True)
class SimulateResult:
    """Trajectories of the simulate job.

    Attributes:
        t: sample times [s].
        x_chaser, x_target: thesis-form quaternion states ``[b, q_wxyz, nu, Om]`` (inertial
            position, body velocities), one row per sample.
        rho_lvlh, rho_dot_lvlh: chaser relative position [m] / velocity [m/s] in the
            target's LVLH frame.
        rho_cw: the Clohessy-Wiltshire prediction of ``rho_lvlh`` [m].
        energy_rel_err: relative change of each body's total energy (kinetic + potential)
            since ``t[0]``, columns (chaser, target).
        hz_rel_err: relative change of each body's inertial angular momentum about the
            Earth's spin axis (conserved under J2), columns (chaser, target).
    """

    t: Arr
    x_chaser: Arr
    x_target: Arr
    rho_lvlh: Arr
    rho_dot_lvlh: Arr
    rho_cw: Arr
    energy_rel_err: Arr
    hz_rel_err: Arr


def simulate(cfg: SimulateConfig) -> SimulateResult:
    """Propagate the chaser and the target of ``cfg`` and express the result in LVLH."""
    radius = EARTH.radius + cfg.altitude_m
    el = OrbitElements(a=radius, e=0.0, i=cfg.inclination_rad, raan=0.0, argp=0.0, nu=0.0)
    r_t, v_t = elements_to_cartesian(el, EARTH.mu)
    n = EARTH.mean_motion(radius)
    gravity = GravityModel.FULL_BODY_J2
    chaser = RigidBody6DOF(
        RigidBodyParams(cfg.chaser_mass_kg, cfg.chaser_inertia_kgm2, "chaser"),
        gravity=gravity,
        disturbance=False,
    )
    target = TumblingTarget(
        RigidBodyParams(cfg.target_mass_kg, cfg.target_inertia_kgm2, "target"),
        gravity=gravity,
        disturbance=False,
    )
    # Drift-free CW initial condition (vy = -2 n x): a safety ellipse about the target.
    rho0 = np.asarray(cfg.rel_position_lvlh_m, dtype=float)
    rho_dot0 = np.array([0.0, -2.0 * n * rho0[0], 0.0])
    r_c, v_c = lvlh_to_inertial(r_t, v_t, rho0, rho_dot0)
    C = lvlh_rotation(r_t, v_t)
    # Chaser starts LVLH-aligned and rotating with the frame; the target tumbles.
    om_lvlh = np.array([0.0, 0.0, n])
    axis = np.array([1.0, -2.0, 3.0]) / math.sqrt(14.0)
    xc0 = chaser.state_from(r_c, R=C, nu=C.T @ v_c, Om=om_lvlh)
    xt0 = target.state_from(r_t, R=C, nu=C.T @ v_t, Om=cfg.tumble_rate_rad_s * axis)

    t_grid = np.arange(0.0, cfg.duration_s + 0.5 * cfg.step_s, cfg.step_s, dtype=np.float64)
    _, Xc = propagate(chaser.ode(), xc0, t_grid, u=np.zeros(6), abstol=1e-9, reltol=1e-12)
    _, Xt = propagate(target.ode(), xt0, t_grid, abstol=1e-9, reltol=1e-12)

    rho = np.empty((t_grid.size, 3))
    rho_dot = np.empty((t_grid.size, 3))
    for k in range(t_grid.size):
        sc, st = chaser.unpack(Xc[k]), target.unpack(Xt[k])
        rho[k], rho_dot[k] = inertial_to_lvlh(st.b, st.R @ st.nu, sc.b, sc.R @ sc.nu)
    cw = ClohessyWiltshire(n=n)
    x0_rel = np.concatenate([rho0, rho_dot0])
    rho_cw = np.array([(cw.stm(t) @ x0_rel)[:3] for t in t_grid])

    def invariants(model: RigidBody6DOF, X: Arr) -> tuple[Arr, Arr]:
        E = np.array(model.energy().map(X.shape[0])(X.T)[0]).reshape(-1)
        H = np.array(model.inertial_angular_momentum().map(X.shape[0])(X.T))[2]
        return np.abs(E / E[0] - 1.0), np.abs(H / H[0] - 1.0)

    e_c, h_c = invariants(chaser, Xc)
    e_t, h_t = invariants(target, Xt)
    return SimulateResult(
        t=t_grid,
        x_chaser=Xc,
        x_target=Xt,
        rho_lvlh=rho,
        rho_dot_lvlh=rho_dot,
        rho_cw=rho_cw,
        energy_rel_err=np.column_stack([e_c, e_t]),
        hz_rel_err=np.column_stack([h_c, h_t]),
    )


def write_outputs(res: SimulateResult, out: Path) -> list[Path]:
    """Write ``trajectory.npz`` and ``relative_lvlh.csv`` atomically; return the paths."""
    npz = out / "trajectory.npz"
    with atomic_path(npz) as tmp:
        np.savez(
            tmp,
            t_s=res.t,
            x_chaser=res.x_chaser,
            x_target=res.x_target,
            rho_lvlh_m=res.rho_lvlh,
            rho_dot_lvlh_m_s=res.rho_dot_lvlh,
            rho_cw_m=res.rho_cw,
            energy_rel_err=res.energy_rel_err,
            hz_rel_err=res.hz_rel_err,
        )
    csv_path = out / "relative_lvlh.csv"
    header = ["t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"]
    header += ["target_q_w", "target_q_x", "target_q_y", "target_q_z"]
    header += ["target_Om_x_rad_s", "target_Om_y_rad_s", "target_Om_z_rad_s"]
    with atomic_open(csv_path, "w") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k in range(res.t.size):
            q = res.x_target[k, 3:7]
            row = [res.t[k], *res.rho_lvlh[k], *res.rho_dot_lvlh[k], *q, *res.x_target[k, 10:13]]
            w.writerow([f"{v:.10g}" for v in row])
    return [npz, csv_path]


def write_plots(res: SimulateResult, out: Path) -> list[Path]:
    """Plot the LVLH relative motion, the target's tumble and the conservation errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*res.rho_lvlh.T, label="truth (J2 + full-body gravity)")
    ax.plot(*res.rho_cw.T, "--", label="Clohessy-Wiltshire")
    ax.scatter([0], [0], [0], color="k", marker="*", s=80, label="target")
    ax.set_xlabel("x radial [m]")
    ax.set_ylabel("y along-track [m]")
    ax.set_zlabel("z normal [m]")
    ax.set_title("Chaser in the target's LVLH frame")
    ax.legend(loc="upper left", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    err = np.linalg.norm(res.rho_lvlh - res.rho_cw, axis=1)
    ax2.plot(res.t / 60.0, err)
    ax2.set_xlabel("time [min]")
    ax2.set_ylabel("|truth - CW| [m]")
    ax2.set_title("Departure from the linear model")
    ax2.grid(True)
    fig.tight_layout()
    paths.append(_save(fig, out / "relative_motion.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    om = np.degrees(res.x_target[:, 10:13])
    for i, c in enumerate("xyz"):
        axes[0].plot(res.t / 60.0, om[:, i], label=f"Om_{c}")
    axes[0].set_ylabel("target body rate [deg/s]")
    axes[0].legend()
    axes[0].grid(True)
    for j, name in enumerate(("chaser", "target")):
        axes[1].semilogy(res.t[1:] / 60.0, res.energy_rel_err[1:, j] + 1e-18, label=f"{name} E")
        axes[1].semilogy(res.t[1:] / 60.0, res.hz_rel_err[1:, j] + 1e-18, ":", label=f"{name} H_z")
    axes[1].set_ylabel("relative change")
    axes[1].set_xlabel("time [min]")
    axes[1].legend(fontsize=8)
    axes[1].grid(True)
    axes[0].set_title("Target tumble and conserved quantities (CVODES)")
    fig.tight_layout()
    paths.append(_save(fig, out / "tumble_and_invariants.png"))
    plt.close("all")
    return paths


def _save(fig: object, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)  # type: ignore[attr-defined]
    return path


def run_simulate(cfg: SimulateConfig, out: str | Path, plots: bool = True) -> SimulateResult:
    """Run the job, print one progress line per phase and write the files into ``out``."""
    out_dir = Path(out)
    t0 = time.perf_counter()
    print(f"[simulate] propagating {cfg.duration_s:.0f} s (CVODES) ...", flush=True)
    res = simulate(cfg)
    print(f"[simulate] propagated in {time.perf_counter() - t0:.1f} s", flush=True)
    files = write_outputs(res, out_dir)
    if plots:
        files += write_plots(res, out_dir)
    dev = float(np.max(np.linalg.norm(res.rho_lvlh - res.rho_cw, axis=1)))
    print(
        f"[simulate] final range {np.linalg.norm(res.rho_lvlh[-1]):.1f} m, max |truth - CW| "
        f"{dev:.2f} m, max energy drift {res.energy_rel_err.max():.1e}",
        flush=True,
    )
    for f in files:
        print(f"[simulate] wrote {f}")
    return res
