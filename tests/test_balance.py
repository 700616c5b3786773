"""Short closed-loop stepping runs (the long ones are experiments): physics outcomes."""
import numpy as np
import pytest

from wbosc.experiments import balance


@pytest.fixture(scope="module")
def ideal_20_steps():
    log, timing, fell, steps = balance.simulate("ideal", seed=0, duration=7.8)
    return log, balance.metrics_from_log(log, timing, fell, steps)


def test_unsupported_balancing_in_the_ideal_world(ideal_20_steps):
    log, m = ideal_20_steps
    assert not m["fell"] and m["steps"] >= 20
    assert m["max_orientation_error_rad"] <= 0.05
    assert m["max_com_height_error_m"] < 0.02
    # the PIP one-step prediction of the CoM at the switch is good to about a centimetre (Fig. 6b-c)
    assert m["planner_prediction_error_rms_m"] < 0.02
    # the impact assumption: the CoM velocity barely jumps at touchdown (Sec. V-C)
    assert m["touchdown_com_velocity_jump_rms_mps"] < 0.05


def test_feet_alternate_and_stay_apart(ideal_20_steps):
    log, _ = ideal_20_steps
    t = log["time"][:, 0]
    feet = log["foot_position"]
    gap = np.abs(feet[t > 0.5, 1] - feet[t > 0.5, 4])
    assert gap.min() > 0.04  # never collide or cross
    swing = log["robot_swing_left"]
    assert len(np.nonzero(np.diff(swing))[0]) >= 19


def test_walk_to_a_goal_in_the_ideal_world():
    log, timing, fell, steps = balance.simulate("ideal", duration=12.0, params={"goal": (0.4, 0.0)})
    assert not fell
    com = log["com_position"]
    t = log["time"][:, 0]
    assert np.hypot(com[t > 10, 0] - 0.4, com[t > 10, 1]).mean() < 0.1


def test_terrain_crossing_in_the_ideal_world():
    params = balance.terrain_params()  # the goal moves at 0.12 m/s to x = 2.2 m
    log, timing, fell, steps = balance.simulate("ideal", duration=14.0, params=params)
    c = balance.crossing(log)
    assert c["crossed_platform"]  # beyond the platform's far edge, standing
    end = balance.TERRAIN["start"] + balance.TERRAIN["length"]
    t = log["time"][:, 0]
    assert log["base_position"][t <= c["crossing_time_s"], 2].min() > 0.5  # no fall on the way
    # it climbed: the CoM surface followed the platform
    on_top = (log["com_position"][:, 0] > balance.TERRAIN["start"] + 0.2) & (log["com_position"][:, 0] < end - 0.2)
    assert on_top.any()
    assert (log["com_position"][on_top, 2] - log["com_position"][0, 2]).mean() > 0.05


def test_realistic_world_balances():
    """The realistic world (SEAs and PI torque loops, latency, sensor noise and bias, the
    estimator): 20 steps without falling, orientation within the paper's bound."""
    log, timing, fell, steps = balance.simulate("realistic", duration=7.8)
    m = balance.metrics_from_log(log, timing, fell, steps)
    assert not fell and steps >= 20
    assert m["max_orientation_error_rad"] <= 0.05  # the paper's bound (Fig. 6d)
    assert m["orientation_estimate_error_rms_rad"] < m["orientation_mocap_only_error_rms_rad"]
