"""``arpo solve`` of the shipped VSCMG slew (scenarios/slew_vscmg.toml, small N).

The NLP works on the compact VSCMG model (no mounting offsets); the verification
re-simulates the optimal servo accelerations with CVODES through the FULL Euler-Poincare
model of the scenario's units (rotor offset 2 mm, bearing friction; thesis eqs. 61-69).
Every limit must hold there between the nodes: motor torques, gimbal rates, wheel
speeds, the singularity floor on m = det(C C^T) (C the unit gimbal-torque directions
g_i x beta_i), and the inertial angular momentum of hub + gimbals + wheels, a first integral
of the Euler-Poincare equations without external moment (thesis eq. 66), stays constant.

Physical consistency: the hub's motion is that of a rigid body of the locked inertia
J_lock(alpha_0) under the torque L(t) the units exert (thesis eq. 63), so no actuator that
is bounded per axis by max_t |L_k(t)| can slew faster than an ideal torque with that bound:
the VSCMG minimum time is no shorter than the rigid body's (Bilimoria & Wie, JGCD 16(3),
1993, give the ideal-torque optimum). Measured (N = 10): T_vscmg = 3.424 s against
T_ideal = 1.668 s with the same per-axis bound (4.0, 5.1, 5.3) N m (gap 105 %: the ideal
torque holds its peak on every axis for the whole slew, the cluster's torque is limited by
the gimbal rates, the wheel torques and the singularity floor).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from guidance.apps.cli import main
from guidance.io.export import read_npz
from guidance.scenario import load_scenario
from guidance.scenario.shipped import shipped_names
from ocp.problems import Discretisation, Horizon, RigidBodySlew, RigidSlewSpec, SlewObjective

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "slew_vscmg.toml"


def test_examples_list_shows_the_vscmg_slew(capsys: pytest.CaptureFixture[str]) -> None:
    assert "slew_vscmg" in shipped_names()
    assert main(["examples", "list"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "slew_vscmg" in ln)
    assert "4-VSCMG pyramid" in line


def test_shipped_vscmg_slew_meets_every_limit_in_the_full_model_and_is_no_faster_than_an_ideal_torque(  # noqa: E501
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["solve", "slew_vscmg", "--N", "10", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "VSCMG slew NLP" in text and "PASS" in text
    manifest = json.loads((out / "manifest.json").read_text())
    checks = manifest["verification"]["checks"]
    assert manifest["verified"] and all(c["ok"] for c in checks.values()), checks
    expected = {"torque_margin", "gimbal_rate_margin", "wheel_speed_margin",
                "singularity_margin", "momentum_drift", "terminal_attitude_error",
                "terminal_rate_error"}  # fmt: skip
    assert expected <= set(checks)
    # the margins are measured against the TRUE limits (the NLP backs off by 10 %): the
    # singularity measure stays above the floor 0.3 on the CVODES grid of the full model
    assert checks["singularity_margin"]["value"] >= 0.0
    assert checks["momentum_drift"]["value"] < 1e-5  # N m s, of 4 x 6 N m s of wheel momentum
    for name in ("vscmg.png", "chaser.aem", "reference.npz"):
        assert (out / name).is_file()

    # the ideal-torque slew with the per-axis bound the units actually delivered
    ref = read_npz(out / "reference.npz")
    T_vscmg = float(manifest["horizon_s"])
    tau_bound = np.max(np.abs(ref.moment), axis=0)
    sc = load_scenario(SCENARIO)
    spec = sc.spec
    J_lock = np.asarray(spec.spacecraft.mass_matrix(spec.gimbal0_rad), dtype=float)[:3, :3]
    rigid = RigidBodySlew(RigidSlewSpec(
        J_lock, spec.q0_wxyz, spec.qf_wxyz, tau_bound, Horizon.free(0.1, 60.0),
        objective=SlewObjective.minimum_time(),
        discretisation=Discretisation(N=30, n_substeps=2),
    ))  # fmt: skip
    r = rigid.solve()
    assert r.success
    print(f"T_vscmg = {T_vscmg:.4g} s, T_ideal = {r.T:.4g} s (bound {tau_bound} N m), "
          f"gap {T_vscmg / r.T - 1:.1%}")
    assert T_vscmg >= r.T
