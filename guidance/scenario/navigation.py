"""The ``[navigation]`` table of a docking scenario: sensors and EKF of the closed loop.

:func:`navigation_config` reads and validates it (the sections of
:data:`guidance.scenario.sections.NAVIGATION_SECTIONS`) into a
:class:`~guidance.navigation.config.NavigationConfig` (SI). Every error is one
:class:`~dynamics.errors.ScenarioError` naming the file and the key, including the
cross-checks against the loop (a pose rate or latency that is not a whole number of
``[closed_loop] sample_time_s``). Without the table the mode is ``ideal``.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any

from dynamics.errors import ArpoError, ScenarioError
from guidance.navigation.config import (
    CovarianceHoldSettings,
    EstimatorSettings,
    GyroModel,
    MheSettings,
    NavigationConfig,
    PoseSensorModel,
    StarTrackerModel,
)
from guidance.scenario.schema import read_section
from guidance.scenario.sections import NAVIGATION_SECTIONS

__all__ = ["navigation_config"]

_TOP = NAVIGATION_SECTIONS[0]
_SUBS = {s.name.split(".", 1)[1]: s for s in NAVIGATION_SECTIONS[1:]}


def _loc(source: str, where: str) -> str:
    return f"{source}: {where}" if source else where


def navigation_config(raw: Mapping[str, Any], source: str,
                      sample_time_s: float) -> NavigationConfig:
    """``[navigation]`` of the scenario dictionary ``raw`` (module docstring).

    Args:
        raw: the whole scenario (its ``navigation`` table is read).
        source: the file, for messages.
        sample_time_s: ``[closed_loop] sample_time_s`` [s].

    Raises:
        ScenarioError: a bad key (one line naming the file and ``[navigation.*] key``).
    """
    table = raw.get("navigation")
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{_loc(source, '[navigation]')} must be a table")
    for key, value in table.items():
        if isinstance(value, Mapping) and key not in _SUBS:
            hint = difflib.get_close_matches(key, list(_SUBS), n=1, cutoff=0.5)
            extra = f"; did you mean [navigation.{hint[0]}]?" if hint else ""
            raise ScenarioError(
                f"{_loc(source, '[navigation]')}: unknown table {key!r}{extra} (valid: "
                f"{', '.join(f'[navigation.{s}]' for s in _SUBS)})")
    top = read_section(table, _TOP, source)
    sub = {name: read_section(table.get(name), s, source) for name, s in _SUBS.items()}
    p, g, st, e = sub["pose"], sub["gyro"], sub["star_tracker"], sub["ekf"]
    try:
        pose = PoseSensorModel(
            kind=p["kind"], rate_hz=p["rate_hz"], position_sigma_m=p["position_sigma_m"],
            range_sigma_per_m=p["range_sigma_per_m"], attitude_sigma_rad=p["attitude_sigma_deg"],
            bearing_sigma_rad=p["bearing_sigma_deg"], position_bias_m=p["position_bias_m"],
            attitude_bias_rad=p["attitude_bias_deg"],
            dropout_probability=p["dropout_probability"],
            outlier_probability=p["outlier_probability"], outlier_sigma_m=p["outlier_sigma_m"],
            outlier_sigma_rad=p["outlier_sigma_deg"], latency_s=p["latency_s"],
            outages_s=_pairs(p["outages_s"]),
            outlier_bursts_s=_pairs(p["outlier_bursts_s"]))
    except ArpoError as exc:
        raise ScenarioError(f"{_loc(source, '[navigation.pose]')}: {exc}") from exc
    for key, check in (("rate_hz", pose.period_samples), ("latency_s", pose.latency_samples)):
        try:
            check(sample_time_s)
        except ArpoError as exc:
            raise ScenarioError(f"{_loc(source, f'[navigation.pose] {key}')}: {exc}") from exc
    gyro = GyroModel(g["arw_rad_s_sqrt_hz"], g["bias_rw_rad_s2_sqrt_hz"],
                     g["initial_bias_deg_s"])
    star = StarTrackerModel(st["sigma_deg"])
    ekf = EstimatorSettings(
        accel_psd_m2_s3=e["accel_psd_m2_s3"],
        target_alpha_psd_rad2_s3=e["target_alpha_psd_rad2_s3"],
        chaser_alpha_psd_rad2_s3=e["chaser_alpha_psd_rad2_s3"],
        gate_probability=e["gate_probability"],
        initial_velocity_sigma_m_s=e["initial_velocity_sigma_m_s"],
        initial_rate_sigma_rad_s=e["initial_rate_sigma_deg_s"],
        initial_bias_sigma_rad_s=e["initial_bias_sigma_deg_s"],
        n_substeps=e["n_substeps"], reinitialize_after=e["reinitialize_after"])
    m, h = sub["mhe"], sub["hold"]
    mhe = MheSettings(m["window"], m["every"], m["observable_sigma"], m["prior_sigma_log"])
    hold = CovarianceHoldSettings(h["position_sigma_m"], h["attitude_sigma_deg"],
                                  h["resume_fraction"])
    return NavigationConfig(top["mode"], pose, gyro, star, ekf, top["seed"], mhe, hold)


def _pairs(flat: Any) -> tuple[tuple[float, float], ...]:
    """``[t0, t1, t2, t3, ...]`` (SI, even length: the key's sizes) as windows."""
    if flat is None:
        return ()
    v = [float(x) for x in flat]
    return tuple((v[i], v[i + 1]) for i in range(0, len(v), 2))
