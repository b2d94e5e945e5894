"""The simulate job end to end: files written, physics of the result checked.

Both bodies are propagated independently in inertial space under J2 + full-body gravity;
the chaser's relative motion in LVLH must stay close to the Clohessy-Wiltshire prediction
(equations.md §4) for a ~100 m separation, and each body's energy (kinetic + J2 +
second-order potential, all conservative) and angular momentum about the Earth's spin
axis (J2 is axisymmetric) must be conserved to the CVODES tolerance.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from guidance.apps.cli import main


def test_simulate_cli_writes_files_and_conserves(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    assert main(["simulate", "--out", str(out), "--duration", "3000", "--step", "20"]) == 0
    for name in ("trajectory.npz", "relative_lvlh.csv", "relative_motion.png",
                 "tumble_and_invariants.png"):
        assert (out / name).stat().st_size > 0, name
    data = np.load(out / "trajectory.npz")
    rho, rho_cw = data["rho_lvlh_m"], data["rho_cw_m"]
    # Initial relative state is reproduced by the inertial <-> LVLH round trip.
    np.testing.assert_allclose(rho[0], [20.0, -100.0, 10.0], atol=1e-6)
    # Nonlinear + J2 departure from CW over ~half an orbit at ~100 m: metre level, not more.
    dev = np.max(np.linalg.norm(rho - rho_cw, axis=1))
    assert 1e-4 < dev < 2.0
    assert np.max(data["energy_rel_err"]) < 1e-7
    assert np.max(data["hz_rel_err"]) < 1e-7
    with open(out / "relative_lvlh.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["t_s", "x_m", "y_m", "z_m"]
    assert len(rows) == data["t_s"].size + 1
    q = np.array([[float(v) for v in r[7:11]] for r in rows[1:]])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-8)


def test_simulate_bad_input_is_one_line_error(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["simulate", "--duration", "-5", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--duration -5.0" in err[0] and "(0, " in err[0]
