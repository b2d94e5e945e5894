"""Monte-Carlo consistency of the navigation MEKF: NEES and NIS against their chi-square
regions (Bar-Shalom, Li & Kirubarajan 2001, §5.4), the long version of
``tests/guidance/navigation/test_ekf.py::test_monte_carlo_nees_and_nis_are_consistent``.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_navigation.py [--runs 500] [--steps 60]
                                                              [--seed 1000]

Prints the run- and time-averaged NIS (6 dof) with its 95 % region, the time-averaged
N-run NEES (18 dof) with the per-step 95 % region, the fraction of steps inside it, and
the worst run.

Then, in the same run, the estimators against do-mpc's on the same models
(``benchmarks/peers/dompc_nav.py``; ``--no-peers`` skips it, and it is skipped with a note
when do-mpc is not installed): the EKF step (ours: predict and pose update; do-mpc:
``EKF.make_step`` on the same discrete step and pose measurement; the star tracker is left
out of both, see the peer's docstring) and the inertia-ratio
MHE solve (one window per sample, warm-started, both), median and p95 in ms with the
ratios do-mpc / ours, and what each estimated.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from dynamics.rigid_body import RigidBodyParams
from guidance.navigation.config import EstimatorSettings, GyroModel
from guidance.navigation.consistency import ConsistencyCase, monte_carlo, nominal_state
from guidance.navigation.models import NavigationModel


def _case() -> ConsistencyCase:
    x = nominal_state()
    return ConsistencyCase(x, np.array([0.5, 1.0, -0.3, 0.01, -0.005, 0.002]),
                           np.array([0.002, -0.001, 0.003]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--peer-steps", type=int, default=20,
                    help="samples timed in the do-mpc comparison (do-mpc's EKF step takes "
                    "seconds: inv_minor)")
    ap.add_argument("--no-peers", action="store_true", help="skip the do-mpc comparison")
    args = ap.parse_args(argv)
    n = float(np.sqrt(3.986004418e14 / (6378137.0 + 400e3) ** 3))
    model = NavigationModel(n, RigidBodyParams(200.0, np.diag([30.0, 35.0, 25.0])),
                            RigidBodyParams(800.0, np.diag([600.0, 800.0, 500.0])), 2)
    settings = EstimatorSettings(accel_psd_m2_s3=1e-6, target_alpha_psd_rad2_s3=1e-8,
                                 chaser_alpha_psd_rad2_s3=1e-8, n_substeps=2)
    gyro = GyroModel(1e-5, 1e-7)
    t0 = time.perf_counter()
    res = monte_carlo(model, settings, gyro, _case(), args.runs, args.steps, args.seed)
    wall = time.perf_counter() - t0
    lo, hi = res.nis_region()
    print(f"{args.runs} runs x {args.steps} steps in {wall:.1f} s "
          f"({1e3 * wall / (args.runs * args.steps):.2f} ms per run-step)")
    print(f"NIS  (6 dof):  mean {res.nis.mean():.3f}   95 % region [{lo:.3f}, {hi:.3f}]")
    lo, hi = res.nees_region()
    per_run = res.nees.mean(axis=1)
    print(f"NEES (18 dof): mean {res.nees.mean():.3f}   per-step 95 % region [{lo:.3f}, "
          f"{hi:.3f}], {100 * res.nees_fraction_inside():.1f} % of the steps inside; "
          f"worst run mean {per_run.max():.1f} (seed {args.seed + int(per_run.argmax())})")
    if not args.no_peers:
        from peers import dompc_nav

        why = dompc_nav.available()
        if why is not None:
            print(f"do-mpc comparison skipped: {why}")
            return 0
        _ekf_versus_dompc(model, settings, gyro, args.peer_steps, args.seed)
        _mhe_versus_dompc(max(20, args.peer_steps), args.seed)
    return 0


def _stats(times: list[float]) -> tuple[float, float]:
    t = 1e3 * np.asarray(times)
    return float(np.median(t)), float(np.percentile(t, 95))


def _row(name: str, ours: list[float], peer: list[float]) -> None:
    (m0, p0), (m1, p1) = _stats(ours), _stats(peer)
    print(f"{name}: ours median {m0:.3f} ms, p95 {p0:.3f} ms; do-mpc median {m1:.3f} ms, "
          f"p95 {p1:.3f} ms; do-mpc / ours {m1 / m0:.2f} x (median), {p1 / p0:.2f} x (p95)")


def _state_variances(P18: np.ndarray) -> np.ndarray:
    """The 20 per-component variances of the nominal state (do-mpc's additive EKF) with the
    same variance per block as the 18 x 18 error-state ``P18``: a quaternion's scalar and
    vector parts get ``(sigma / 2)^2`` of its rotation-vector block (``q ~ (1, dth / 2)``)."""
    from guidance.navigation.models import DX, X

    out = np.empty(20)
    for name, sl in X.items():
        quat = name in ("q_t", "q_c")
        d = np.diag(P18)[DX["th_" + name[-1]] if quat else DX[name]]
        out[sl] = np.r_[d[0] / 4.0, d / 4.0] if quat else d
    return out


def _ekf_versus_dompc(model: NavigationModel, settings: EstimatorSettings, gyro: GyroModel,
                      steps: int, seed: int) -> None:
    """Both EKFs on one simulated pass of the consistency case (module docstring)."""
    from peers.dompc_nav import dompc_ekf

    from dynamics.batched import quat_exp, quat_log, quat_mul
    from guidance.navigation.ekf import MultiplicativeEkf
    from guidance.navigation.models import X, boxminus

    rng = np.random.default_rng(seed)
    case = _case()
    x_true = np.array(case.x0, dtype=float)
    ekf = MultiplicativeEkf(model, settings, gyro)
    P0 = ekf.initial_covariance()
    ekf.initialize(x_true, P0)
    peer = dompc_ekf(model, x_true, _state_variances(P0))
    Q = np.diag(_state_variances(ekf.process_noise(case.dt)))
    sp, sa = case.pose_sigma_m, case.pose_sigma_rad
    R = np.diag([sp**2] * 3 + [(sa / 2) ** 2] * 4)
    cmd = np.asarray(case.command, dtype=float)
    t_ours: list[float] = []
    t_peer: list[float] = []
    for _ in range(steps):
        g = np.asarray(case.chaser_rate_rad_s) + x_true[X["b_g"]]
        u = np.concatenate([g, cmd])
        x_true = np.asarray(model.step(x_true, u, case.dt)[0]).reshape(-1)
        r, q, _ = model.pose(x_true)
        r_m = np.asarray(r).reshape(-1) + sp * rng.standard_normal(3)
        q_m = quat_mul(np.asarray(q).reshape(-1), quat_exp(sa * rng.standard_normal(3)))
        t0 = time.perf_counter()
        ekf.predict(u, case.dt)
        ekf.update_pose(r_m, q_m, sp, sa)
        t_ours.append(time.perf_counter() - t0)
        y = np.concatenate([r_m, q_m if q_m[0] >= 0 else -q_m])
        t0 = time.perf_counter()
        x_peer = np.asarray(peer.make_step(y.reshape(-1, 1), u.reshape(-1, 1), Q, R)).reshape(-1)
        t_peer.append(time.perf_counter() - t0)
    _row(f"EKF step ({steps} samples, 18-state MEKF vs do-mpc's additive 20-state EKF)",
         t_ours, t_peer)
    e_ours = boxminus(x_true, ekf.x)
    qt = x_peer[X["q_t"]] / np.linalg.norm(x_peer[X["q_t"]])
    qe = quat_mul(qt * np.array([1.0, -1.0, -1.0, -1.0]), x_true[X["q_t"]])
    e_att = float(np.degrees(np.linalg.norm(quat_log(qe if qe[0] >= 0 else -qe))))
    print(f"  final errors: ours position {100 * np.linalg.norm(e_ours[0:3]):.2f} cm, target "
          f"attitude {np.degrees(np.linalg.norm(e_ours[6:9])):.3f} deg; do-mpc position "
          f"{100 * np.linalg.norm(x_peer[0:3] - x_true[0:3]):.2f} cm, target attitude "
          f"{e_att:.3f} deg")


def _mhe_versus_dompc(steps: int, seed: int) -> None:
    """Both inertia-ratio MHEs on the shipped tumble, one window per sample."""
    from peers.dompc_nav import dompc_mhe, mhe_ratios

    from dynamics.batched import log_so3, quat_to_rot
    from guidance.navigation.mhe import InertiaMhe
    from guidance.navigation.tumble import noisy_attitudes, torque_free_attitudes

    window, sigma, prior, prior_sig = 30, 0.005, (1.2346, 1.4615), 0.5  # nominal ratios
    J = np.array([600.0, 800.0, 500.0])
    axis = np.array([0.5, 2.0, 1.0])
    om0 = np.radians(2.3) * axis / np.linalg.norm(axis)
    q_true, _ = torque_free_attitudes(np.array([0.98006658, 0.11920160, 0.0, 0.15893546]),
                                      om0, J, window + steps + 1, dt_s=1.0, step_s=0.05)
    q = noisy_attitudes(q_true, sigma, np.random.default_rng(seed))
    ours = InertiaMhe(window=window, dt=1.0, sigma_rad=sigma, n_substeps=2)
    R0, R1 = quat_to_rot(q[1]), quat_to_rot(q[2])
    peer = dompc_mhe(window, 1.0, sigma, 2, prior, prior_sig,
                     np.concatenate([q[1], log_so3(R0.T @ R1)]))
    t_ours: list[float] = []
    t_peer: list[float] = []
    est = None
    om_guess = log_so3(R0.T @ R1)
    for j in range(window):  # do-mpc's initial guess: the measured attitudes, that rate
        peer.opt_x_num["_x", j, -1] = np.concatenate([q[1 + j], om_guess])
    peer.opt_x_num["_x", window, -1] = np.concatenate([q[window], om_guess])
    for k in range(window, window + steps + 1):
        peer.window_samples = q[k - window + 1:k + 1]  # its n_horizon newest samples
        t0 = time.perf_counter()
        peer.make_step(q[k].reshape(-1, 1))
        if k > window:
            t_peer.append(time.perf_counter() - t0)
        qw = q[k - window:k + 1]
        t0 = time.perf_counter()
        if est is None:
            est = ours.estimate(qw, prior, prior_sig)
        else:
            guess = ours.shifted_guess(est, q[k - window - 1:k], qw, 1)
            est = ours.estimate(qw, prior, prior_sig, guess=guess, lam_x=est.lam_x)
        if k > window:
            t_ours.append(time.perf_counter() - t0)
    _row(f"MHE solve ({len(t_ours)} windows of {window} intervals, warm-started; ours: 8 "
         "variables single shooting, do-mpc: multiple shooting)", t_ours, t_peer)
    if est is not None:
        r1 = mhe_ratios(peer)
        print(f"  ratios (truth 1.2, 1.6): ours {est.ratios[0]:.4f}, {est.ratios[1]:.4f} "
              f"({est.iterations} iterations last); do-mpc {r1[0]:.4f}, {r1[1]:.4f}")


if __name__ == "__main__":
    sys.exit(main())
