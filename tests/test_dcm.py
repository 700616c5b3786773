"""The DCM step strategy in closed loop (physics outcomes; its rules on hand-built states are in
cpp/tests/test_stepping.cpp, its rates beside the phase-space planner's in the campaigns)."""
import numpy as np
import pytest

from wbosc import _core
from wbosc.experiments import balance

DCM = {"step_strategy": "dcm"}


@pytest.fixture(scope="module")
def ideal():
    log, timing, fell, steps = balance.simulate("ideal", seed=0, duration=10.0, params=DCM)
    return log, balance.metrics_from_log(log, timing, fell, steps)


def test_ideal_world_steps_and_the_feet_settle_at_the_nominal_width(ideal):
    """Undisturbed, the DCM law converges to its periodic gait: the feet's lateral distance at the
    touchdowns of the last steps equals DcmOptions::step_width to a centimetre."""
    log, m = ideal
    assert not m["fell"] and m["steps"] >= 25
    assert m["max_orientation_error_rad"] <= 0.05 and m["max_com_height_error_m"] < 0.02
    t, feet, phase = log["time"][:, 0], log["foot_position"], log["robot_phase"]
    touchdown = np.nonzero((phase[1:] == 5) & (phase[:-1] != 5))[0] + 1
    late = touchdown[t[touchdown] > 6.0]
    assert len(late) >= 8
    width = np.abs(feet[late, 1] - feet[late, 4])
    assert np.abs(width - _core.DcmOptions().step_width).max() < 0.01
    # the lateral sway is centred on the goal (y = 0) and the torso stays near it along x
    com = log["com_position"][t > 6.0]
    assert abs(com[:, 1].mean()) < 0.02 and np.abs(com[:, 0]).max() < 0.1


def test_realistic_world_balances_with_the_dcm_stepper():
    """SEAs, latency, sensor noise and the estimator: 20 steps, the paper's tilt bound."""
    log, timing, fell, steps = balance.simulate("realistic", duration=8.2, params=DCM)
    m = balance.metrics_from_log(log, timing, fell, steps)
    assert not fell and steps >= 20
    assert m["max_orientation_error_rad"] <= 0.05


@pytest.mark.slow
def test_a_sideways_push_is_answered_by_a_wider_step():
    """An 8 N s push to the left as the left foot lifts (the first left lifting after 3 s of the
    undisturbed run; ideal world): the DCM stepper puts that foot down far out (the step is
    clamped by the reach box) and keeps stepping."""
    base, *_ = balance.simulate("ideal", seed=0, duration=5.0, params=DCM)
    t, phase, left = base["time"][:, 0], base["robot_phase"], base["robot_swing_left"]
    lifts = np.nonzero((phase[1:] == 3) & (phase[:-1] != 3))[0] + 1
    start = float(t[next(i for i in lifts if t[i] > 3.0 and left[i] == 1)])
    push = [{"start": start, "duration": 0.1, "force": [0.0, 80.0, 0.0]}]
    log, timing, fell, steps = balance.simulate("ideal", seed=0, duration=5.0, pushes=push, params=DCM)
    assert not fell and steps >= 10
    after = (t > start) & (t < start + 0.6)
    gap = np.abs(log["foot_position"][after, 1] - log["foot_position"][after, 4]).max()
    base_gap = np.abs(base["foot_position"][after, 1] - base["foot_position"][after, 4]).max()
    assert gap > base_gap + 0.2
    assert log["robot_plan_clamped"][after].max() == 1
