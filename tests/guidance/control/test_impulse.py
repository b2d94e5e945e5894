"""The controller-side minimum impulse bit and impulse quantum (guidance.control.impulse)
against the truth plant's actuator model and the conservation of impulse."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from guidance.control.impulse import ImpulseQuantiser, ImpulseRule
from guidance.plant import ActuatorModel

BIT = 0.05  # N s
DT = 1.0  # s


def _noise_commands(n: int = 400, seed: int = 1) -> np.ndarray:
    """Zero-mean force commands of a few hundredths of a newton (sensor noise through the
    tracker's gains) on a slow bias, per body axis, plus torques."""
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 0.04, (n, 6))
    u[:, 0] += 0.02 * np.sin(np.arange(n) / 30.0)
    return u


def _run(q: ImpulseQuantiser, U: np.ndarray) -> np.ndarray:
    q.reset()
    return np.array([q.apply(u, DT) for u in U])


def test_accumulate_conserves_the_commanded_impulse_to_within_one_bit() -> None:
    """Error feedback: ``sum_k Q_k = sum_k F_k dt - c_n`` per axis with ``|c_n| < I_min``
    (module docstring), so the delivered impulse follows the commanded one over any run
    length; every delivered impulse is 0 or at least one bit."""
    U = _noise_commands()
    q = ImpulseQuantiser(ImpulseRule.ACCUMULATE, (BIT,) * 3 + (None,) * 3)
    out = _run(q, U)
    J = out[:, 0:3] * DT
    assert np.all((J == 0.0) | (np.abs(J) >= BIT * (1 - 1e-12)))
    drift = np.cumsum(U[:, 0:3] * DT, axis=0) - np.cumsum(J, axis=0)
    assert np.max(np.abs(drift)) < BIT
    assert np.allclose(drift[-1], q.carry[0:3])
    # most commands were sub-bit (0.04 N x 1 s < 0.05 N s): many samples fire nothing
    assert np.mean(J == 0.0) > 0.4
    # the torque axes have no bit: untouched
    assert np.array_equal(out[:, 3:6], U[:, 3:6])


def test_drop_zeroes_sub_bit_impulses_and_keeps_the_rest() -> None:
    """``DROP``: a command whose impulse is below the bit becomes 0; above it is kept."""
    q = ImpulseQuantiser("drop", (BIT,) * 3 + (None,) * 3)
    u = np.array([0.04, -0.06, 0.0, 0.01, 0.0, 0.0])
    assert np.array_equal(q.apply(u, DT), [0.0, -0.06, 0.0, 0.01, 0.0, 0.0])
    # no carry with DROP: the next identical command is dropped again
    assert np.array_equal(q.apply(u, DT), [0.0, -0.06, 0.0, 0.01, 0.0, 0.0])
    asked, sent = q.totals
    assert asked[0] == pytest.approx(0.08) and sent[0] == 0.0


def test_quantum_rounds_to_its_steps_above_the_bit() -> None:
    """With a quantum ``q`` every delivered impulse is 0 or ``max(I_min, n q)``; the
    accumulated rounding error stays below one bit plus one quantum."""
    U = _noise_commands(seed=2) * 10.0
    q = ImpulseQuantiser("accumulate", (0.1,) * 3 + (None,) * 3, (0.03,) * 3 + (None,) * 3)
    J = _run(q, U)[:, 0:3] * DT
    nz = J[J != 0.0]
    assert np.all(np.abs(nz) >= 0.1 * (1 - 1e-12))
    steps = np.abs(nz) / 0.03
    on_grid = np.isclose(steps, np.round(steps), atol=1e-9) | np.isclose(np.abs(nz), 0.1)
    assert np.all(on_grid)
    drift = np.cumsum(U[:, 0:3] * DT, axis=0) - np.cumsum(J, axis=0)
    assert np.max(np.abs(drift)) < 0.1 + 0.03


@pytest.mark.parametrize("rule", ["drop", "accumulate"])
def test_the_plant_rule_never_changes_a_quantised_command(rule: str) -> None:
    """The truth plant (``ActuatorModel``, 5 N per axis, the same 0.05 N s bit) drops a
    sub-bit command itself; after the controller's rule no command is sub-bit, so the
    plant's ``min_impulse`` flags stay False where, without it, they are set."""
    plant = ActuatorModel(force_max_N=5.0, torque_max_Nm=0.5, min_impulse_bit_Ns=BIT)
    U = _noise_commands(seed=3)
    raw = sum(int(plant.apply(u, DT).min_impulse.sum()) for u in U)
    q = ImpulseQuantiser(rule, (BIT,) * 3 + (None,) * 3)
    quantised = _run(q, U)
    flags = sum(int(plant.apply(u, DT).min_impulse.sum()) for u in quantised)
    assert raw > 100 and flags == 0


def test_none_rule_and_bad_values() -> None:
    """``NONE`` passes the command through; a bad bit, a wrong length or a bad ``dt`` is
    refused naming the value."""
    q = ImpulseQuantiser("none", (BIT,) * 6)
    u = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert not q.active and np.array_equal(q.apply(u, DT), u)
    with pytest.raises(ModelParameterError, match=r"min_bit\[2\] = -1.0"):
        ImpulseQuantiser("drop", (BIT, BIT, -1.0, None, None, None))
    with pytest.raises(ModelParameterError, match="need 6 entries"):
        ImpulseQuantiser("drop", (BIT,) * 3)
    with pytest.raises(ModelParameterError, match="impulse rule"):
        ImpulseQuantiser("sigma", (BIT,) * 6)
    with pytest.raises(ModelParameterError, match="dt = 0.0 s"):
        ImpulseQuantiser("drop", (BIT,) * 6).apply(u, 0.0)
