"""The RTI linearisation from the build cache (ocp.rhc.gauss_newton, ``cached=True``): the
compiled stage functions give the same QP as the interpreted ones, and ``ARPO_COMPILE``
decides whether anything is compiled."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from dynamics.hints import Arr
from ocp.rhc.gauss_newton import GaussNewtonQp
from ocp.rhc.layout import StageLayout

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@dataclass
class _DoubleIntegrator:
    """x = (position, velocity), u = force; cost (x, u) in least squares; |x_1| <= 1."""

    stage: ca.Function
    terminal: ca.Function
    c_lb: Arr
    c_ub: Arr
    u_lb: Arr
    u_ub: Arr


def _ocp(h: float = 0.1) -> _DoubleIntegrator:
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    p, p1, w = ca.SX.sym("p", 1), ca.SX.sym("p_next", 1), ca.SX.sym("w", 1)
    xn = ca.vertcat(x[0] + h * x[1] + 0.5 * h**2 * u, x[1] + h * u)
    r = ca.vertcat(x[0] - p, w * x[1], 0.1 * u, ca.sin(x[0]))  # a nonlinear residual
    stage = ca.Function("di_stage", [x, u, p, p1, w], [xn, x[1], r, ca.SX(0)])
    terminal = ca.Function("di_terminal", [x, p, w], [ca.vertcat(x[0] - p, x[1])])
    return _DoubleIntegrator(stage, terminal, np.array([-1.0]), np.array([1.0]),
                             np.array([-2.0]), np.array([2.0]))  # fmt: skip


def _qp(cached: bool) -> GaussNewtonQp:
    return GaussNewtonQp(_ocp(), StageLayout(N=6, nx=2, nu=1, nc=1, n_node=1, n_global=1),
                         cached=cached)  # fmt: skip


def test_compiled_linearisation_from_the_cache_equals_the_interpreted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ARPO_CACHE", str(tmp_path))
    monkeypatch.setenv("ARPO_COMPILE", "0")  # nothing compiled, nothing started
    off = _qp(cached=True)
    assert not off.compiled_cached and not off.compiling_in_background
    assert not (tmp_path / "jit").exists() or not list((tmp_path / "jit").glob("*.so"))
    monkeypatch.setenv("ARPO_COMPILE", "1")  # compiled now, into the cache
    compiled = _qp(cached=True)
    assert compiled.compiled_cached
    monkeypatch.delenv("ARPO_COMPILE")
    again = _qp(cached=True)  # loaded, no compilation started
    assert again.compiled_cached and not again.compiling_in_background
    plain = _qp(cached=False)
    lay = plain.lay
    rng = np.random.default_rng(0)
    w = rng.standard_normal(lay.nw)
    P = rng.standard_normal(lay.npar)
    a, b = plain.prepare(w, P), again.prepare(w, P)
    for name in ("H", "g", "A", "lba", "uba"):
        assert np.allclose(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)),
                           rtol=1e-13, atol=1e-13), name  # fmt: skip
    assert np.isclose(a.cost, b.cost, rtol=1e-13)
