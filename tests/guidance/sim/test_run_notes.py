"""What a closed-loop run tells its user: the rates' frames in the steps.csv header, the
controller's setup warnings on the console (not only in events.jsonl), "CM range" in the
progress lines (the port distance is a different figure).

A real PD docking run from 12 m (the one of ``tests/guidance/apps/test_animate.py``),
20 s long, with the regulator wrapped so that its first decision carries a setup warning.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dynamics.gravity import EARTH
from dynamics.rigid_body import RigidBodyParams
from guidance.control.base import SETUP_WARNING, ControlDecision
from guidance.control.pd import PDGains, PDRegulator, docking_hold_pose
from guidance.plant import (
    DockingPort,
    InitialConditions,
    TruthPlant,
    TruthPlantConfig,
    circular_orbit,
)
from guidance.sim.log import RATES_NOTE, load_log
from guidance.sim.loop import run_closed_loop
from guidance.sim.options import RecordOptions

CHASER = RigidBodyParams(150.0, (12.0, 15.0, 18.0), "chaser")
TARGET = RigidBodyParams(800.0, (300.0, 450.0, 600.0), "target")
ALT = 500e3
PORT_C = DockingPort((0.8, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), "chaser port")
PORT_T = DockingPort((0.0, -1.5, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), "target port")
NOTE = f"{SETUP_WARNING}little thrust margin: holding the tumbling hold point needs 9 of 10"


class Warns:
    """The PD regulator, with a setup warning on its first decision."""

    def __init__(self, inner: PDRegulator) -> None:
        self.inner = inner
        self.sample_time = inner.sample_time
        self.first = True

    def reset(self, t0: float, measurement: Any) -> None:
        self.inner.reset(t0, measurement)

    def step(self, t: float, measurement: Any) -> ControlDecision:
        d = self.inner.step(t, measurement)
        if self.first:
            self.first = False
            d = dataclasses.replace(d, events=(*d.events, NOTE))
        return d


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("notes") / "run"


def test_setup_warning_reaches_the_console_and_the_log(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stand = docking_hold_pose(PORT_C, PORT_T, 12.0)
    ic = InitialConditions(circular_orbit(ALT, math.radians(51.6)), stand.position_m,
                           (0, 0, 0), stand.q_wxyz,
                           target_rate_body_rad_s=np.array([0.0, 0.0, math.radians(0.6)]))
    plant = TruthPlant(TruthPlantConfig(CHASER, TARGET), ic)
    n = EARTH.mean_motion(EARTH.radius + ALT)
    pd = PDRegulator(plant.controller_params().chaser, docking_hold_pose(PORT_C, PORT_T),
                     PDGains(0.06, 1.0, 0.3, 1.0), n)
    run_closed_loop(plant, Warns(pd), 20.0, 1.0, record=RecordOptions(run, progress=True))
    err = capsys.readouterr().err.splitlines()
    assert f"[closed loop] {NOTE}" in err
    assert sum(NOTE in ln for ln in err) == 1
    progress = [ln for ln in err if ln.startswith("[closed loop]  t = ")]
    assert progress and all(" CM range = " in ln for ln in progress)
    events = [json.loads(ln) for ln in (run / "events.jsonl").read_text().splitlines()]
    assert any(e.get("message") == NOTE for e in events)


def test_steps_csv_says_what_the_rates_are_relative_to(run: Path) -> None:
    lines = (run / "steps.csv").read_text().splitlines()
    assert lines[0].startswith("# format: ")
    assert lines[1] == f"# {RATES_NOTE}"
    header = lines[2].split(",")
    for col in ("c_Om_rad_s_x", "Om_c_rad_s_x", "Om_t_rad_s_x", "w_rel_rad_s_x"):
        assert any(h.endswith(col) for h in header), col
        assert col.rsplit("_", 1)[0] in RATES_NOTE
    assert "INERTIAL" in RATES_NOTE and "target body axes" in RATES_NOTE
    log = load_log(run)  # the reader skips the note
    assert len(log["t_s"]) == len(lines) - 3
