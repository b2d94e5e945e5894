"""The campaign's envelope map (guidance.apps.campaign.plots): drawn when the runs' tumble
rates differ, from the run rows alone; bins where every run docked (Wilson upper bound 1
up to rounding) draw too."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from guidance.apps.campaign.plots import _envelope_map


def _row(run: int, rate: float, docked: bool) -> dict[str, Any]:
    return {"run": run, "status": "ok", "success": docked, "params": {},
            "metrics": {"tumble_rate_deg_s": rate, "max_tumble_rate_worst_axis_deg_s": 5.97,
                        "time_to_dock_s": 250.0 + 10.0 * rate if docked else float("nan"),
                        "delta_v_m_s": 4.0 + rate}}  # fmt: skip


def test_envelope_map_is_drawn_over_the_rate_with_all_docked_bins(tmp_path: Path) -> None:
    rows = [_row(i, 0.5 + 0.3 * i, i % 5 != 4) for i in range(15)]
    path = _envelope_map(rows, tmp_path / "envelope.png")
    assert path is not None and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 20_000
    same = [_row(i, 2.3, True) for i in range(3)]  # one rate: no map
    assert _envelope_map(same, tmp_path / "none.png") is None
