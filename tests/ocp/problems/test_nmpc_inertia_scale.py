"""The docking NMPC's target model with a rescaled inertia (ocp.problems.docking.nmpc_stage):
the input of the tumble prediction that a navigation estimate of the inertia ratios sets."""

from __future__ import annotations

import casadi as ca
import numpy as np

from dynamics.rigid_body import RigidBodyParams
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_stage import _scaled_target_ode, _target_ode

CHASER = RigidBodyParams(200.0, (30.0, 35.0, 25.0), "chaser")
PORT_C = (np.array([0.8, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
PORT_T = (np.array([0.0, 1.5, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))


def _model(J: np.ndarray) -> DockingModel:
    """A 400 km circular orbit, the target's gravity-gradient moment on."""
    return DockingModel(6378137.0 + 400e3, 0.0, 3.986004418e14, CHASER,
                        RigidBodyParams(800.0, J, "target"), PORT_C, PORT_T,
                        target_gravity_gradient=True)  # fmt: skip


def test_scaled_target_ode_is_the_model_with_the_rescaled_inertia() -> None:
    """For a target inertia with products of inertia and its gravity-gradient moment on:
    at ``s = 1`` the scaled ODE is the model's to the last bit; at ``s`` it equals the
    model built with ``D J D``, ``D = diag(sqrt(s))`` (Euler's equations, thesis eq. 6,
    and the MacCullagh moment, equations.md §3, with that inertia), and differs from the
    unscaled one."""
    J0 = np.array([[600.0, 20.0, 0.0], [20.0, 800.0, -10.0], [0.0, -10.0, 500.0]])
    model = _model(J0)
    xt = np.array([0.98, 0.1, 0.05, 0.15, 0.01, 0.03, -0.02])
    xt[0:4] /= np.linalg.norm(xt[0:4])
    none = ca.DM(0, 1)
    scaled = _scaled_target_ode(model)
    base = np.asarray(_target_ode(model)(xt, none, none)).ravel()
    assert np.array_equal(np.asarray(scaled(xt, none, np.ones(3))).ravel(), base)
    s = np.array([1.2, 0.8, 1.0])
    d = np.sqrt(s)
    want = np.asarray(_target_ode(_model(d[:, None] * J0 * d))(xt, none, none)).ravel()
    got = np.asarray(scaled(xt, none, s)).ravel()
    assert np.allclose(got, want, rtol=1e-12, atol=1e-18)
    assert np.max(np.abs(got[4:7] - base[4:7])) > 1e-2 * np.max(np.abs(base[4:7]))
