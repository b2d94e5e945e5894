"""``navigation.png`` of a closed-loop run on the estimate: estimation errors against their
3-sigma bounds, and the NIS of the relative-sensor updates against its chi-square gate.

Rows of :data:`guidance.navigation.estimator.COLUMNS` (the estimator's log against the
truth). Panels: relative position [cm] and velocity [mm/s] (LVLH), target attitude [deg]
and rate [deg/s] (target axes), chaser attitude [deg] and gyro bias [deg/s] (chaser axes),
each axis with its ``±3 sigma`` band; then the NIS per update (accepted, rejected) with the
95 % chi-square band of one update and the gate, and the NEES with its 95 % band. Every
panel shades the run's fault and hold windows (:func:`navigation_windows`): the scheduled
pose outages and outlier bursts of ``[navigation.pose]`` and the intervals in which the
covariance-driven hold (``[navigation.hold]``) was raised.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import chi2

from dynamics.hints import Arr
from guidance.io.atomic import save_figure
from guidance.navigation.estimator import COLUMNS, POSE_STATUS

__all__ = ["NAVIGATION_PLOT", "hold_intervals", "navigation_windows", "plot_navigation"]

#: File name of the figure.
NAVIGATION_PLOT = "navigation.png"

_PANELS = (
    ("rho", "relative position, LVLH [cm]", 100.0),
    ("v", "relative velocity, LVLH [mm/s]", 1000.0),
    ("th_t", "target attitude, target axes [deg]", 180.0 / math.pi),
    ("Om_t", "target rate, target axes [deg/s]", 180.0 / math.pi),
    ("th_c", "chaser attitude, chaser axes [deg]", 180.0 / math.pi),
    ("b_g", "gyro bias, chaser axes [deg/s]", 180.0 / math.pi),
)
_COLORS = ("tab:blue", "tab:orange", "tab:green")
#: Beginnings of the controller events of :class:`guidance.control.nav_hold.CovarianceHold`
#: that raise and lower the hold (its :meth:`~guidance.control.nav_hold.CovarianceHold.update`).
HOLD_RAISED, HOLD_LIFTED = "navigation hold: ", "navigation hold lifted at"
_RAISED_TAIL = "until the estimate converges"
#: Shading of each kind of window: label, colour.
_WINDOW_STYLE = {"outage": ("pose outage", "0.6"), "burst": ("outlier burst", "tab:purple"),
                 "hold": ("navigation hold", "tab:orange")}


def hold_intervals(events: Iterable[Mapping[str, Any]], t_end: float) -> list[tuple[float, float]]:
    """The ``[t_raised, t_lifted]`` intervals [s] of the covariance-driven hold in a run's
    events (``events.jsonl`` rows: ``kind``, ``t_s``, ``message``); a hold still raised at
    the end closes at ``t_end``."""
    out: list[tuple[float, float]] = []
    since: float | None = None
    for ev in events:
        if ev.get("kind") != "controller_event":
            continue
        msg, t = str(ev.get("message", "")), float(ev.get("t_s", math.nan))
        if since is None and msg.startswith(HOLD_RAISED) and msg.endswith(_RAISED_TAIL):
            since = t
        elif since is not None and msg.startswith(HOLD_LIFTED):
            out.append((since, t))
            since = None
    if since is not None:
        out.append((since, float(t_end)))
    return out


def navigation_windows(pose: Any, events: Iterable[Mapping[str, Any]] = (),
                       t_end: float = math.inf) -> list[tuple[float, float, str]]:
    """``(t0, t1, kind)`` of every window :func:`plot_navigation` shades: ``outage`` and
    ``burst`` from a :class:`~guidance.navigation.config.PoseSensorModel`'s
    ``outages_s`` / ``outlier_bursts_s``, ``hold`` from the run's events
    (:func:`hold_intervals`)."""
    out = [(a, b, "outage") for a, b in pose.outages_s]
    out += [(a, b, "burst") for a, b in pose.outlier_bursts_s]
    out += [(a, b, "hold") for a, b in hold_intervals(events, t_end)]
    return out


def _shade(ax: Any, windows: Sequence[tuple[float, float, str]], t_max: float) -> None:
    seen: set[str] = set()
    for a, b, kind in windows:
        if a > t_max:
            continue
        label, color = _WINDOW_STYLE[kind]
        ax.axvspan(a, min(b, t_max), color=color, alpha=0.12, lw=0,
                   label=label if label not in seen else None)
        seen.add(label)


def plot_navigation(table: Arr, path: Path, title: str = "", gate: float | None = None,
                    windows: Sequence[tuple[float, float, str]] = ()) -> Path:
    """Write the figure (module docstring) of the estimator's ``table`` to ``path``
    (atomically); ``gate`` is the NIS threshold drawn (``None``: not drawn); ``windows``
    the ``(t0 [s], t1 [s], kind)`` intervals shaded on every panel (kind ``outage``,
    ``burst`` or ``hold``; :func:`navigation_windows`)."""
    bad = sorted({w[2] for w in windows} - set(_WINDOW_STYLE))
    if bad:
        from dynamics.errors import ModelParameterError

        raise ModelParameterError(f"plot_navigation: window kinds {bad} are not known; "
                                  f"valid kinds: {sorted(_WINDOW_STYLE)}")
    c = {n: i for i, n in enumerate(COLUMNS)}
    tab = np.asarray(table, dtype=float).reshape(-1, len(COLUMNS))
    t = tab[:, c["t_s"]]
    t_max = float(np.max(t)) if t.size else 0.0
    fig = Figure(figsize=(14.0, 11.0))
    for p, (block, label, scale) in enumerate(_PANELS):
        ax = fig.add_subplot(4, 2, p + 1)
        for i, a in enumerate("xyz"):
            e = scale * tab[:, c[f"err_{block}_{a}"]]
            s = 3.0 * scale * tab[:, c[f"sigma_{block}_{a}"]]
            ax.plot(t, e, color=_COLORS[i], lw=0.9, label=f"{a} error")
            ax.plot(t, s, color=_COLORS[i], lw=0.7, ls="--", alpha=0.7)
            ax.plot(t, -s, color=_COLORS[i], lw=0.7, ls="--", alpha=0.7)
        ax.plot([], [], color="0.4", ls="--", label="±3 sigma")
        _shade(ax, windows, t_max)
        ax.set_title(label, fontsize=10)
        ax.grid(True, alpha=0.3)
        if p == 0:
            ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax = fig.add_subplot(4, 2, 7)
    status = tab[:, c["pose_status"]]
    nis = tab[:, c["nis"]]
    dof = tab[:, c["nis_dof"]]
    for code, name, marker, color in ((POSE_STATUS["accepted"], "accepted", ".", "tab:blue"),
                                      (POSE_STATUS["rejected"], "gated out", "x", "tab:red")):
        sel = status == code
        ax.semilogy(t[sel], np.maximum(nis[sel], 1e-3), marker, color=color, ms=4,
                    label=f"NIS, {name} ({int(sel.sum())})")
    m = int(np.nanmax(dof)) if np.any(np.isfinite(dof)) else 6
    lo, hi = chi2.ppf([0.025, 0.975], m)
    ax.axhspan(lo, hi, color="tab:green", alpha=0.12, label=f"95 % of chi2({m})")
    _shade(ax, windows, t_max)
    if gate is not None:
        ax.axhline(gate, color="tab:red", lw=1.0, ls="-.", label=f"gate {gate:.3g}")
    ax.set_xlabel("t [s]")
    ax.set_title("normalised innovation squared", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    ax = fig.add_subplot(4, 2, 8)
    ax.semilogy(t, np.maximum(tab[:, c["nees"]], 1e-3), color="tab:purple", lw=0.9,
                label=f"NEES (mean {np.nanmean(tab[:, c['nees']]):.3g})")
    lo, hi = chi2.ppf([0.025, 0.975], 18)
    ax.axhspan(lo, hi, color="tab:green", alpha=0.12, label="95 % of chi2(18)")
    _shade(ax, windows, t_max)
    ax.set_xlabel("t [s]")
    ax.set_title("normalised estimation error squared (vs the truth)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    fig.suptitle((title + " — " if title else "") + "navigation: estimation errors, NIS, NEES")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return save_figure(fig, path)
