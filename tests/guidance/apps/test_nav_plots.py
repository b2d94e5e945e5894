"""``navigation.png`` of a run on the estimate (guidance.apps.missions.nav_plots): the hold
intervals read back from the covariance-driven hold's own events, the scheduled pose
windows, and the figure with them shaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from guidance.apps.missions.nav_plots import hold_intervals, navigation_windows, plot_navigation
from guidance.control.nav_hold import CovarianceHold
from guidance.navigation.config import CovarianceHoldSettings, PoseSensorModel
from guidance.navigation.estimator import COLUMNS


def _events_of_hold(sigmas_m: list[float]) -> list[dict[str, object]]:
    """The controller events a :class:`CovarianceHold` (5 cm, resume at half) writes when
    its position 1-sigma is ``sigmas_m[k]`` at t = k s, as the loop logs them."""
    it = iter(sigmas_m)
    current = [0.0]

    def uncertainty() -> tuple[float, float]:
        return current[0], 0.0

    hold = CovarianceHold(CovarianceHoldSettings(position_sigma_m=0.05, resume_fraction=0.5),
                          uncertainty)
    events: list[dict[str, object]] = [{"kind": "start", "t_s": 0.0, "message": "dt = 1 s"}]
    for k, s in enumerate(it):
        current[0] = s
        events += [{"kind": "controller_event", "t_s": float(k), "message": m}
                   for m in hold.update(float(k))]
    return events


def test_hold_intervals_follow_the_holds_hysteresis() -> None:
    """1-sigma 2 cm, rising through 5 cm at 3 s (raised), falling below 5 cm at 6 s but
    not below the 2.5 cm resume level until 8 s (lifted then), raised again at 11 s and
    still raised at the end: intervals [3, 8] and [11, t_end]."""
    sig = [0.02, 0.03, 0.04, 0.06, 0.09, 0.07, 0.045, 0.03, 0.02, 0.02, 0.04, 0.051, 0.06]
    events = _events_of_hold(sig)
    assert hold_intervals(events, t_end=12.0) == [(3.0, 8.0), (11.0, 12.0)]
    # messages that merely mention the hold (the tracker's departure) do not open one
    extra = [{"kind": "controller_event", "t_s": 1.0,
              "message": "navigation hold: leaving the reference at t = 1 s"}]
    assert hold_intervals(extra + events, t_end=12.0) == [(3.0, 8.0), (11.0, 12.0)]
    assert hold_intervals(_events_of_hold([0.02] * 5), t_end=4.0) == []


def test_windows_collect_outages_bursts_and_holds(tmp_path: Path) -> None:
    """The scenario's ``outages_s`` and ``outlier_bursts_s`` and the hold intervals, each
    with its kind; the figure shades them and refuses a kind it does not know."""
    pose = PoseSensorModel(outages_s=((40.0, 70.0),), outlier_bursts_s=((20.0, 27.0),))
    events = _events_of_hold([0.02, 0.06, 0.06, 0.02])
    windows = navigation_windows(pose, events, t_end=3.0)
    assert windows == [(40.0, 70.0, "outage"), (20.0, 27.0, "burst"), (1.0, 3.0, "hold")]
    tab = np.zeros((90, len(COLUMNS)))
    tab[:, COLUMNS.index("t_s")] = np.arange(90.0)
    for i, name in enumerate(COLUMNS):
        if name.startswith("sigma_"):
            tab[:, i] = 0.01
    tab[:, COLUMNS.index("nis")] = 6.0
    tab[:, COLUMNS.index("nis_dof")] = 6.0
    tab[:, COLUMNS.index("nees")] = 18.0
    tab[:, COLUMNS.index("pose_status")] = 1.0
    path = plot_navigation(tab, tmp_path / "navigation.png", "test", 20.1, windows)
    assert path.stat().st_size > 10_000
    with pytest.raises(ModelParameterError, match="window kinds \\['dropout'\\]"):
        plot_navigation(tab, tmp_path / "bad.png", windows=[(0.0, 1.0, "dropout")])
