"""The navigation layer on the truth plant (guidance.navigation.estimator): predict-only
through a faulted window, latency by re-processing, outliers gated out, and the estimate a
:class:`RelativeState` near the truth."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from dynamics.batched import quat_conj, quat_log, quat_mul
from dynamics.errors import ModelParameterError
from guidance.apps.missions.run import build_plant
from guidance.navigation.config import NavigationConfig, NavigationMode, PoseSensorModel
from guidance.navigation.estimator import COLUMNS, POSE_STATUS, NavigationEstimator
from guidance.navigation.models import NavigationModel
from guidance.plant.state import RelativeState
from guidance.scenario import load_scenario, scenario_from_dict
from guidance.scenario.closed_loop import closed_loop_config

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "docking_tumbling.toml"
STEPS = 40


@pytest.fixture(scope="module")
def recorded() -> tuple[list[RelativeState], NavigationConfig, NavigationModel]:
    """The truth of the shipped scenario's plant drifting for 40 s (zero command)."""
    scenario = load_scenario(SCENARIO)
    config = closed_loop_config(scenario)
    plant = build_plant(config, scenario)
    truths = []
    for _ in range(STEPS):
        truths.append(plant.relative_state())
        plant.step(np.zeros(6), 1.0)
    model = NavigationEstimator.for_plant(config.navigation, build_plant(config, scenario),
                                          1.0, 0).ekf.model
    return truths, config.navigation, model


def _fly(nav: NavigationConfig, model: NavigationModel, truths: list[RelativeState],
         hook=None, seed: int = 11) -> NavigationEstimator:
    """Feed the recorded truth through sensors, hook and filter (one model for all: the
    same nominal mass properties and mean motion as ``for_plant`` builds)."""
    est = NavigationEstimator(nav, model, 1.0, seed)
    for k, truth in enumerate(truths):
        raw = est.measure(k, truth)
        est.estimate(k, hook(k, raw) if hook else raw, truth)
        est.record_command(np.zeros(6))
    return est


def _no_pose(k: int, m: RelativeState) -> RelativeState:
    """A fault hook (``PlantInputs.measurement_hook`` signature): the pose lost from 15 to
    24 s, the star tracker and gyro kept."""
    if 15 <= k < 25:
        return m._replace(rho=np.full(3, np.nan), q_target_to_lvlh=np.full(4, np.nan))
    return m


def test_faulted_window_is_predict_only_and_recovers(recorded) -> None:
    """The shipped scenario's navigation is the EKF; a fault hook that blanks the pose for
    10 s makes those samples dropouts (predict only): the position and target-attitude
    sigmas grow at each of them, the first pose after the window shrinks them, and the
    estimation errors stay within 3 sigma throughout."""
    truths, nav, model = recorded
    assert nav.mode is NavigationMode.EKF
    est = _fly(nav, model, truths, _no_pose)
    tab = est.table()
    c = {n: i for i, n in enumerate(COLUMNS)}
    status = tab[:, c["pose_status"]]
    assert np.all(status[15:25] == POSE_STATUS["dropout"])
    assert np.all(status[25:] != POSE_STATUS["dropout"])
    sig_p = np.linalg.norm(tab[:, [c[f"sigma_rho_{a}"] for a in "xyz"]], axis=1)
    sig_a = np.linalg.norm(tab[:, [c[f"sigma_th_t_{a}"] for a in "xyz"]], axis=1)
    assert np.all(np.diff(sig_p[14:25]) > 0) and np.all(np.diff(sig_a[14:25]) > 0)
    assert sig_p[25] < 0.5 * sig_p[24] and sig_a[25] < 0.5 * sig_a[24]
    for block in ("rho", "th_t", "Om_t"):
        e = tab[5:, [c[f"err_{block}_{a}"] for a in "xyz"]]
        s = tab[5:, [c[f"sigma_{block}_{a}"] for a in "xyz"]]
        assert np.mean(np.abs(e) <= 3 * s) > 0.97, block
    assert est.summary()["dropouts"] == 10


def test_latency_is_reprocessing_at_the_measurement_time(recorded) -> None:
    """With a 2-sample latency the estimate at t_k equals, to round-off, that of a filter
    without latency that saw the same sensor samples up to t_{k-2} (the samples of t_{k-1}
    and t_k withheld): the late sample is applied at its own time and re-predicted."""
    truths, nav, model = recorded
    late = dataclasses.replace(nav, pose=dataclasses.replace(nav.pose, latency_s=2.0))
    a = _fly(late, model, truths)
    k_end = len(truths) - 1
    b = _fly(nav, model, truths, lambda k, m: m if k <= k_end - 2 else m._replace(
        rho=np.full(3, np.nan), q_target_to_lvlh=np.full(4, np.nan)))
    assert np.allclose(a.ekf.x, b.ekf.x, rtol=0, atol=1e-9)
    assert np.allclose(a.ekf.P, b.ekf.P, rtol=1e-7, atol=1e-15)
    c = _fly(nav, model, truths)  # and the latency costs accuracy: c saw 2 more samples
    assert np.trace(c.ekf.P[0:3, 0:3]) < np.trace(a.ekf.P[0:3, 0:3])


def test_outliers_are_gated_out(recorded) -> None:
    """A sensor with 20 % outliers of 1 m / 10 deg (1 sigma): every injected outlier is
    rejected by the NIS gate and the estimate stays within 5 cm and 1 deg of the truth."""
    truths, nav, model = recorded
    noisy = dataclasses.replace(nav, pose=dataclasses.replace(
        nav.pose, outlier_probability=0.2, outlier_sigma_m=1.0,
        outlier_sigma_rad=np.radians(10.0)))
    est = _fly(noisy, model, truths)
    s = est.summary()
    assert s["sensor_outliers_injected"] >= 4
    assert s["updates_rejected"] >= s["sensor_outliers_injected"] - 1  # a tiny draw may pass
    assert s["updates_rejected"] <= s["sensor_outliers_injected"] + 1
    assert s["final_position_error_m"] < 0.05 and s["final_target_attitude_error_deg"] < 1.0
    est_state = est.current(truths[-1].t)
    q_err = quat_mul(quat_conj(est_state.q_target_to_lvlh), truths[-1].q_target_to_lvlh)
    assert np.degrees(np.linalg.norm(quat_log(q_err))) < 1.0


def test_range_bearing_tracks_the_translation(recorded) -> None:
    """Range and bearing only (0.1 deg): the relative position converges to the sensor's
    accuracy at 61 m (~0.1 deg x 61 m = 11 cm per bearing axis), the velocity to cm/s."""
    truths, nav, model = recorded
    rb = dataclasses.replace(nav, pose=PoseSensorModel(kind="range_bearing",
                                                       position_sigma_m=0.01,
                                                       bearing_sigma_rad=np.radians(0.1)))
    est = _fly(rb, model, truths)
    x = est.current(truths[-1].t)
    assert np.linalg.norm(x.rho - truths[-1].rho) < 0.3
    assert np.linalg.norm(x.rho_dot - truths[-1].rho_dot) < 0.02
    assert est.summary()["nis_dof"] == 3


def test_a_first_sample_outlier_is_recovered_by_reinitialising(recorded) -> None:
    """The first pose sample 2.7 m off (an outlier, as in run 63 of a 69-run campaign on
    the shipped scenario, which then gated out 598 of 600 samples and never docked): it
    initialises the filter, the good samples after it are gated out, and after
    ``reinitialize_after`` (5) consecutive rejections the filter restarts from the newest
    sample and tracks (final position within 5 cm, target attitude within 1 deg); with
    re-initialisation off (0) the later samples stay gated out (measured: 38 of 39, the
    position 5.6 m off at the end)."""
    truths, nav, model = recorded

    def first_outlier(k: int, m: RelativeState) -> RelativeState:
        return m._replace(rho=m.rho + np.array([2.7, 0.5, 0.0])) if k == 0 else m

    est = _fly(nav, model, truths, first_outlier)
    s = est.summary()
    assert s["reinitializations"] == 1 and s["updates_rejected"] == 5
    assert s["final_position_error_m"] < 0.05 and s["final_target_attitude_error_deg"] < 1.0
    never = dataclasses.replace(nav, estimator=dataclasses.replace(nav.estimator,
                                                                   reinitialize_after=0))
    stuck = _fly(never, model, truths, first_outlier).summary()
    assert stuck["reinitializations"] == 0
    assert stuck["updates_rejected"] >= 30 and stuck["final_position_error_m"] > 1.0


def test_an_outlier_burst_is_gated_out_without_a_restart_on_an_outlier(recorded) -> None:
    """``[navigation.pose] outlier_bursts_s``: every pose sample from 10 s to 17 s is an
    outlier (1 m / 10 deg, 1 sigma). All 8 are gated out and counted; though the streak is
    longer than ``reinitialize_after`` (5), the filter does not restart from one of them
    (consecutive outliers scatter: they fail the pair test that good samples of a lost
    track pass, as in the first-sample outlier test above), so it predicts through the
    burst (position error below 6 cm) and the first good sample is accepted. Measured:
    the error peaks at 4.5 cm; before the pair test the filter restarted on the outlier
    of 14 s and flew 1.48 m off for 5 s."""
    truths, nav, model = recorded
    raw = load_scenario(SCENARIO).raw
    raw["navigation"]["pose"]["outlier_bursts_s"] = [[10.0, 17.0]]
    burst = closed_loop_config(scenario_from_dict(raw, "burst.toml")).navigation
    assert burst.pose.outlier_bursts_s == ((10.0, 17.0),)
    assert dataclasses.replace(burst.pose, outlier_bursts_s=()) == nav.pose
    est = _fly(burst, model, truths)
    s = est.summary()
    assert s["pose_outlier_burst_samples"] == 8 and s["sensor_outliers_injected"] >= 8
    assert s["reinitializations"] == 0
    tab = est.table()
    c = {n: i for i, n in enumerate(COLUMNS)}
    status = tab[:, c["pose_status"]]
    assert np.all(status[10:18] == POSE_STATUS["rejected"])
    assert status[18] == POSE_STATUS["accepted"]
    err = np.linalg.norm(tab[:, [c[f"err_rho_{a}"] for a in "xyz"]], axis=1)
    assert np.max(err[10:]) < 0.06 and s["final_position_error_m"] < 0.05
    with pytest.raises(ModelParameterError, match="outlier_bursts_s"):
        PoseSensorModel(outlier_bursts_s=((17.0, 10.0),))
