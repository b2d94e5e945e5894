"""The inertia-ratio MHE (guidance.navigation.mhe): a spin off the principal axes reveals
the ratios, a spin about a principal axis does not (torque-free Euler equations, thesis
eq. 6)."""

from __future__ import annotations

import numpy as np
from nav_common import MHE_SIGMA, MHE_WINDOW

from guidance.navigation.mhe import InertiaMhe
from guidance.navigation.tumble import noisy_attitudes, torque_free_attitudes

J_TRUE = np.array([600.0, 800.0, 500.0])  # the shipped target, kg m^2
SIGMA = MHE_SIGMA  # rad, the shipped pose sensor's attitude noise (0.3 deg)
WINDOW = MHE_WINDOW


def _samples(om0: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Noisy attitude samples (1 s apart) of the torque-free body, integrated independently
    of the MHE (the project's TumblingTarget ODE, quaternion kinematics, RK4 at 50 ms:
    guidance.navigation.tumble); the true rate at the window's end."""
    q0 = np.array([0.98006658, 0.11920160, 0.0, 0.15893546])
    q, om = torque_free_attitudes(q0, om0, J_TRUE, WINDOW + 1, dt_s=1.0, step_s=0.05)
    return noisy_attitudes(q, SIGMA, np.random.default_rng(seed)), om[-1]


def test_off_principal_spin_reveals_the_inertia_ratios(mhe: InertiaMhe) -> None:
    """The shipped tumble (2.3 deg/s about (0.5, 2, 1), nutating), 40 s of 0.3 deg attitude
    samples, the prior at equal inertias (ratios 1, 1; 100 % log-sigma): the ratios
    J1/J3 = 1.2 and J2/J3 = 1.6 are found within 3 of their reported sigmas and 5 %, the
    sigmas are below the 10 % observability threshold, and the rate at the window's end is
    within 0.03 deg/s of the truth (1.3 % of the tumble). Measured: 1.199, 1.601 (sigma
    2.6 %, 1.7 %), rate error 0.010 deg/s."""
    axis = np.array([0.5, 2.0, 1.0])
    q, om_end = _samples(np.radians(2.3) * axis / np.linalg.norm(axis), seed=1)
    est = mhe.estimate(q)
    truth = J_TRUE[0:2] / J_TRUE[2]
    assert est.observable
    for r, t, s in zip(est.ratios, truth, est.sigma_log_ratios, strict=True):
        assert abs(np.log(r / t)) < max(3.0 * s, 1e-3) and abs(r / t - 1.0) < 0.05
    assert max(est.sigma_log_ratios) < 0.1
    assert np.degrees(np.linalg.norm(est.rate_rad_s - om_end)) < 0.03


def test_principal_axis_spin_is_reported_unobservable(mhe: InertiaMhe) -> None:
    """A spin about the body z principal axis: ``(J Om) x Om = 0`` for every diagonal J, so
    the samples carry no information on the ratios: the MHE says so (log-ratio sigma far
    above 10 %), and still tracks the rate. Measured: sigma 2.3 and 2.0 (the prior's
    1.0 is not counted: the sigma is the window's own information), rate error
    0.011 deg/s."""
    q, om_end = _samples(np.array([0.0, 0.0, np.radians(2.3)]), seed=2)
    est = mhe.estimate(q)
    assert not est.observable
    assert min(est.sigma_log_ratios) > 1.0
    assert np.degrees(np.linalg.norm(est.rate_rad_s - om_end)) < 0.03
