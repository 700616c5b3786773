"""Closed loop: Hume stands on the planarizer under WBOSC with the full world (physics outcomes)."""
import numpy as np
import pytest

from wbosc.experiments import stand


@pytest.fixture(scope="module")
def ten_seconds():
    log, timing, fell, _ = stand.simulate(seed=0, duration=10.0)
    return log, stand.metrics_from_log(log, timing, fell, stand.stand_config()["support_time"])


def test_stand_holds_ten_seconds(ten_seconds):
    log, m = ten_seconds
    assert not m["fell"] and m["duration_s"] == pytest.approx(10.0, abs=1e-3)
    assert m["max_orientation_error_rad"] <= 0.05
    assert m["foot_slip_max_m"] < 0.002
    assert m["com_height_error_rms_m"] < 0.01
    # both feet stay loaded all along (dual support really is dual)
    fz = log["foot_force"][:, [2, 5]]
    assert fz[log["time"][:, 0] > 0.4].min() > 20.0


def test_internal_force_tracks_its_reference(ten_seconds):
    log, m = ten_seconds
    rel = log["robot_released"] > 0.5
    err = log["robot_internal_force_measured"][rel] - log["robot_internal_force_ref"][rel]
    assert np.sqrt(np.mean(err[500:] ** 2)) < 3.0  # N, against a 30 N reference


def test_backward_push_of_ten_newton_seconds_is_survived():
    pushes = [{"start": 1.0, "duration": 0.3, "force": [-10.0 / 0.3, 0.0, 0.0]}]  # 10 N s over 0.3 s
    log, timing, fell, _ = stand.simulate(seed=1, duration=3.0, pushes=pushes)
    m = stand.metrics_from_log(log, timing, fell, stand.stand_config()["support_time"])
    assert not m["fell"]
    assert m["max_orientation_error_rad"] <= 0.05
    assert m["foot_slip_max_m"] < 0.005
    t = log["time"][:, 0]
    assert np.abs(log["com_position"][t > 2.5, 0] - log["robot_des_com_x"][t > 2.5]).max() < 0.01  # recovered
