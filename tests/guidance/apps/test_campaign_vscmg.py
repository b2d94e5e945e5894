"""The VSCMG campaign: dispersions over the units (``scenarios/docking_vscmg.toml``
``[dispersion]``) and the campaign's distributions of each run's smallest singularity
measure and largest wheel speed (guidance.apps.campaign.summary / plots).

The shipped dispersion is checked on the scenarios it draws, before any run: every draw is
a valid scenario, the gimbal angles and wheel speeds stay inside their laws' supports and
bounds, and the initial stored momentum it disperses is the momentum of the full
Euler-Poincare model at rest (``Pi = dT/dOmega`` at ``Omega_hub = 0``, thesis eq. 66:
``sum_i I_s Omega_i beta_i(alpha_i)``), an independent path from the docking OCP's
``stored_momentum``. The 200-run figures themselves are in the user guide
(``arpo campaign scenarios/docking_vscmg.toml``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from guidance.apps.campaign.docking_run import docking_campaign
from guidance.apps.campaign.plots import plot_campaign
from guidance.apps.campaign.summary import summarize_rows
from ocp.problems.slew import vscmg_singularity_measure

ROOT = Path(__file__).resolve().parents[3]
RPM = 60.0 / (2.0 * math.pi)


def test_shipped_vscmg_dispersion_draws_valid_units_and_initial_momentum() -> None:
    spec, run_fn = docking_campaign(ROOT / "scenarios" / "docking_vscmg.toml")
    keys = set(spec.parameters)
    for k in ("actuators.gimbal_inertia_kgm2.0", "actuators.wheel_spin_inertia_kgm2",
              "actuators.gimbal_viscous_Nms_rad", "actuators.rotor_offset_m",
              "actuators.gimbal_angles_deg.3", "actuators.wheel_speeds_rpm.3",
              "target.tumble_rate_deg_s"):
        assert k in keys, k
    h0 = []
    draws = []
    for i in range(8):
        params = spec.run_params(i)
        u = run_fn.scenario_for(params).actuators
        assert u is not None
        sc = u.spacecraft
        a = u.gimbal0_rad
        w = u.wheel_speed0_rad_s
        assert np.all(np.abs(np.degrees(a)) <= 15.0 + 1e-9)
        assert np.all((w * RPM >= 2615.0 - 1e-6) & (w * RPM <= 3115.0 + 1e-6))
        assert float(vscmg_singularity_measure(sc)(a)) > u.singularity_floor
        assert sc.units[0].rotor_offset == pytest.approx(params["actuators.rotor_offset_m"])
        x = np.concatenate([[1.0, 0.0, 0.0, 0.0], np.zeros(3), a, np.zeros(sc.n), w])
        Pi = np.asarray(sc.momenta(x, np.zeros(sc.np))[0], dtype=float).ravel()
        by_axes = sum(un.rotor_spin_inertia * wi * np.asarray(un.spin_axis(ai), dtype=float)
                      .ravel() for un, ai, wi in zip(sc.units, a, w, strict=True))
        assert np.allclose(Pi, by_axes, atol=1e-12 * float(np.linalg.norm(by_axes)) + 1e-12)
        h0.append(float(np.linalg.norm(Pi)))
        draws.append(params["actuators.wheel_spin_inertia_kgm2"])
    assert np.median(h0) > 0.3  # the dispersion does move the initial momentum off zero
    assert np.ptp(draws) > 0.0


def _row(run: int, success: bool, m_min: float, w_peak: float) -> dict:
    return {"run": run, "point": 0, "status": "ok", "success": success, "params": {},
            "metrics": {"min_singularity_measure": m_min, "singularity_floor": 0.3,
                        "peak_wheel_speed_rpm": w_peak, "min_wheel_speed_rpm": w_peak - 400.0,
                        "wheel_speed_max_rpm": 3820.0, "wheel_speed_min_rpm": 1910.0,
                        "peak_stored_momentum_Nms": 1.0 + run, "docked": int(success)}}


def test_summary_and_plot_of_the_units_distributions(tmp_path: Path) -> None:
    """The summary prints the smallest singularity measure of all runs and the wheel-speed
    percentiles (numpy's, over the runs); vscmg.png is drawn for VSCMG runs only."""
    rng = np.random.default_rng(1)
    m = rng.uniform(0.5, 1.1, 40)
    w = rng.uniform(2900.0, 3300.0, 40)
    rows = [_row(i, bool(i % 7), float(m[i]), float(w[i])) for i in range(40)]
    s = summarize_rows(rows, name="vscmg")
    text = s.format()
    line = next(ln for ln in text.splitlines() if ln.startswith("VSCMG:"))
    assert f"min {m.min():.4g}" in line and f"max {w.max():.1f} rpm" in line
    assert f"p95 {np.percentile(w, 95):.1f}" in line
    paths = plot_campaign(s, rows, tmp_path)
    assert tmp_path / "vscmg.png" in paths and (tmp_path / "vscmg.png").stat().st_size > 0
    plain = [{**r, "metrics": {"docked": r["metrics"]["docked"]}} for r in rows]
    other = tmp_path / "plain"
    other.mkdir()
    assert not any(p.name == "vscmg.png" for p in plot_campaign(summarize_rows(plain), plain,
                                                                other))
    assert "VSCMG:" not in summarize_rows(plain).format()
