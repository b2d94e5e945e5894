"""A cheap, real closed-loop run function for campaigns: PD regulation of a rigid body.

A chaser (thesis-form 6-DOF rigid body, thesis eqs. 1-6 without gravity, quaternion
attitude; equations.md §2) starts off the origin with an attitude error and a tumble rate
and is driven to rest at the origin with identity attitude by a sample-and-hold PD law on
noisy measurements, propagated with CVODES (``dynamics.integrators.propagate``):

    a_cmd = -k wn_t^2 b - 2 zeta wn_t v              (inertial; v = R nu)
    phi_c = sat_F( m R^T a_cmd )                     (body frame, |phi_c| <= force_max_N)
    tau_c = sat_T( -(J Om) x Om - J (k wn_a^2 2 sgn(q_w) q_v + 2 zeta wn_a Om) )

with ``k = controller.kp_scale`` and ``sat_T`` clipping each axis to ``torque_max_Nm``.
Near the goal each loop is a damped oscillator (natural frequency ``sqrt(k) wn``, damping
``zeta / sqrt(k)``), so the errors decay like ``exp(-zeta wn t)``; a run succeeds when the
terminal position and attitude errors are within tolerance at ``t_final_s``.

This is the test and benchmark job of the campaign machinery (about 0.1-0.3 s a run) and a
template for real run functions: a frozen dataclass (picklable) holding the nominal
configuration, building every CasADi object inside ``__call__``. ``python -m
guidance.apps.campaign.demo --out DIR --runs N`` runs a demo campaign (used by the kill/resume
test).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.attitude import Attitude
from dynamics.errors import SolverError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.integrators import propagate
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.apps.campaign.dispersion import CampaignSpec, RunParams, Scalar, apply_overrides
from guidance.apps.campaign.executor import RunResult

__all__ = ["DEMO_NOMINAL", "PDRegulationRun", "demo_spec", "main"]


#: Nominal configuration; dispersion and sweep keys are dotted paths into it.
DEMO_NOMINAL: dict[str, Any] = {
    "chaser": {"mass_kg": 100.0, "inertia_kgm2": [10.0, 12.0, 14.0], "inertia_scale": 1.0},
    "initial": {
        "position_m": 2.0,
        "speed_m_s": 0.05,
        "attitude_error_deg": 30.0,
        "rate_deg_s": 2.0,
    },
    "sensors": {"position_noise_m": 0.002, "attitude_noise_deg": 0.05, "rate_noise_deg_s": 0.01},
    "controller": {"kp_scale": 1.0, "wn_trans_rad_s": 0.2, "wn_att_rad_s": 0.4, "zeta": 0.9},
    "thrusters": {"force_max_N": 5.0, "torque_max_Nm": 1.0},
    "tolerance": {"position_m": 0.05, "attitude_deg": 1.0},
}


def _unit(rng: np.random.Generator) -> Arr:
    v = rng.normal(size=3)
    return np.asarray(v / np.linalg.norm(v), dtype=float)


def _qmul(p: Arr, q: Arr) -> Arr:
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return np.concatenate(([pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)))


def _q_axis_angle(axis: Arr, angle: float) -> Arr:
    return np.concatenate(([math.cos(angle / 2.0)], math.sin(angle / 2.0) * axis))


def _rot(q: Arr) -> Arr:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _angle_deg(q: Arr) -> float:
    return math.degrees(2.0 * math.acos(min(1.0, abs(float(q[0]) / float(np.linalg.norm(q))))))


@dataclass(frozen=True)
class PDRegulationRun:
    """Run function: PD regulation of a dispersed rigid body (module docstring).

    Attributes:
        nominal: nominal configuration (``DEMO_NOMINAL`` layout); ``RunParams.values``
            override its dotted paths.
        t_final_s: simulated time [s].
        dt_s: control sample interval [s].
        fail_when: ``((key, value), ...)``: the run raises ``SolverError`` on purpose when
            every listed parameter has the listed value (to test failure handling).
    """

    nominal: Mapping[str, Any] = field(default_factory=lambda: DEMO_NOMINAL)
    t_final_s: float = 40.0
    dt_s: float = 0.5
    fail_when: tuple[tuple[str, Scalar], ...] = ()

    def __call__(self, params: RunParams) -> RunResult:
        """Simulate run ``params`` and return its metrics and log."""
        if self.fail_when and all(params.get(k) == v for k, v in self.fail_when):
            raise SolverError(f"injected failure at {dict(self.fail_when)} (run {params.run})")
        cfg = apply_overrides(self.nominal, params.values)
        ch, ini, sen = cfg["chaser"], cfg["initial"], cfg["sensors"]
        ctl, thr, tol = cfg["controller"], cfg["thrusters"], cfg["tolerance"]
        m = float(ch["mass_kg"])
        J = np.diag(np.asarray(ch["inertia_kgm2"], dtype=float) * float(ch["inertia_scale"]))
        body = RigidBody6DOF(
            RigidBodyParams(m, J, "chaser"),
            attitude=Attitude.QUATERNION,
            gravity=GravityModel.NONE,
            controlled=True,
            disturbance=False,
        )
        ode = body.ode()

        init = params.rng("initial")
        b0 = float(ini["position_m"]) * _unit(init)
        nu0 = float(ini["speed_m_s"]) * _unit(init)
        q0 = _q_axis_angle(_unit(init), math.radians(float(ini["attitude_error_deg"])))
        Om0 = math.radians(float(ini["rate_deg_s"])) * _unit(init)
        x0 = np.concatenate((b0, q0, nu0, Om0))

        noise = params.rng("noise")
        sig_b = float(sen["position_noise_m"])
        sig_q = math.radians(float(sen["attitude_noise_deg"]))
        sig_w = math.radians(float(sen["rate_noise_deg_s"]))
        k = float(ctl["kp_scale"])
        wt, wa, zeta = float(ctl["wn_trans_rad_s"]), float(ctl["wn_att_rad_s"]), float(ctl["zeta"])
        fmax, tmax = float(thr["force_max_N"]), float(thr["torque_max_Nm"])
        log_u: list[Arr] = []

        def law(t: float, x: Arr) -> Arr:
            b, q, nu, Om = x[0:3], x[3:7], x[7:10], x[10:13]
            b_m = b + sig_b * noise.normal(size=3)
            q_m = _qmul(q, _q_axis_angle(_unit(noise), sig_q * abs(noise.normal())))
            Om_m = Om + sig_w * noise.normal(size=3)
            R = _rot(q_m)
            a_cmd = -k * wt**2 * b_m - 2.0 * zeta * wt * (R @ nu)
            F = m * (R.T @ a_cmd)
            nF = float(np.linalg.norm(F))
            if nF > fmax:
                F *= fmax / nF
            qv = q_m[1:] * (1.0 if q_m[0] >= 0.0 else -1.0)
            tau = -np.cross(J @ Om_m, Om_m) - J @ (k * wa**2 * 2.0 * qv + 2.0 * zeta * wa * Om_m)
            tau = np.clip(tau, -tmax, tmax)
            u = np.concatenate((F, tau))
            log_u.append(u)
            return u

        t_grid = np.arange(0.0, self.t_final_s + 0.5 * self.dt_s, self.dt_s)
        t, X = propagate(ode, x0, t_grid, u=law, abstol=1e-8, reltol=1e-8)
        U = np.asarray(log_u)

        pos_err = np.linalg.norm(X[:, 0:3], axis=1)
        att_err = np.array([_angle_deg(q) for q in X[:, 3:7]])
        inside = (pos_err <= float(tol["position_m"])) & (att_err <= float(tol["attitude_deg"]))
        success = bool(inside[-1])
        if success:
            outside = np.flatnonzero(~inside)
            t_dock = float(t[outside[-1] + 1]) if outside.size else 0.0
        else:
            t_dock = math.nan
        v_end = _rot(X[-1, 3:7]) @ X[-1, 7:10]
        metrics = {
            "delta_v_m_s": float(np.sum(np.linalg.norm(U[:, :3], axis=1)) * self.dt_s / m),
            "time_to_dock_s": t_dock,
            "terminal_position_error_m": float(pos_err[-1]),
            "terminal_velocity_error_m_s": float(np.linalg.norm(v_end)),
            "terminal_attitude_error_deg": float(att_err[-1]),
            "terminal_rate_error_deg_s": math.degrees(float(np.linalg.norm(X[-1, 10:13]))),
            "torque_impulse_Nms": float(np.sum(np.linalg.norm(U[:, 3:], axis=1)) * self.dt_s),
            "force_saturated_steps": int(np.sum(np.linalg.norm(U[:, :3], axis=1) >= fmax * 0.999)),
        }
        return RunResult(success, metrics, {"t": t, "x": X, "u": U})


def demo_spec(seed: int = 7, sweep: Mapping[str, Sequence[Scalar]] | None = None) -> CampaignSpec:
    """A demo dispersion: mass, inertia scale, initial attitude error and rate, noise."""
    return CampaignSpec(
        seed=seed,
        name="pd-regulation-demo",
        parameters={
            "chaser.mass_kg": {"dist": "uniform", "low": 80.0, "high": 120.0},
            "chaser.inertia_scale": {"dist": "normal", "mean": 1.0, "std": 0.1, "low": 0.7},
            "initial.attitude_error_deg": {"dist": "uniform", "low": 5.0, "high": 90.0},
            "initial.rate_deg_s": {
                "dist": "normal",
                "mean": 2.0,
                "std": 1.0,
                "low": 0.0,
                "truncate": "clip",
            },
            "sensors.position_noise_m": {"dist": "normal", "mean": 0.002, "std": 0.001, "low": 0.0},
            "sensors.attitude_noise_deg": 0.05,
        },
        sweep=dict(sweep or {}),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m guidance.apps.campaign.demo --out DIR --runs N [--workers K] [--dask-local]
    [--sweep-kp 0.5,1,2] [--fail-kp 2]``: run the demo campaign and print its summary."""
    from guidance.apps.campaign.runner import run_campaign

    ap = argparse.ArgumentParser(prog="python -m guidance.apps.campaign.demo")
    ap.add_argument("--out", required=True)
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--dask-local", action="store_true")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--sweep-kp", default="", help="comma-separated controller.kp_scale values")
    ap.add_argument("--fail-kp", type=float, default=None, help="kp_scale value that raises")
    ap.add_argument("--t-final", type=float, default=40.0)
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    sweep = {}
    if args.sweep_kp:
        sweep["controller.kp_scale"] = [float(v) for v in args.sweep_kp.split(",")]
    fail = (("controller.kp_scale", args.fail_kp),) if args.fail_kp is not None else ()
    summary = run_campaign(
        demo_spec(args.seed, sweep),
        PDRegulationRun(t_final_s=args.t_final, fail_when=fail),
        args.out,
        args.runs,
        workers=args.workers,
        dask_local=args.dask_local,
        plots=not args.no_plots,
    )
    print(summary.format())
    return 0


if __name__ == "__main__":  # pragma: no cover - exercised through a subprocess in the tests
    # run the importable module's main, so the run function pickles (and is identified in
    # the manifest) as guidance.apps.campaign.demo.PDRegulationRun, not __main__.PDRegulationRun
    from guidance.apps.campaign.demo import main as _main

    raise SystemExit(_main())
