"""Balancing on the disjointed terrain (Sec. VI-B), short versions: physics outcomes."""
import numpy as np
import pytest

from wbosc.experiments import stand, wedge


def metrics(variant, duration):
    log, timing, fell, _ = wedge.simulate(variant, seed=0, duration=duration)
    return log, wedge.wedge_metrics(log, timing, fell, stand.stand_config()["support_time"])


@pytest.fixture(scope="module")
def hold45():
    return metrics("hold", 3.0)


def test_45_degrees_with_feedback_stays_up_without_slipping(hold45):
    log, m = hold45
    assert not m["fell"]
    assert m["foot_slip_max_m"] <= 0.005
    assert m["com_tracking_error_max_m"] <= 0.02          # the paper's bound
    assert m["internal_force_error_ratio_rms"] < 0.20
    assert m["contact_violation_fraction"] == 0.0
    # both feet really push into their panels (true contact forces, not the model)
    fz = log["foot_force"][log["time"][:, 0] > 0.5][:, [2, 5]]
    assert fz.min() > 20.0


def test_measured_internal_force_agrees_with_the_true_one(hold45):
    _, m = hold45
    assert m["internal_force_measured_vs_true_rms_n"] < 5.0  # N, for a 100 N reference
    assert abs(m["internal_force_true_mean_n"] - 100.0) < 10.0


def test_statics_reference_is_reported_and_physical(hold45):
    _, m = hold45
    # method 1 puts the contact forces along the 45° panel normals: about the weight in the model
    assert 150.0 < m["internal_force_statics_method1_n"] < 400.0


def test_feedback_beats_feedforward_on_20_degrees():
    _, ff = metrics("ff20", 2.5)
    _, fb = metrics("fb20", 2.5)
    assert not ff["fell"] and not fb["fell"]
    assert ff["internal_force_error_ratio_rms"] > 0.03  # the detuned torque loops do cost accuracy
    # K_F = 2 should divide the error by about 1 + K_F = 3
    assert fb["internal_force_error_ratio_rms"] < 0.5 * ff["internal_force_error_ratio_rms"]


def test_ellipse_tracking_within_two_centimetres():
    _, m = metrics("ellipse", 4.6)  # one period after the start
    assert not m["fell"] and m["com_tracking_error_max_m"] <= 0.02 and m["foot_slip_max_m"] <= 0.005


def test_impedance_with_pushes_does_not_fall_or_slip():
    log, m = metrics("impedance", 5.0)
    assert not m["fell"] and m["foot_slip_max_m"] <= 0.005
    t = log["time"][:, 0]
    # soft horizontally: the backward push moves the CoM by centimetres, then it returns
    dx = log["com_position"][:, 0] - log["robot_des_com_x"]
    assert dx[(t > 2.0) & (t < 2.6)].min() < -0.01
    assert np.abs(dx[t > 3.7]).max() < 0.01


@pytest.mark.parametrize("method", ["statics", "qp"])
def test_method_computed_at_release_holds_the_45_degree_wedge_with_feedback(method):
    """Methods 1 and 2 recomputed every tick, with K_F = 2, feed back into themselves through the
    task torques on the 45° wedge (docs/experiments.md); computed once at the release and then
    commanded, the robot stands on the reference it computed, which stays constant."""
    log, timing, fell, _ = wedge.simulate("hold", seed=0, duration=3.0, overrides={
        "internal_force_method": method, "internal_force_at_release": True})
    m = wedge.wedge_metrics(log, timing, fell, stand.stand_config()["support_time"])
    assert not m["fell"] and m["foot_slip_max_m"] <= 0.005
    rel = log["robot_released"] > 0.5
    ref = log["robot_internal_force_ref"][rel][1:]
    assert np.ptp(ref) == 0.0 and 100.0 < ref[0] < 400.0  # N: one value, about the weight along the normals
    if method == "statics":
        assert ref[0] == m["internal_force_statics_method1_n"]
    assert m["internal_force_true_error_ratio_rms"] < 0.05  # the true force tracks it
