"""The docking NMPC's NLP over one mapped stage (ocp.rhc.mapped_nlp) against the flat SX NLP
of ocp.rhc.gauss_newton.build_nlp: the same values, and derivatives assembled from the stage
blocks equal to CasADi's AD of the whole flat graph (gradient, constraint Jacobian, exact
Hessian of the Lagrangian: it is block diagonal because the next state enters each stage
linearly, Betts 2010 sec. 4.6); IPOPT on both reaches the same optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.problems.docking.nmpc import DockingNmpc, NmpcConfig, NmpcGoal, NmpcMode
from ocp.problems.docking.nmpc_stage import CHASER_SLICE
from ocp.rhc.mapped_nlp import build_mapped_nlp
from tests.ocp.problems.test_nmpc import ACT, CONS, MODEL, _x0


def test_mapped_nlp_equals_the_flat_nlp_and_its_derivatives() -> None:
    N = 8
    nmpc = DockingNmpc(MODEL, ACT, CONS, NmpcConfig(N=N, mode=NmpcMode.RTI))
    lay = nmpc.layout
    x = _x0((3.0, -12.0, 2.0))
    sol = nmpc.initialize(x, NmpcGoal.constant(N, 6.0, keep_out=True, cone=True))
    assert sol.success
    plan, P = nmpc._plan, nmpc._P
    assert plan is not None and P is not None
    rng = np.random.default_rng(1)
    w = plan.w + 0.01 * rng.standard_normal(lay.nw)  # away from the optimum
    lam = rng.standard_normal(lay.ng)
    flat = nmpc.nlp
    sw, sp = flat["x"], flat["p"]
    lf, lg = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", lay.ng)
    L = lf * flat["f"] + ca.dot(lg, flat["g"])
    ref = ca.Function("ref", [sw, sp, lf, lg], [
        flat["f"], flat["g"], ca.gradient(flat["f"], sw), ca.jacobian(flat["g"], sw),
        ca.triu(ca.hessian(L, sw)[0])])  # fmt: skip
    f_r, g_r, d_r, J_r, H_r = (np.asarray(ca.DM(v).full()) for v in ref(w, P, 0.7, lam))
    mapped, opts = build_mapped_nlp(nmpc.sf, lay)
    f_m, d_m = (np.asarray(ca.DM(v).full()) for v in opts["grad_f"](w, P))
    g_m, J_m = (np.asarray(ca.DM(v).full()) for v in opts["jac_g"](w, P))
    H_m = np.asarray(ca.DM(opts["hess_lag"](w, P, 0.7, lam)).full())
    assert np.isclose(f_m.item(), f_r.item(), rtol=1e-13)
    assert np.allclose(g_m, g_r, rtol=1e-13, atol=1e-12)
    assert np.allclose(d_m, d_r, rtol=1e-12, atol=1e-10)
    assert np.allclose(J_m, J_r, rtol=1e-12, atol=1e-12)
    assert np.allclose(H_m, H_r, rtol=1e-12, atol=1e-9)
    assert np.abs(H_r).max() > 1.0 and np.count_nonzero(J_r) > lay.ng  # not trivially zero
    # IPOPT from the same start on both NLPs: the same optimum
    lbx, ubx = lay.bounds_x0(nmpc.bounds.lbx, nmpc.bounds.ubx, x[CHASER_SLICE])
    b = nmpc.bounds
    args = {"x0": w, "p": P, "lbx": lbx, "ubx": ubx, "lbg": b.lbg, "ubg": b.ubg}
    ipopt = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-9}
    s_flat = ca.nlpsol("flat", "ipopt", flat, ipopt)(**args)
    s_map = ca.nlpsol("mapped", "ipopt", mapped, {**ipopt, **opts})(**args)
    assert np.allclose(np.asarray(s_map["x"]), np.asarray(s_flat["x"]), atol=1e-6)
    assert np.isclose(float(s_map["f"]), float(s_flat["f"]), rtol=1e-9)
