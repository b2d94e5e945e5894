"""The thruster FDIR's report (guidance.plant.thruster_health): a fault is declared the
stated latency after its onset and not before, a stuck axis is ``lower = upper`` at the
delivered force, a derating scales the limits the plant applies, and the report's bounds
contain exactly what the actuator model can deliver."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from guidance.plant import ActuatorModel
from guidance.plant.actuator_faults import ActuatorDerating, StuckThruster
from guidance.plant.thruster_health import ThrusterFdir


def _model() -> ActuatorModel:
    return ActuatorModel(force_max_N=5.0, torque_max_Nm=0.5, faults=(
        StuckThruster(1, 10.0, 0.6), StuckThruster(1, 30.0, -0.2),
        ActuatorDerating(20.0, 0.5, 0.8)))  # fmt: skip


def test_a_fault_is_declared_after_its_latency_and_not_before() -> None:
    """Latency 3 s: at 12.9 s the y pair stuck at 10 s is unknown (nominal, +-5 N); from
    13 s y is pinned at 0.6 N, the other axes keep +-5 N; the derating from 20 s is
    declared at 23 s (+-2.5 N, +-0.4 N m); the y pair re-stuck at 30 s (-0.2 N) replaces
    the first from 33 s (the latest fault on an axis, as the plant applies it)."""
    fdir = ThrusterFdir(_model(), 3.0)
    r = fdir.report(12.9)
    assert r.nominal and r.describe() == "nominal"
    np.testing.assert_allclose(r.bounds()[1], [5, 5, 5, 0.5, 0.5, 0.5])
    r = fdir.report(13.0)
    lo, hi = r.bounds()
    np.testing.assert_allclose(lo, [-5, 0.6, -5, -0.5, -0.5, -0.5])
    np.testing.assert_allclose(hi, [5, 0.6, 5, 0.5, 0.5, 0.5])
    assert [(s.axis, s.force_N, s.t_detected_s) for s in r.stuck] == [(1, 0.6, 13.0)]
    assert "axis y stuck at +0.6 N" in r.describe()
    lo, hi = fdir.report(23.0).bounds()
    np.testing.assert_allclose(hi, [2.5, 0.6, 2.5, 0.4, 0.4, 0.4])
    assert fdir.report(32.9).stuck[0].force_N == 0.6
    r = fdir.report(33.0)
    assert r.stuck[0].force_N == -0.2 and r.key() != fdir.report(32.9).key()


def test_the_declared_bounds_hold_what_the_plant_delivers() -> None:
    """Once declared, the plant's applied force and torque for random commands lie in the
    report's bounds, and clipping a command to them changes nothing the plant applies (the
    report is the actuator's true authority, not a guess)."""
    act = _model()
    fdir = ThrusterFdir(act, 0.0)
    rng = np.random.default_rng(4)
    for t in (0.0, 15.0, 25.0, 40.0):
        r = fdir.report(t)
        lo, hi = r.bounds()
        for _ in range(20):
            u = rng.uniform(-8.0, 8.0, 6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
            out = act.apply(u, 1.0, t)
            assert np.all(out.u_applied >= lo - 1e-12) and np.all(out.u_applied <= hi + 1e-12)
            np.testing.assert_allclose(act.apply(r.clip(u), 1.0, t).u_applied, out.u_applied)


@pytest.mark.parametrize("latency", [-1.0, float("nan"), True])
def test_a_bad_latency_is_refused_with_its_unit(latency: float) -> None:
    with pytest.raises(ModelParameterError, match=r"detection_latency_s .* >= 0 \(seconds"):
        ThrusterFdir(_model(), latency)
