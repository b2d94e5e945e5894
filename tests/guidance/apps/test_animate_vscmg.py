"""``arpo animate`` of a run with VSCMG units: the inset of the gimbal angles, the stored
momentum and the singularity measure (guidance.apps.animate.render), read from the run
folder's ``vscmg.csv`` (guidance.plant.vscmg_record).

The run folder is the real PD docking of ``test_animate`` with a units' record written on
its sample times (its content is a prescribed gimbal motion: the point is that the loader
aligns it with the log and the renderer draws it, not the physics, which
``test_vscmg_closed_loop`` checks on the VSCMG truth plant)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_animate import _synthetic, docking_run  # noqa: F401  (the run folder fixture)

from dynamics.errors import DimensionError
from guidance.apps.animate import AnimationOptions, load_closed_loop, render_still
from guidance.plant.vscmg_record import (
    UNIT_LOG_NAME,
    UnitLog,
    UnitLogError,
    read_unit_log,
    write_unit_log,
)
from guidance.sim.log import load_log

OPTS = AnimationOptions(dpi=50, size_in=(8.0, 6.0))


def _record(t: np.ndarray, n: int = 4) -> UnitLog:
    """Gimbals swinging 20 deg at different rates, wheels at 300 rad/s, |h| growing."""
    k = np.arange(1, n + 1)
    alpha = np.radians(20.0) * np.sin(np.outer(t, k) * 0.05)
    alpha_dot = np.radians(20.0) * 0.05 * k * np.cos(np.outer(t, k) * 0.05)
    h = np.column_stack([0.01 * t, np.zeros_like(t), np.zeros_like(t)])
    m = 32.0 / 27.0 - 0.002 * t
    return UnitLog(t, alpha, alpha_dot, np.full((t.size, n), 300.0), h, m)


def test_record_round_trip_and_strict_reader(tmp_path: Path) -> None:
    """write -> read gives the record back to the last bit; a wrong header, a non-number and
    times that go back are refused naming the file."""
    rec = _record(np.linspace(0.0, 50.0, 11))
    p = write_unit_log(tmp_path / UNIT_LOG_NAME, rec)
    back = read_unit_log(p)
    assert back.n == 4
    for name in ("t", "alpha", "alpha_dot", "Omega", "h", "m"):
        assert np.array_equal(getattr(back, name), getattr(rec, name)), name
    bad = tmp_path / "bad.csv"
    text = p.read_text().splitlines()
    for lines, words in ((["t_s,x", "0,1"], "not a VSCMG record's"),
                         ([text[0], text[1].replace(text[1].split(",")[2], "abc", 1)],
                          "not a number"),
                         ([text[0], text[2], text[1]], "not increasing")):
        bad.write_text("\n".join(lines) + "\n")
        with pytest.raises(UnitLogError, match=words):
            read_unit_log(bad)
    # sampling between the rows is linear, held at the ends
    s = rec.sample(np.array([-5.0, 2.5, 99.0]))
    assert s.h[1, 0] == pytest.approx(0.025) and s.h[0, 0] == 0.0 and s.h[2, 0] == 0.5


def test_closed_loop_folder_with_units_draws_the_inset(docking_run: Path,  # noqa: F811
                                                       tmp_path: Path) -> None:
    """The loader reads vscmg.csv onto the log's sample times (the record's values at
    those times); the still has the inset in its lower right corner (pixels there change
    against the same still without the record), the 3-D scene is unchanged elsewhere;
    ``select`` keeps the record aligned."""
    d = tmp_path / "run"
    shutil.copytree(docking_run, d)
    t_log = np.asarray(load_log(d)["t_s"], dtype=float)
    rec = _record(np.arange(0.0, t_log[-1] + 1.0, 2.0))  # coarser than the log
    write_unit_log(d / UNIT_LOG_NAME, rec)
    fr = load_closed_loop(d, "target")
    plain = load_closed_loop(docking_run, "target")
    assert fr.units is not None and plain.units is None
    assert fr.units.t.shape == fr.t.shape
    k = len(fr) // 2
    assert fr.units.h[k, 0] == pytest.approx(0.01 * fr.t[k], rel=1e-12)
    sub = fr.select([0, k, len(fr) - 1])
    assert sub.units is not None and sub.units.h[1, 0] == pytest.approx(fr.units.h[k, 0])
    with_u = render_still(fr, tmp_path / "u.png", options=OPTS)
    without = render_still(plain, tmp_path / "p.png", options=OPTS)
    with Image.open(with_u) as a, Image.open(without) as b:
        A = np.asarray(a.convert("RGB"), dtype=float)
        B = np.asarray(b.convert("RGB"), dtype=float)
    h, w = A.shape[:2]
    inset = (slice(int(0.55 * h), int(0.90 * h)), slice(int(0.65 * w), int(0.90 * w)))
    left = (slice(int(0.1 * h), int(0.5 * h)), slice(int(0.05 * w), int(0.4 * w)))
    assert np.mean(np.abs(A[inset] - B[inset])) > 10.0  # the inset's axes and curves
    assert np.mean(np.abs(A[left] - B[left])) < 1.0  # the scene itself is the same


def test_frames_refuse_a_record_of_other_times() -> None:
    fr = _synthetic(10)
    with pytest.raises(DimensionError, match="UnitLog.sample"):
        type(fr)(fr.t, fr.chaser_pos_m, fr.chaser_R, fr.target_R, fr.thrust_body_N,
                 units=_record(np.linspace(0.0, 1.0, 3)))
    ok = type(fr)(fr.t, fr.chaser_pos_m, fr.chaser_R, fr.target_R, fr.thrust_body_N,
                  units=_record(fr.t))
    assert ok.units is not None and math.isclose(float(ok.units.t[-1]), float(fr.t[-1]))
