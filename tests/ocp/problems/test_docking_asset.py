"""Michael, Chudej, Gerdts & Pannek (IFAC ACA 2013) through the docking family, against ASSET.

The problem of ASSET's ``OptimalDocking`` example (``benchmarks/peers/asset_peer.py``, the
data of ``TumblingDockingCase``): CW translation about a 7071 km circular orbit, body-fixed
thrust ``|F_i| <= 0.1 N``, torque ``|tau_i| <= 1 N m``, both attitudes by Euler's equations
with ``J = diag(1000, 2000, 1000) kg m^2`` propagated as if LVLH were inertial
(``attitude_frame_rotation=False``, rates relative to LVLH), keep-out ``|r| >= 2 m``, the
paper's terminal set ``port`` (port positions coincide and move together), minimum ``t_f``;
the target's mass does not enter (``PrescribedTarget``).

Provenance of the reference: ``data/asset_docking_form1.npz`` is ASSET's solution, written
by ``python benchmarks/peers/asset_peer.py --form 1 --threads 1`` with ``asset_asrl``
0.5.1 (LGL3 collocation, 384 segments, block-constant controls, PSIOPT defaults; CONVERGED
in 226 iterations, 47 s): ``t_f = 172.09791691537453 s``, its 385 states and 384 controls.

Checked: (1) the docking family's model IS ASSET's: ASSET's controls re-simulated with the
family's ODE (CVODES) end in the family's ``port`` set to 6e-6 m and 2e-7 m/s, its nodes
within 3e-6 m; (2) the family's NLP on ASSET's grid (multiple shooting, one RK4 step per
segment) converges from ASSET's solution to ``t_f`` within 0.1 % of ASSET's (measured
-7e-5 %, 20 IPOPT iterations; build 1.2 s, solve 17 s: the test takes 17-21 s). From
ASSET's own cold guess the family reaches other local minima of this non-convex problem
(174.1 s on this grid; the homotopy of ``DockingProblem.solve()`` 172.7 s;
``benchmarks/README.md``).

Cold start (3): ``solve_refined`` (4 guessed docked rolls on a 24-interval mesh, the best
refined by the CVODES defect and the keep-out between the nodes) reaches a LOWER minimum
than ASSET's cold one. ASSET confirms it on its own transcription: started from the
toolkit's cold solution (MS RK4, uniform N = 192, t_f = 171.8303 s), ``asset_asrl`` 0.5.1
(LGL3, 384 segments, PSIOPT defaults) CONVERGED in 41 iterations to
``t_f = 171.8266805592408 s`` (T_F_ASSET_BEST), 0.157 % below ``T_F_ASSET``: ASSET's cold
start stops in a local minimum too (from the refined N = 78 mesh of
``benchmarks/bench_docking_refinement.py --asset``: CONVERGED, 171.826843 s, 28
iterations).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.rigid_body import RigidBodyParams
from ocp.initial_guess import InitialGuess
from ocp.problems import (
    ActuatorLimits,
    ChaserInitialState,
    Discretisation,
    DockingObjective,
    DockingProblem,
    DockingSpec,
    Horizon,
    KeepOutZone,
    PathConstraints,
    PortGeometry,
    PrescribedTarget,
    TargetInitialState,
    TargetOrbit,
    TerminalConditions,
    resimulate,
)

DATA = Path(__file__).with_name("data") / "asset_docking_form1.npz"
T_F_ASSET = 172.09791691537453  # s, asset_asrl 0.5.1 (module docstring)
T_F_ASSET_BEST = 171.8266805592408  # s, asset_asrl 0.5.1 from the toolkit's solution


def paper_spec(N: int = 384) -> DockingSpec:
    """ASSET's OptimalDocking case through ``DockingSpec`` (module docstring)."""
    J = np.diag([1000.0, 2000.0, 1000.0])
    port = [0.0, 1.01, 0.0]  # m, in both bodies; the axis only names the port's face
    return DockingSpec(
        orbit=TargetOrbit(7.071e6, mu_m3_s2=3.986e14),
        chaser=RigidBodyParams(100.0, J, "chaser"), target=PrescribedTarget(J),
        chaser_state=ChaserInitialState([0.0, -10.0, 0.0], rates_frame="lvlh"),
        target_state=TargetInitialState([math.sqrt(1.0 - 0.05**2), 0.05, 0.0, 0.0],
                                        [0.0, 0.0349, 0.017453], rates_frame="lvlh"),
        chaser_port=PortGeometry(port, [0.0, 1.0, 0.0], None, "chaser_port"),
        target_port=PortGeometry(port, [0.0, 1.0, 0.0], None, "target_port"),
        actuators=ActuatorLimits(thrust_max_N=0.1, torque_max_Nm=1.0),
        horizon=Horizon.free(1.0, 600.0, 200.0),
        objective=DockingObjective.minimum_time(),
        # keep-out on nodes 1 .. N-1 (no cone: no final phase), uninflated, as the paper
        constraints=PathConstraints(KeepOutZone(2.0, "lvlh", 0.0), None, 1e-3),
        discretisation=Discretisation(N, "multiple_shooting", n_substeps=1, build="stages"),
        model="cw", terminal=TerminalConditions("port"), attitude_frame_rotation=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def asset() -> dict[str, np.ndarray]:
    with np.load(DATA, allow_pickle=False) as f:
        out = {k: f[k] for k in ("t_s", "X", "U", "tf_s")}
    out["t_s"] = out["t_s"] - out["t_s"][0]  # ASSET's first time is -8e-26 s
    assert float(out["tf_s"]) == T_F_ASSET
    return out


def test_asset_controls_satisfy_the_docking_family_model(asset: dict[str, np.ndarray]) -> None:
    """CVODES with the family's ODE from ASSET's controls: ASSET's states and end state."""
    prob = DockingProblem(paper_spec(8))  # the model only; the grid does not matter here
    x0 = prob.initial_state()
    np.testing.assert_allclose(x0, asset["X"][0], atol=1e-12)
    _, X, _ = resimulate(prob.ode, x0, T_F_ASSET, asset["U"], per_interval=4)
    g = prob.model.geometry_function(x=X[-1])
    assert np.linalg.norm(np.asarray(g["d"])) < 1e-4  # m
    assert np.linalg.norm(np.asarray(g["d_dot"])) < 1e-5  # m/s
    assert np.max(np.abs(X[::4, 0:3] - asset["X"][:, 0:3])) < 1e-4  # m, at ASSET's nodes
    assert np.min(np.linalg.norm(X[:, 0:3], axis=1)) > 2.0 - 1e-4  # the keep-out


@pytest.mark.slow
def test_docking_family_reaches_asset_minimum_time(asset: dict[str, np.ndarray]) -> None:
    """t_f within 0.1 % of ASSET's (module docstring), verified by CVODES between nodes."""
    prob = DockingProblem(paper_spec())
    t, X, U = asset["t_s"], asset["X"], asset["U"]
    mid = 0.5 * (t[:-1] + t[1:])  # controls held per segment: placed at the midpoints
    guess = InitialGuess(np.concatenate([t[:1], mid, t[-1:]]),
                         np.vstack([X[:1], 0.5 * (X[:-1] + X[1:]), X[-1:]]),
                         np.vstack([U[:1], U, U[-1:]]))  # fmt: skip
    res = prob.solve(guess=guess)
    assert res.success
    assert abs(res.T / T_F_ASSET - 1.0) < 1e-3
    v = prob.verify(res, per_interval=4)
    assert v.terminal_position_error_m < 1e-3 and v.terminal_velocity_error_m_s < 1e-4
    assert v.keep_out_margin_m > -1e-3 and math.isfinite(v.safety_margin_m)
    assert v.thrust_margin_N > -1e-6 and v.torque_margin_Nm > -1e-6


@pytest.mark.slow
def test_cold_start_with_roll_starts_and_mesh_refinement_reaches_asset() -> None:
    """No ASSET data used: t_f within 0.1 % of ASSET's (the basin ASSET confirms, below its
    cold value), the refinement history recorded, constraints verified between nodes."""
    from ocp.problems.docking.refined import solve_refined
    from ocp.refinement import RefinementOptions

    prob = DockingProblem(paper_spec(24))
    opts = RefinementOptions(defect_tol=1e-6, constraint_tol=3e-5, objective_rtol=1e-3,
                             max_iterations=4)  # fmt: skip
    out = solve_refined(prob, opts, roll_starts=4)
    assert len(out.starts) == 4 and sum(s.success for s in out.starts) >= 2
    assert abs(out.T / T_F_ASSET_BEST - 1.0) < 1e-3
    assert out.T < T_F_ASSET  # better than ASSET's own cold start
    hist = out.refined.history
    assert hist[0].N == 24 and out.refined.mesh.N > 24
    assert hist[0].max_defect > 1e-5 and hist[-1].max_defect <= 1e-6
    assert all(s.line() in out.summary() for s in hist)
    v = out.verification  # CVODES on the refined, non-uniform mesh, 8 points per interval
    assert v.keep_out_margin_m > -1e-4 and math.isfinite(v.safety_margin_m)
    assert v.terminal_position_error_m < 1e-3 and v.terminal_velocity_error_m_s < 1e-4
    assert v.thrust_margin_N > -1e-6 and v.torque_margin_Nm > -1e-6


#: Michael et al. 2013 as a scenario file would state it (no Python needed).
PAPER_TOML = """
[scenario]
kind = "docking"
name = "michael2013"
[orbit]
semi_major_axis_km = 7071.0
mu_m3_s2 = 3.986e14
[chaser]
mass_kg = 100.0
inertia_kgm2 = [1000.0, 2000.0, 1000.0]
position_lvlh_m = [0.0, -10.0, 0.0]
rates_frame = "lvlh"
[target]
inertia_kgm2 = [1000.0, 2000.0, 1000.0]
q_lvlh_wxyz = [0.998749217771909, 0.05, 0.0, 0.0]
rate_deg_s = [0.0, 1.9996227050065731, 0.9999832398418258]
rates_frame = "lvlh"
[ports.chaser]
position_m = [0.0, 1.01, 0.0]
axis = [0.0, 1.0, 0.0]
[ports.target]
position_m = [0.0, 1.01, 0.0]
axis = [0.0, 1.0, 0.0]
[actuators]
thrust_max_N = 0.1
torque_max_Nm = 1.0
[keep_out]
radius_m = 2.0
frame = "lvlh"
margin_fraction = 0.0
[objective]
type = "minimum_time"
[horizon]
lower_s = 1.0
upper_s = 600.0
guess_s = 200.0
[discretisation]
N = 24
n_substeps = 1
build = "stages"
[model]
relative_motion = "cw"
attitude_frame_rotation = false
[terminal]
set = "port"
"""


def test_the_papers_problem_is_posed_by_a_scenario_file() -> None:
    """The scenario above (``[model] attitude_frame_rotation = false``, ``[terminal] set =
    "port"``, rates relative to LVLH, no target mass, a keep-out and no cone) builds the
    same NLP as :func:`paper_spec`: the same initial state, constraint groups with their
    bounds, per-node switches (the keep-out on nodes 1 .. N - 1) and dynamics."""
    import tomllib

    from guidance.scenario.loader import scenario_from_dict

    sc = scenario_from_dict(tomllib.loads(PAPER_TOML), "michael2013.toml")
    a, b = DockingProblem(sc.spec, sc.solver), DockingProblem(paper_spec(24))
    np.testing.assert_allclose(a.initial_state(), b.initial_state(), rtol=0, atol=1e-7)
    ga = {c.name: (c.kind, c.lb.tolist(), c.ub.tolist()) for c in a.nlp.problem.constraints}
    gb = {c.name: (c.kind, c.lb.tolist(), c.ub.tolist()) for c in b.nlp.problem.constraints}
    assert ga == gb and "keep_out" in ga and "approach_cone" not in ga
    for x, y in zip(a.default_switches(), b.default_switches(), strict=True):
        np.testing.assert_array_equal(x, y)
    rng = np.random.default_rng(3)
    x, u = rng.normal(size=a.model.nx), rng.normal(size=6)
    np.testing.assert_allclose(np.asarray(a.ode(x, u, [])), np.asarray(b.ode(x, u, [])),
                               rtol=1e-12, atol=1e-15)  # fmt: skip
