"""The navigation filter's models (guidance.navigation.models): the AD Jacobians are the
derivatives of the discrete step, and the step is the physics it cites."""

from __future__ import annotations

import numpy as np
from nav_common import CHASER, N_400KM, TARGET, tumbling_state

from dynamics.batched import quat_to_rot
from dynamics.cw import ClohessyWiltshire
from guidance.navigation.models import DX, NavigationModel, X, boxminus, boxplus

U = np.array([1e-4, -2e-4, 3e-4, 1.0, -2.0, 0.5, 0.05, -0.02, 0.01])


def _fd_phi(model: NavigationModel, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Central differences of ``F(x ⊞ dx) ⊟ F(x)``: an independent check of the AD matrix."""
    x_next = np.asarray(model.step(x, u, dt)[0]).ravel()
    out = np.zeros((18, 18))
    h = 1e-6
    for i in range(18):
        d = np.zeros(18)
        d[i] = h
        xp = np.asarray(model.step(boxplus(x, d), u, dt)[0]).ravel()
        xm = np.asarray(model.step(boxplus(x, -d), u, dt)[0]).ravel()
        out[:, i] = (boxminus(xp, x_next) - boxminus(xm, x_next)) / (2 * h)
    return out


def test_transition_matrix_is_the_derivative_of_the_step(model: NavigationModel) -> None:
    """Phi from automatic differentiation equals central differences of the discrete step
    on the error-state manifold (``⊞``/``⊟`` with body-frame rotation vectors, Markley 2003)
    to 1e-6, thrusting and torquing, with the tumble off the principal axes."""
    x = tumbling_state()
    phi = np.asarray(model.step(x, U, 1.0)[1])
    assert np.allclose(phi, _fd_phi(model, x, U, 1.0), atol=1e-6)


def test_translation_block_is_the_cw_state_transition_matrix(model: NavigationModel) -> None:
    """Without thrust the (rho, v) block of Phi is the closed-form Clohessy-Wiltshire STM
    (equations.md §4) to the RK4 accuracy of two substeps over 1 s (n dt ~ 1e-3), and the
    thrust enters as R(q_c) phi / m: v changes by R(q_c) phi dt / m."""
    x = tumbling_state()
    u0 = np.zeros(9)
    x_next, phi = model.step(x, u0, 1.0)
    stm = ClohessyWiltshire(N_400KM).stm(1.0)
    assert np.allclose(np.asarray(phi)[0:6, 0:6], stm, atol=1e-10)
    assert np.allclose(np.asarray(x_next).ravel()[0:6], stm @ x[0:6], atol=1e-9)
    u = np.zeros(9)
    u[3:6] = [2.0, 0.0, 0.0]
    dx = np.asarray(model.step(x, u, 1.0)[0]).ravel()[0:6] - np.asarray(x_next).ravel()[0:6]
    # constant LVLH acceleration through the CW input response; the thrust direction turns
    # in LVLH during the step (inertially ~fixed chaser: -n about z, n dt ~ 1.1e-3 rad),
    # so it is held to ~1e-3 relative
    a = quat_to_rot(x[X["q_c"]]) @ u[3:6] / CHASER.mass_kg
    expected = ClohessyWiltshire(N_400KM).input_response(1.0) @ a
    assert np.allclose(dx, expected, atol=1e-3 * np.linalg.norm(a))
    assert not np.allclose(dx, expected, atol=1e-5 * np.linalg.norm(a))  # the turn is seen


def test_target_step_conserves_energy_and_angular_momentum(model: NavigationModel) -> None:
    """Torque-free Euler equations (thesis eq. 6 with no moment): over 300 one-second steps
    the target's rotational energy 1/2 Om^T J Om and |J Om| are conserved to RK4 accuracy,
    and the inertial angular momentum direction too (LVLH rotates at n about z: the
    momentum seen in LVLH turns at -n about z)."""
    x = tumbling_state()
    J = TARGET.inertia_kgm2
    Om0 = x[X["Om_t"]]
    h_l0 = quat_to_rot(x[X["q_t"]]) @ (J @ Om0)
    for _ in range(300):
        x = np.asarray(model.step(x, np.zeros(9), 1.0)[0]).ravel()
    Om = x[X["Om_t"]]
    assert abs(Om @ J @ Om / (Om0 @ J @ Om0) - 1.0) < 1e-7
    assert abs(np.linalg.norm(J @ Om) / np.linalg.norm(J @ Om0) - 1.0) < 1e-7
    h_l = quat_to_rot(x[X["q_t"]]) @ (J @ Om)
    c, s = np.cos(-N_400KM * 300.0), np.sin(-N_400KM * 300.0)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(h_l, Rz @ h_l0, rtol=0, atol=1e-6 * np.linalg.norm(h_l0))


def test_measurement_jacobians_are_derivatives(model: NavigationModel) -> None:
    """The pose, range-bearing and star-tracker Jacobians (AD) equal central differences of
    the predicted measurement under ``x ⊞ dx``."""
    from dynamics.batched import quat_conj, quat_log, quat_mul

    x = tumbling_state()
    r0, q0, H = model.pose(x)
    z0, Hrb = model.range_bearing(x)
    Hs = np.asarray(model.star(x))
    h = 1e-6
    for i in range(18):
        d = np.zeros(18)
        d[i] = h
        cols = []
        for sgn in (1.0, -1.0):
            xp = boxplus(x, sgn * d)
            r, q, _ = model.pose(xp)
            z, _ = model.range_bearing(xp)
            cols.append((np.concatenate([np.asarray(r).ravel(),
                                         quat_log(quat_mul(quat_conj(np.asarray(q0).ravel()),
                                                           np.asarray(q).ravel()))]),
                         np.asarray(z).ravel(),
                         quat_log(quat_mul(quat_conj(x[X["q_c"]]), xp[X["q_c"]]))))
        fd = [(a - b) / (2 * h) for a, b in zip(cols[0], cols[1], strict=True)]
        assert np.allclose(np.asarray(H)[:, i], fd[0], atol=1e-6)
        assert np.allclose(np.asarray(Hrb)[:, i], fd[1], atol=1e-6)
        assert np.allclose(Hs[:, i], fd[2], atol=1e-6)
    # the star tracker sees exactly the chaser attitude error
    assert np.allclose(Hs[:, DX["th_c"]], np.eye(3), atol=1e-12)
    assert np.allclose(np.asarray(r0).ravel(), -quat_to_rot(x[X["q_c"]]).T @ x[X["rho"]])
