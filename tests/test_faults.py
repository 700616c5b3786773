"""Faults a real robot sees ([faults] in the world configuration) and the robot's reaction, in
short stepping runs of the realistic world (experiments/balance.py simulate): did it detect the
fault, when, and did it keep stepping, or reach the safe state without flailing."""
import numpy as np
import pytest

from wbosc.experiments import balance
from wbosc.sim import world as W

START = 1.5  # s: the robot has been stepping for 1.2 s


def stepping(faults, duration, seed=0, params=None):
    log, timing, fell, steps = balance.simulate("realistic", seed=seed, duration=duration, world={"faults": faults},
                                                params=params)
    return log, fell, W.outcome_metrics(W.last_simulation())


def detected(m, name):
    return [(e["where"], e["time_s"]) for e in m["faults_detected"] if e["name"] == name]


def steps_between(log, t0, t1):
    t = log["time"][:, 0]
    s = log["robot_steps"]
    return s[np.searchsorted(t, t1) - 1] - s[np.searchsorted(t, t0)]


def tilt(log):
    w, x, y, z = log["base_quaternion_wxyz"].T
    return np.arccos(np.clip(1 - 2 * (x ** 2 + y ** 2), -1, 1))


def kept_stepping(log, fell, t0, t1, min_steps):
    """No fall, steps all along (the step period is about 0.36 s), the torso within 0.2 rad of
    upright (unfaulted: 0.05)."""
    assert not fell
    assert steps_between(log, t0, t1) >= min_steps
    t = log["time"][:, 0]
    assert tilt(log)[t > 0.4].max() < 0.2


def assert_damping_only(log, t_safe):
    """No flailing: from the safe state on, every command is joint damping, τ = −3 q̇ (the world's
    true joint rates, differentiated from the 500 Hz log), taking energy out of the joints: the
    commands' positive work is below 1 % of their negative work. (Counted by samples instead, an
    unloaded leg's torque loop ringing at ~70 Hz puts a few percent of the samples, those near its
    rate's zero crossings, at a small positive power in the log's differentiated rates: 0.08 % of
    the work in the weak-knee run with the swing loops' deflection-rate damping.)"""
    t = log["time"][:, 0]
    after = t > t_safe + 0.004
    assert log["robot_safe_state"][after].all()
    cmd = log["torque_command"][after]
    dq = np.gradient(log["joint_position"], t, axis=0)[after]
    power = np.sum(cmd * dq, axis=1)
    assert power[power > 0].sum() < 0.01 * -power[power < 0].sum()
    assert np.sqrt(np.mean((cmd + 3.0 * dq) ** 2)) < 5.0


def orientation_error(log):
    """Angle between the robot's estimated torso orientation and the true one (rad)."""
    est = np.stack([log[f"robot_est_quat_{k}"] for k in "wxyz"], axis=1)
    true = log["base_quaternion_wxyz"]
    return 2 * np.arccos(np.clip(np.abs(np.sum(est * true, axis=1)), 0, 1))


def flag(log, name):
    from wbosc import _core
    return (log["robot_fault_flags"].astype(int) >> _core.fault_names().index(name)) & 1


def test_mocap_outage_propagates_on_the_gyro_and_keeps_stepping():
    log, fell, m = stepping({"mocap_outage": {"enabled": True, "start": START, "duration": 1.0}}, duration=3.5)
    assert [e["name"] for e in m["faults_injected"]] == ["mocap_outage"]
    (where, t_det), = detected(m, "mocap_outage")
    assert START + 0.1 <= t_det <= START + 0.125  # stale after 0.12 s without a usable frame
    kept_stepping(log, fell, START, START + 1.0, min_steps=2)
    assert steps_between(log, START + 1.0, 3.5) >= 2 and not m["safe_state"]
    t = log["time"][:, 0]
    assert flag(log, "mocap_outage")[(t > START + 0.2) & (t < START + 0.95)].all()
    assert not flag(log, "mocap_outage")[t > START + 1.05].any()  # frames again: cleared
    assert orientation_error(log)[t > 0.4].max() < 0.03  # the gyro carried the estimate through


def test_gyro_spike_is_rejected_and_stepping_goes_on():
    faults = {"gyro": {"enabled": True, "start": START, "duration": 0.05, "mode": "spike", "axis": "x", "value": 5.0}}
    log, fell, m = stepping(faults, duration=3.0)
    (where, t_det), = detected(m, "gyro_spike")
    assert where == "x" and START <= t_det <= START + 0.002  # the first sample of the spike
    kept_stepping(log, fell, START, 3.0, min_steps=3)
    assert tilt(log)[log["time"][:, 0] > 0.4].max() < 0.1
    assert not m["safe_state"] and detected(m, "gyro_saturation") == []
    t = log["time"][:, 0]
    assert not flag(log, "gyro_spike")[t > START + 0.06].any()  # accepted again after it
    # unrejected, 5 rad/s for 50 ms would turn the estimate by 0.25 rad
    assert orientation_error(log)[(t > START) & (t < START + 0.5)].max() < 0.03


def test_saturated_gyro_is_rejected_then_the_robot_goes_safe_without_flailing():
    faults = {"gyro": {"enabled": True, "start": START, "duration": 0.0, "mode": "saturate", "axis": "y", "value": 34.9}}
    log, fell, m = stepping(faults, duration=2.6)
    (where, t_det), = detected(m, "gyro_saturation")
    assert where == "y" and START <= t_det <= START + 0.002
    (reason, t_safe), = detected(m, "safe_state")
    assert reason == "gyro_failed" and t_det + 0.25 <= t_safe <= t_det + 0.252  # after gyro_reject_max
    assert m["safe_state"] and m["safe_state_time_s"] == t_safe
    t = log["time"][:, 0]
    assert steps_between(log, t_safe + 0.01, t[-1]) == 0  # no more stepping
    assert_damping_only(log, t_safe)
    assert np.abs(log["torque_command"][t > t_safe + 0.004]).max() < 20.0  # the robot sinks, limp


@pytest.mark.parametrize("foot, stuck", [("left", "open"), ("right", "closed")])
def test_stuck_contact_switch_is_flagged_and_stepping_goes_on(foot, stuck):
    faults = {"contact": {"enabled": True, "start": START, "foot": foot, "stuck": stuck}}
    log, fell, m = stepping(faults, duration=4.0)
    (where, t_det), = detected(m, f"contact_stuck_{stuck}")
    assert where == foot and START < t_det < START + 0.5  # within the next stance (open) or swing (closed)
    assert len(m["faults_detected"]) == 1  # nothing else
    kept_stepping(log, fell, START, 4.0, min_steps=6)


# (joint, freeze time, seed): each knee frozen at three times of its stance (the right leg stands
# while the left swings, about 1.46-1.82 s, the left one after), where a stance joint barely moves
# and the frozen angle goes unflagged longest, and each hip once
FROZEN = [("r_knee", 1.52, 0), ("r_knee", 1.60, 1), ("r_knee", 1.68, 2), ("l_knee", 1.88, 3),
          ("l_knee", 1.96, 4), ("l_knee", 2.04, 5), ("r_hip", 1.55, 6), ("l_hip", 1.90, 7)]


def test_frozen_encoder_is_flagged_replaced_across_the_spring_and_stepping_goes_on():
    """A frozen link encoder is flagged within 0.6 s (knees and hips, encoder-fault campaign: at
    most 0.41 s over 167 runs) and nothing else is; the robot keeps stepping on the substitute
    (motor angle minus deflection). Each step planned once: the handling of the encoder is under
    test here, not re-planning, which before the flag may re-plan on the frozen angle and whose
    cost the campaign measures (docs/experiments.md). Planned once the campaign kept 167 of 167
    knee and hip runs stepping; with the monitor's former bounds (encoder_slip 0.03 rad, a 5 ms
    rate filter) a right knee frozen in its stance fell in 19 of 21 runs. A count over eight runs,
    so that no one noise stream decides the survival."""
    kept = 0
    for joint, start, seed in FROZEN:
        log, fell, m = stepping({"encoder": {"enabled": True, "start": start, "joint": joint}}, duration=start + 2.5,
                                seed=seed, params={"replan_velocity_error": 0.0})
        (where, t_det), = detected(m, "encoder_frozen")
        assert where == joint and start < t_det < start + 0.6, (joint, start, t_det)
        assert len(m["faults_detected"]) == 1 or fell, m["faults_detected"]
        t = log["time"][:, 0]
        kept += (not fell and steps_between(log, start, t[-1]) >= 5 and tilt(log)[t > 0.4].max() < 0.2)
    assert kept >= 7, f"{kept} of {len(FROZEN)} kept stepping"


def test_halved_knee_torque_limit_is_beyond_what_stepping_demands():
    """Halved (75 N m), the right knee's limit stays above what stepping asks of it: the fault is
    harmless and, not showing in the tracking, undetected."""
    log, fell, m = stepping({"torque_limit": {"enabled": True, "start": START, "joint": "r_knee", "scale": 0.5}},
                            duration=3.5)
    t = log["time"][:, 0]
    assert np.abs(log["torque_command"][t > START, 5]).max() < 75.0
    kept_stepping(log, fell, START, 3.5, min_steps=5)
    assert m["faults_detected"] == []


def test_weak_knee_motor_is_detected_by_tracking_and_the_fall_ends_in_the_safe_state():
    """At a quarter of its limit (37.5 N m) the right knee cannot carry the stance: the spring
    torque misses the command, which the robot records; nothing can take over the torque on one
    point foot, the torso tips, and beyond the tilt bound the robot damps its joints.
    With the landing at the lifting's end (`early_landing_travel` off): with the default's early
    landing of wide steps the robot steps on for 0.7 s more, goes safe with both feet in the air,
    and the damping (3 N m s/rad on the measured rates, through the springs and the loop latency)
    then rings on the unloaded legs, up to 100 N m at the knee, until a foot lands: a defect of
    the safe state found and not yet fixed (docs/world.md, "Faults")."""
    log, fell, m = stepping({"torque_limit": {"enabled": True, "start": START, "joint": "r_knee", "scale": 0.25}},
                            duration=4.0, params={"early_landing_travel": -1.0})
    (where, t_det), *_ = detected(m, "torque_tracking")
    assert where == "r_knee" and START < t_det < START + 0.4
    (reason, t_safe), = detected(m, "safe_state")
    assert reason == "tilt" and t_safe > t_det
    t = log["time"][:, 0]
    assert tilt(log)[t <= t_safe].max() < 0.5  # it gave up on the way down, not on the ground
    assert_damping_only(log, t_safe)


@pytest.mark.parametrize("preset, seed", [("realistic", 0), ("realistic", 1), ("ideal", 0)])
def test_no_fault_no_detection(preset, seed):
    """The checks' bounds sit above what an unfaulted run shows (noise, dropouts, impacts; in the
    ideal world, noiseless readings that repeat and a torque sensor reading the ideal source)."""
    log, timing, fell, steps = balance.simulate(preset, seed=seed, duration=6.0)
    m = W.outcome_metrics(W.last_simulation())
    assert not fell and m["faults_injected"] == [] and m["faults_detected"] == [] and not m["safe_state"]
    assert not log["robot_fault_flags"].any()


def test_stand_rides_out_an_outage_and_goes_limp_on_a_failed_gyro():
    """The stand behaviour runs the same checks: through a 1 s outage it keeps standing (CoM held
    within 1 cm); with the gyro saturated it rejects it, then damps its joints."""
    from wbosc.experiments import stand

    log, timing, fell, _ = stand.simulate(seed=0, duration=3.0, world={"faults": {
        "mocap_outage": {"enabled": True, "start": 1.0, "duration": 1.0}}})
    m = W.outcome_metrics(W.last_simulation())
    assert not fell and [e["name"] for e in m["faults_detected"]] == ["mocap_outage"]
    t = log["time"][:, 0]
    assert np.abs(log["com_position"][t > 0.8, 0] - log["robot_des_com_x"][t > 0.8]).max() < 0.01
    log, timing, fell, _ = stand.simulate(seed=0, duration=2.0, world={"faults": {
        "gyro": {"enabled": True, "start": 1.0, "duration": 0.0, "mode": "saturate", "axis": "y", "value": 34.9}}})
    m = W.outcome_metrics(W.last_simulation())
    (reason, t_safe), = detected(m, "safe_state")
    assert reason == "gyro_failed" and 1.25 <= t_safe <= 1.252
    assert_damping_only(log, t_safe)


def test_innovations_show_a_frozen_encoder_in_the_odometry():
    """The estimator's position innovation (mocap against leg odometry, low-passed over 20 ms)
    stays below 1 mm in unfaulted stepping (0.17-0.47 mm max, seeds 0-2) and rises above 1.2 mm
    within 0.4 s of a frozen knee or hip encoder (1.6-23 mm). The velocity innovation (the two
    base velocities, each low-passed over 20 ms), on which re-planning is gated at 0.04 m/s, stays
    below 0.06 m/s unfaulted (0.036-0.046) and rises above that before the encoder is flagged
    (0.17 and 0.41 m/s)."""
    for seed in range(3):
        log, fell, m = stepping({}, duration=3.0, seed=seed)
        t = log["time"][:, 0]
        assert log["robot_position_innovation"][t > 0.5].max() < 1e-3
        assert log["robot_velocity_innovation"][t > 0.5].max() < 0.06
    for seed, (joint, start) in enumerate([("r_knee", 1.52), ("l_hip", 1.90)]):
        log, fell, m = stepping({"encoder": {"enabled": True, "start": start, "joint": joint}}, duration=start + 0.5,
                                seed=seed)
        t = log["time"][:, 0]
        inn = log["robot_position_innovation"]
        assert inn[(t > 0.5) & (t < start)].max() < 1e-3
        assert inn[(t > start) & (t < start + 0.4)].max() > 1.2e-3
        # above the unfaulted level before the flag, while the re-plans rest on the corrupted odometry
        (t_flag,) = [e["time_s"] for e in m["faults_detected"] if e["name"] == "encoder_frozen"]
        assert log["robot_velocity_innovation"][(t > start) & (t < t_flag)].max() > 0.06
