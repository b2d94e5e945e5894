"""The stage-wise NLP (ocp.stages, ocp.assembly) against the flat SX NLP and closed forms.

The flat build inlines N copies of the stage into one SX graph and lets CasADi
differentiate it; the mapped build assembles the constraint Jacobian, the gradient and the
exact Hessian of the Lagrangian from the derivatives of ONE stage (Betts, *Practical Methods
for Optimal Control*, 2nd ed., SIAM 2010, sec. 4.6: the Hessian of a multiple-shooting or
collocation NLP is block diagonal in the stage variables). Two independent derivations of
the same quantities: they must agree to rounding at arbitrary points (not only at an
optimum), and every build mode must reach the same optimum, which for the CW
minimum-energy rendezvous is the Gramian closed form (equations.md, CW section).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from ocp_cases import STATE_SCALE, T_TRANSFER, X0, XF, double_integrator, min_energy_problem

from dynamics.cw import ClohessyWiltshire
from ocp.cache import caching
from ocp.collocation import DirectCollocation
from ocp.errors import OcpDefinitionError
from ocp.jit import compiler_available
from ocp.multiple_shooting import MultipleShooting
from ocp.problem import OptimalControlProblem
from ocp.solvers import SolverConfig
from ocp.transcription import BuildMode, TranscribedOcp, Transcription

CW = ClohessyWiltshire(n=0.0011)
needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler on PATH")


def _rich_problem() -> OptimalControlProblem:
    """Every kind of term: free horizon with minimum time, Lagrange terms in x, u and t,
    a Mayer term, path rows with and without u, terminal rows, a global parameter in the
    initial state and a per-node parameter in a path row."""
    prob = OptimalControlProblem(double_integrator(), name="rich")
    prob.set_free_horizon(1.0, 20.0, 6.0)
    x0 = prob.parameter("x0", 2, default=np.array([0.3, -0.2]))
    vmax = prob.parameter("vmax", 1, per_node=True, default=np.array([1.5]))
    prob.set_initial_state(x0)
    prob.set_control_bounds(-1.0, 1.0)
    prob.add_terminal_constraint("stop", prob.x - ca.DM([1.0, 0.0]), 0.0, 0.0)
    prob.add_path_constraint("speed", prob.x[1] ** 2 - vmax**2, -np.inf, 0.0)
    prob.add_path_constraint("power", prob.x[1] * prob.u[0], -0.8, 0.8)
    prob.add_minimum_time(weight=1.0)
    prob.add_lagrange_term("effort", prob.u[0] ** 2 + 0.1 * prob.x[0] ** 2 * prob.u[0] ** 2)
    prob.add_lagrange_term("clock", 0.01 * prob.t * prob.x[1] ** 2)
    prob.add_mayer_term("end", 0.5 * prob.x[0] ** 3 * prob.T)
    prob.set_scaling(states=[2.0, 0.5], controls=[0.7], time=5.0, cost=3.0)
    return prob


def _derivatives(nlp: TranscribedOcp, opts: dict[str, ca.Function], flat: bool
                 ) -> ca.Function:  # fmt: skip
    """``(w, P, lam_f, lam_g) -> (f, g, grad_f, jac_g, triu hess)`` of one build."""
    w, P = nlp.nlp["x"], nlp.nlp["p"]
    sym = ca.SX if flat else ca.MX
    lam_f, lam_g = sym.sym("lam_f"), sym.sym("lam_g", nlp.nlp["g"].numel())
    f, g = nlp.nlp["f"], nlp.nlp["g"]
    if flat:
        lag = lam_f * f + ca.dot(lam_g, g)
        outs = [f, g, ca.gradient(f, w), ca.jacobian(g, w), ca.triu(ca.hessian(lag, w)[0])]
    else:
        fj, grad = opts["grad_f"](w, P)
        gj, jac = opts["jac_g"](w, P)
        outs = [fj, gj, grad, jac, opts["hess_lag"](w, P, lam_f, lam_g)]
    return ca.Function("d", [w, P, lam_f, lam_g], outs)


@pytest.mark.parametrize(
    "transcription",
    [MultipleShooting(N=7, n_substeps=2), DirectCollocation(N=5, degree=3),
     DirectCollocation(N=4, degree=2, scheme="legendre")],
    ids=["ms-rk4", "radau-3", "legendre-2"],
)  # fmt: skip
def test_block_derivatives_equal_ad_of_the_flat_nlp(transcription: Transcription) -> None:
    """At random points (w, p, multipliers): f, g, the gradient, the constraint Jacobian
    and the upper triangle of the Hessian of the Lagrangian of the mapped build equal
    CasADi's AD of the flat graph to 1e-11 (relative to each quantity's size)."""
    flat = transcription.transcribe(_rich_problem(), build="flat")
    mapped = transcription.transcribe(_rich_problem(), build="stages")
    assert mapped.build is BuildMode.STAGES and flat.build is BuildMode.FLAT
    np.testing.assert_array_equal(flat._w_lb, mapped._w_lb)
    np.testing.assert_array_equal(flat._g_ub, mapped._g_ub)
    assert flat._layout.g_group == mapped._layout.g_group
    d_flat = _derivatives(flat, {}, flat=True)
    d_map = _derivatives(mapped, mapped._derivative_options, flat=False)
    rng = np.random.default_rng(3)
    n_w, n_g = len(flat._w_lb), len(flat._g_lb)
    for _ in range(3):
        w = rng.uniform(0.2, 1.5, n_w)
        P = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(0.5, 2.0, transcription.N + 1)])
        lam_f, lam_g = rng.uniform(0.5, 2.0), rng.normal(size=n_g)
        a = [np.asarray(ca.densify(v)) for v in d_flat(w, P, lam_f, lam_g)]
        b = [np.asarray(ca.densify(v)) for v in d_map(w, P, lam_f, lam_g)]
        for name, x, y in zip(["f", "g", "grad_f", "jac_g", "hess"], a, b, strict=True):
            assert x.shape == y.shape, name
            scale = max(1.0, float(np.abs(x).max()))
            assert np.abs(x - y).max() <= 1e-11 * scale, name


def test_every_build_mode_reaches_the_gramian_minimum_energy() -> None:
    """CW minimum-energy rendezvous (fixed T, equations.md CW section): flat, stage-wise
    and (with a compiler) compiled builds reach the same optimum in the same iterations,
    within 1e-9 of each other, and at or above the closed-form Gramian cost by the
    transcription's restriction to piecewise-constant controls (0.14 % at N = 40)."""
    J_ref = CW.min_energy_transfer(X0, XF, T_TRANSFER).cost
    modes = ["flat", "stages"] + (["compiled"] if compiler_available() else [])
    results = {}
    for mode in modes:
        prob = min_energy_problem(CW, J_ref)
        nlp = MultipleShooting(N=40, n_substeps=2).transcribe(prob, build=mode, cache=True)
        results[mode] = nlp.solve({"x0": X0, "xf": XF})
    ref = results["flat"]
    for mode, r in results.items():
        assert r.success, mode
        assert r.iterations == ref.iterations, mode
        assert abs(r.cost - ref.cost) <= 1e-9 * ref.cost, mode
        np.testing.assert_allclose(r.X, ref.X, atol=1e-7 * STATE_SCALE.max(), err_msg=mode)
        # piecewise-constant controls restrict the continuous problem: never below it
        assert J_ref * (1 - 1e-9) <= r.cost <= 1.005 * J_ref, mode


def test_mapped_graph_does_not_grow_with_N() -> None:
    """Why the stage-wise build takes the same time for any horizon: the Hessian and
    Jacobian Functions handed to IPOPT have the same number of MX nodes for N = 10 and
    N = 200 (one mapped stage call and one gather each), while the flat SX graph's
    instruction count grows in proportion to N."""
    sizes, flat = {}, {}
    for N in (10, 200):
        nlp = MultipleShooting(N=N).transcribe(min_energy_problem(CW, 1.0), build="stages")
        opts = nlp._derivative_options
        sizes[N] = (opts["hess_lag"].n_nodes(), opts["jac_g"].n_nodes())
        f = MultipleShooting(N=N).transcribe(min_energy_problem(CW, 1.0), build="flat")
        flat[N] = ca.Function("g", [f.nlp["x"], f.nlp["p"]], [f.nlp["g"]]).n_instructions()
    assert sizes[10] == sizes[200]
    assert flat[200] > 15 * flat[10]


def test_build_mode_errors_name_the_valid_choices() -> None:
    prob = min_energy_problem(CW, 1.0)
    with pytest.raises(OcpDefinitionError, match="flat"):
        MultipleShooting(N=5).transcribe(prob, build="fast")
    with pytest.raises(OcpDefinitionError, match="needs IPOPT"):
        MultipleShooting(N=5).transcribe(prob, SolverConfig.fatrop(), build="compiled")


@pytest.fixture
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    root = tmp_path / "cache"
    monkeypatch.setenv("ARPO_CACHE", str(root))
    monkeypatch.delenv("ARPO_COMPILE", raising=False)
    with caching(True):
        yield root


@needs_cc
def test_auto_compiles_in_the_background_and_the_next_build_loads_it(
    private_cache: Path,
) -> None:
    """First build (cache on, nothing cached): interpreted, with the stage library
    compiling in a detached worker; a concurrent build of the same structure does not
    start a second compilation; once the library is in the store, the next build loads it
    (no compilation) and solves to the same optimum; another N loads the same library
    (the stage does not depend on the grid), another model does not."""
    J_ref = CW.min_energy_transfer(X0, XF, T_TRANSFER).cost
    first = MultipleShooting(N=20).transcribe(min_energy_problem(CW, J_ref))
    assert first.build is BuildMode.STAGES and first.compiling_in_background
    again = MultipleShooting(N=20).transcribe(min_energy_problem(CW, J_ref))
    assert again.build is BuildMode.STAGES and not again.compiling_in_background
    jit = private_cache / "jit"
    deadline = time.monotonic() + 180.0
    while not list(jit.glob("*.so")) or list(jit.glob("*.so.lock")):
        assert time.monotonic() < deadline, sorted(os.listdir(jit))
        time.sleep(0.2)
    loaded = MultipleShooting(N=20).transcribe(min_energy_problem(CW, J_ref))
    assert loaded.build is BuildMode.COMPILED
    assert loaded.compile_report is not None and loaded.compile_report.cached
    a = first.solve({"x0": X0, "xf": XF})
    b = loaded.solve({"x0": X0, "xf": XF})
    assert abs(a.cost - b.cost) <= 1e-9 * a.cost and a.iterations == b.iterations
    # the grid and a fixed horizon are numbers: another N loads the same library ...
    finer = MultipleShooting(N=35).transcribe(min_energy_problem(CW, J_ref))
    assert finer.build is BuildMode.COMPILED and finer.compile_report is not None
    assert finer.compile_report.library == loaded.compile_report.library
    # ... another model is another structure
    other = MultipleShooting(N=20).transcribe(min_energy_problem(ClohessyWiltshire(n=0.002),
                                                                 J_ref))  # fmt: skip
    assert other.build is BuildMode.STAGES


def test_no_background_compilation_without_the_cache(private_cache: Path) -> None:
    with caching(False):
        nlp = MultipleShooting(N=20).transcribe(min_energy_problem(CW, 1.0))
    assert nlp.build is BuildMode.STAGES and not nlp.compiling_in_background
    assert not (private_cache / "jit").exists()


def test_threaded_and_serial_maps_evaluate_the_same_nlp(monkeypatch: pytest.MonkeyPatch) -> None:
    """The stages evaluated on 3 threads or serially give the same Jacobian and Hessian
    (each stage is evaluated alone, whichever thread runs it)."""
    tr = MultipleShooting(N=9, n_substeps=2)
    builds = {}
    for threads in ("1", "3"):
        monkeypatch.setenv("ARPO_THREADS", threads)
        nlp = tr.transcribe(_rich_problem(), build="stages")
        builds[threads] = _derivatives(nlp, nlp._derivative_options, flat=False)
    rng = np.random.default_rng(5)
    n_w = builds["1"].size1_in(0)
    args = (rng.uniform(0.2, 1.5, n_w), np.concatenate([[0.3, -0.2], np.full(10, 1.5)]), 1.3,
            rng.normal(size=builds["1"].size1_in(3)))  # fmt: skip
    for a, b in zip(builds["1"](*args), builds["3"](*args), strict=True):
        np.testing.assert_array_equal(np.asarray(ca.densify(a)), np.asarray(ca.densify(b)))


def test_bad_thread_count_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ARPO_THREADS", "many")
    with pytest.raises(OcpDefinitionError, match="ARPO_THREADS"):
        MultipleShooting(N=5).transcribe(min_energy_problem(CW, 1.0), build="stages")


@needs_cc
def test_solvers_that_differentiate_never_get_the_compiled_library(private_cache: Path) -> None:
    """sqpmethod differentiates the NLP itself, which compiled Functions cannot support:
    with the library cached, ``auto`` still gives it the interpreted stages, and it solves
    the CW rendezvous to the Gramian optimum's discrete value IPOPT finds."""
    J_ref = CW.min_energy_transfer(X0, XF, T_TRANSFER).cost
    ipopt = MultipleShooting(N=10).transcribe(min_energy_problem(CW, J_ref), build="compiled")
    sqp = MultipleShooting(N=10).transcribe(min_energy_problem(CW, J_ref), SolverConfig.sqp())
    assert ipopt.build is BuildMode.COMPILED and sqp.build is BuildMode.STAGES
    a, b = ipopt.solve({"x0": X0, "xf": XF}), sqp.solve({"x0": X0, "xf": XF})
    assert a.success and b.success and abs(a.cost - b.cost) <= 1e-7 * a.cost
