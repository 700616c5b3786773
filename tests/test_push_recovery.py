"""A short push campaign as a regression test: the realistic stepping robot recovers from 0.1 s
pushes of up to 3.3 N s in any direction at any time of the step. The 1000-run push-envelope
campaign measured 99.7 % there with the default's re-planning (98.3-99.9 %; 98.2 % with the
former 0.06 s cut-off, 96.4 % planned once, docs/experiments.md), so at least 53 of 60 must
recover: at a true rate of 99.7 % this fails with P ≈ 1e-11 (at 98.2 %: 1e-5, at 96.4 %: 0.001),
a regression to 85 % passes it with P ≈ 0.3, to 80 % with P ≈ 0.07. The runs are drawn by the
campaign seed, not chosen."""
import json
import subprocess
import sys

import pytest

SPEC = """
[campaign]
name = "push-regression"
experiment = "balance"
variant = "realistic"
runs = 60
seed = 11
duration = 5.5

[factors.impulse]
key = "push.impulse"
distribution = "uniform"
low = 0.0
high = 3.3

[factors.direction]
key = "push.direction_deg"
distribution = "uniform"
low = 0.0
high = 360.0

[factors.push_start]
key = "push.start"
distribution = "uniform"
low = 2.0
high = 2.354

[factors.push_duration]
key = "push.duration"
grid = [0.1]
"""


@pytest.mark.slow
def test_pushes_below_3_3_newton_seconds_are_recovered(tmp_path):
    spec = tmp_path / "push.toml"
    spec.write_text(SPEC)
    out = tmp_path / "campaign"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "campaign", "run", str(spec), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 60 and all(row["status"] in ("success", "failure") for row in rows)
    recovered = sum(row["status"] == "success" for row in rows)
    failed = [(round(row["impulse"], 2), round(row["direction"]), round(row["push_start"], 3))
              for row in rows if row["status"] != "success"]
    assert recovered >= 53, failed


def _plans(log):
    """(time, footstep x, y, swing_left) of every plan, in order (balance.plan_samples: not the
    lift-off plans)."""
    from wbosc.experiments import balance

    pt = log["robot_plan_time"]
    return [(pt[i], log["robot_plan_foot_x"][i], log["robot_plan_foot_y"][i], log["robot_swing_left"][i])
            for i in balance.plan_samples(log)]


def test_a_push_after_the_plan_is_answered_by_the_step_under_way():
    """Re-planning in the landing (`replan_velocity_error` 0.1 m/s): an undisturbed run is planned exactly as with re-planning off (the
    CoM velocity stays within the plan's own prediction), and a sideways push that begins just
    after a step was planned moves that step's footstep the way the push goes before the foot
    lands; with re-planning off the foot lands where it was planned."""
    import numpy as np

    from wbosc.experiments import balance

    on, off = {"replan_velocity_error": 0.1}, {"replan_velocity_error": 0.0}
    quiet, *_ = balance.simulate("realistic", seed=0, duration=3.0, params=on)
    still, *_ = balance.simulate("realistic", seed=0, duration=3.0, params=off)
    assert np.array_equal(quiet["com_position"], still["com_position"])
    plans = _plans(quiet)
    assert len(plans) == len(_plans(still))
    # the first plan after 2 s with the left foot swinging: push left (+y) 5 ms after it
    t_plan, _, y_plan, _ = next(p for p in plans if p[0] > 2.0 and p[3] > 0.5)
    push = [{"start": t_plan + 0.005, "duration": 0.1, "force": [0.0, 30.0, 0.0]}]
    pushed, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push, params=on)
    again = [p for p in _plans(pushed) if t_plan < p[0] < t_plan + 0.15]
    assert again, "no re-plan after the push"
    assert again[-1][2] > y_plan + 0.02  # the left foot lands at least 2 cm further left
    pushed_off, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push, params=off)
    assert not [p for p in _plans(pushed_off) if t_plan < p[0] < t_plan + 0.15]


def _replans(log, after):
    """Times of the plans made in a landing (re-plans) after `after`: the phase is read at the last
    log sample before the plan (the sample that shows it may already be in the next phase)."""
    import numpy as np

    from wbosc.experiments import balance

    pt, phase, t = log["robot_plan_time"], log["robot_phase"], log["time"][:, 0]
    return [pt[i] for i in balance.plan_samples(log)
            if pt[i] > after and phase[max(int(np.searchsorted(t, pt[i])) - 1, 0)] == 4]


def test_no_re_plan_once_a_sensor_the_estimate_rests_on_is_flagged():
    """With the left hip's encoder frozen (flagged within a few steps) the velocity comes from its
    substitute across the spring: the push that re-plans the step under way in the unfaulted run
    re-plans nothing once the encoder is flagged."""
    import numpy as np

    from wbosc.experiments import balance
    from wbosc.sim import world as W

    on = {"replan_velocity_error": 0.1}
    quiet, *_ = balance.simulate("realistic", seed=0, duration=3.0, params=on)
    t_plan = next(p[0] for p in _plans(quiet) if p[0] > 2.0 and p[3] > 0.5)
    push = [{"start": t_plan + 0.005, "duration": 0.1, "force": [0.0, 30.0, 0.0]}]
    pushed, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push, params=on)
    assert _replans(pushed, t_plan)  # the push is answered by a re-plan
    frozen = {"faults": {"encoder": {"enabled": True, "start": 1.5, "joint": "l_hip"}}}
    log, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push, params=on, world=frozen)
    (t_det,) = [e["time_s"] for e in W.outcome_metrics(W.last_simulation())["faults_detected"]
                if e["name"] == "encoder_frozen"]
    assert t_det < t_plan
    # the faulted run does meet the push in a landing, and the push moves its CoM sideways by more
    # than the re-plan bound (0.1 m/s) there: a re-plan would be due (the build before the block
    # re-planned this run at 2.41 s)
    t = log["time"][:, 0]
    during = (t > t_plan) & (t < t_plan + 0.12)
    assert (log["robot_phase"][during] == 4).any()
    vy = log["robot_est_com_vy"]
    assert np.ptp(vy[during]) > 0.1
    assert _replans(log, t_det) == []


def test_a_push_late_in_the_landing_is_answered_before_the_nominal_switch():
    """A sideways push in the last 0.09 s of the left leg's landing leaves the plan's prediction by
    the re-plan bound only about 0.04 s before the nominal switch: the default (`replan_until` 0)
    re-plans then and the foot lands at least 3 cm further left; with the former 0.06 s cut-off
    nothing re-plans and the foot lands where it was planned."""
    import numpy as np

    from wbosc import _core
    from wbosc.experiments import balance

    quiet, *_ = balance.simulate("realistic", seed=0, duration=3.0)
    t_plan, _, y_plan, _ = next(p for p in _plans(quiet) if p[0] > 2.0 and p[3] > 0.5)
    # the plan comes at plan_fraction (70 %) of the lifting; then the rest of it and the landing
    pl = balance.robot_config()["timing"]
    switch = t_plan + (1.0 - _core.ReplanOptions().plan_fraction) * pl["lifting"] + pl["landing"]
    push = [{"start": switch - 0.085, "duration": 0.1, "force": [0.0, 50.0, 0.0]}]

    def touchdown_y(log):
        t, phase = log["time"][:, 0], log["robot_phase"]
        k = np.nonzero((t > t_plan) & (phase == 5))[0][0]
        return log["foot_position"][k, 1]

    log, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push)
    assert [p for p in _replans(log, t_plan) if switch - 0.06 < p < switch + 0.05]
    assert touchdown_y(log) > y_plan + 0.03
    old, *_ = balance.simulate("realistic", seed=0, duration=3.0, pushes=push,
                               params={"replan_until": 0.06, "replan_consistency": 0.0})
    assert [p for p in _replans(old, t_plan) if p < switch + 0.05] == []
    assert abs(touchdown_y(old) - y_plan) < 0.02


def test_no_re_plan_while_the_odometry_and_the_motion_capture_disagree():
    """Between a frozen hip encoder and its flag the leg odometry's velocity is wrong, and it leaves
    the plan's prediction: without the consistency check (`replan_consistency` 0) the step is
    re-planned from it. The motion capture does not see that velocity, so with the check (the
    default, 0.04 m/s) no re-plan starts before the flag. Four freezes: the first four hip freezes
    of the `encoder-fault` campaign, in run order, that re-plan before the flag without the check
    (runs 17, 23, 25, 27); at most one may differ (run 17 re-plans with it too: of the first eight
    such runs, three do)."""
    from wbosc.experiments import balance
    from wbosc.sim import world as W

    def replans_before_flag(seed, joint, start, consistency):
        log, *_ = balance.simulate("realistic", seed=seed, duration=start + 0.6, params={"replan_consistency": consistency},
                                   world={"faults": {"encoder": {"enabled": True, "start": start, "joint": joint}}})
        flagged = [e["time_s"] for e in W.outcome_metrics(W.last_simulation())["faults_detected"]
                   if e["name"] == "encoder_frozen"]
        t_flag = flagged[0] if flagged else start + 0.6
        return [t for t in _replans(log, start) if t < t_flag]

    cases = [(17, "r_hip", 1.611), (23, "r_hip", 1.678), (25, "l_hip", 1.844), (27, "r_hip", 1.634)]
    unchecked = [bool(replans_before_flag(*c, 0.0)) for c in cases]
    checked = [bool(replans_before_flag(*c, 0.04)) for c in cases]
    assert sum(unchecked) >= 3, unchecked
    assert sum(checked) <= 1, checked


def _ideal_push(impulse, direction_deg, start, params):
    """A 0.1 s push of `impulse` N s in the ideal world (no noise stream to be lucky with), 6 s:
    the log and whether it kept stepping."""
    import numpy as np
    from wbosc.experiments import balance

    a, f = np.radians(direction_deg), impulse / 0.1
    push = [{"start": start, "duration": 0.1, "force": [f * np.cos(a), f * np.sin(a), 0.0]}]
    log, _, fell, _ = balance.simulate("ideal", duration=6.0, params=params, pushes=push)
    return log, not fell


@pytest.mark.slow
def test_a_sideways_recovery_may_step_wide():
    """After a push toward the side of the foot that has just landed, the other foot can only land
    beside it (no crossing), and the steps after have to go wide. The reach box's bound on the
    distance from the stance foot was 0.55 m; it is the feet's distance with both legs abducted
    0.3 rad now (0.8 m, robots/hume.toml); what that buys over random pushes is a rate
    (`push-5`, docs/experiments.md). Here 10 N s sideways pushes, leftward in the right leg's
    lifting and rightward at the end of the left leg's landing, with the landing at the lifting's end: at least
    four of five keep stepping with 0.8 m (all five when this was written), at most one with
    0.55 m (none). (With t'_y = 0.22 s and its wide ideal gait the cases were leftward pushes at
    3.18-3.24 s; with 0.23 s the ideal gait is as narrow as the realistic one, and those fall with
    either bound.)"""
    cases = [(90.0, 3.27), (90.0, 3.30), (90.0, 3.33), (270.0, 3.12), (270.0, 3.15)]
    wide = [_ideal_push(10.0, *c, {"early_landing_travel": -1.0})[1] for c in cases]
    narrow = [_ideal_push(10.0, *c, {"early_landing_travel": -1.0, "max_foot_separation": 0.55})[1] for c in cases]
    assert sum(wide) >= 4, wide
    assert sum(narrow) <= 1, narrow


def _lifting_durations(log):
    """How long each lifting phase (3) lasted, from the logged phase (s)."""
    import numpy as np
    t, ph = log["time"][:, 0], log["robot_phase"]
    starts = np.nonzero((ph[1:] == 3) & (ph[:-1] != 3))[0] + 1
    ends = np.nonzero((ph[1:] != 3) & (ph[:-1] == 3))[0] + 1
    return [t[e] - t[s] for s, e in zip(starts, ends[ends > starts[0]])]


@pytest.mark.slow
def test_a_wide_recovery_step_starts_its_landing_when_it_is_planned():
    """`early_landing_travel` (robots/hume.toml, 0.2 m): a footstep planned farther sideways than
    that from the lift-off point starts its landing when it is planned, at 70 % of the lifting,
    not at the lifting's end, so the foot has 0.04 s more for the way; the nominal switch time
    stays. Undisturbed steps never travel that far (at most 0.10 m in the realistic world), and
    they keep the whole lifting. Over random pushes it is a rate (`push-5`, docs/experiments.md);
    here four 12 N s sideways pushes (ideal world), leftward in the right leg's lifting and
    rightward at the end of the left leg's landing: at least three keep stepping with it (all
    four when this was written), at most one without (none). (With t'_y = 0.22 s and its wide
    ideal gait the cases were 11 N s leftward pushes at 3.15-3.21 s.)"""
    from wbosc.experiments import balance

    lifting = balance.robot_config()["timing"]["lifting"]
    log, _, fell, _ = balance.simulate("realistic", seed=3, duration=6.0)
    assert not fell and min(_lifting_durations(log)) > lifting - 0.002

    cases = [(90.0, 3.27), (90.0, 3.30), (90.0, 3.33), (270.0, 3.0)]
    early = [_ideal_push(12.0, *c, {}) for c in cases]
    late = [_ideal_push(12.0, *c, {"early_landing_travel": -1.0})[1] for c in cases]
    # the wide steps took the landing early: a lifting cut short by about the 30 % after the plan
    assert all(min(_lifting_durations(log)) < 0.75 * lifting for log, _ in early)
    assert sum(ok for _, ok in early) >= 3, [ok for _, ok in early]
    assert sum(late) <= 1, late


def _restep_decisions(log):
    """At each end of a landing transition: the time, the lateral capture point's offset outward
    of the foot that has just landed (from the true state, ω from the CoM's height above the
    foot), and whether that foot steps again."""
    import numpy as np
    from wbosc.models import hume

    r = hume().metadata["foot_sphere_radius"]
    ph, left = log["robot_phase"], log["robot_swing_left"] > 0.5
    com, v, fp = log["com_position"], log["com_velocity"], log["foot_position"]
    out = []
    for i in np.nonzero((ph[1:] == 1) & (ph[:-1] == 5))[0] + 1:
        j, k = i - 1, (0 if left[i - 1] else 1)
        foot = fp[j, 3 * k:3 * k + 3]
        w = np.sqrt(9.81 / (com[j, 2] - foot[2] + r))
        d = (1.0 if k == 0 else -1.0) * (com[j, 1] + v[j, 1] / w - foot[1])
        out.append((log["time"][i, 0], d, bool(left[i] == left[i - 1])))
    return out


def test_the_foot_that_has_just_landed_steps_again_when_the_capture_point_is_outside_it():
    """`restep_margin` (robots/hume.toml): when the lateral capture point lies outside the foot
    that has just landed by more than the margin, that foot steps again; the other could only
    land beside it. This checks the rule, in the ideal world (the robot plans from the true
    state, so the log shows what it decided on) after a 16 N s rightward push: every decision
    follows it (where the offset is not within 3 mm of the margin) and the landed foot does step
    again (the offset is 5.4 cm there; with t'_y = 0.22 s the case was a 14 N s leftward push). What it buys is a rate (`push-5`, docs/experiments.md: the
    realistic world's narrow steps need it, the ideal world's wide ones rarely meet it).
    Undisturbed stepping never comes near it (the capture point stays 1.9 cm or more inside the
    landed foot in the realistic world, 10 cm in the ideal one), so undisturbed runs are the
    same to the last digit with it on and off."""
    import numpy as np
    from wbosc.experiments import balance

    margin = balance.parameters()["restep_margin"]
    assert margin >= 0.0  # on by default
    push = [{"start": 3.18, "duration": 0.1, "force": [0.0, -160.0, 0.0]}]
    log, _, fell, _ = balance.simulate("ideal", duration=6.0, pushes=push)
    assert not fell
    decisions = _restep_decisions(log)
    assert any(again and d > margin + 0.03 for _, d, again in decisions), decisions
    assert all(again == (d > margin) for _, d, again in decisions if abs(d - margin) > 0.003), decisions
    for preset in ("ideal", "realistic"):
        on = balance.simulate(preset, seed=1, duration=8.0)[0]
        off = balance.simulate(preset, seed=1, duration=8.0, params={"restep_margin": -1.0})[0]
        assert all(np.array_equal(on[k], off[k]) for k in on), preset


def test_a_wide_step_planned_at_lift_off_leads_while_the_foot_rises():
    """`plan_at_liftoff` (robots/hume.toml [swing]): the step is also planned when the lifting
    starts, and where that plan is wider than `early_landing_travel` the foot moves toward it as it
    rises, before the nominal plan at 70 % of the lifting. Ideal world, a 10 N s rightward push
    at the end of the left leg's landing: undisturbed liftings before it rise in place (within
    5 mm), the recovery steps after it have moved 5 cm or more sideways by the nominal plan
    (12.5 cm when this was written); with it off no lifting moves more than 1 cm there.
    Undisturbed, nothing changes. (With t'_y = 0.22 s the case was an 11 N s leftward push at
    3.15 s, which the narrower gait of 0.23 s no longer survives with or without the lead.)"""
    import numpy as np
    from wbosc.experiments import balance

    lifting = balance.robot_config()["timing"]["lifting"]
    start = 3.09
    push = [{"start": start, "duration": 0.1, "force": [0.0, -100.0, 0.0]}]
    moved = {}
    for on in (True, False):
        log, _, fell, _ = balance.simulate("ideal", duration=6.0, pushes=push, params={"plan_at_liftoff": on})
        assert not fell
        t, ph, left, fp = log["time"][:, 0], log["robot_phase"], log["robot_swing_left"] > 0.5, log["foot_position"]
        starts = np.nonzero((ph[1:] == 3) & (ph[:-1] != 3))[0] + 1
        rows = []
        for i in starts:
            k = 0 if left[i] else 1
            j = np.searchsorted(t, t[i] + 0.7 * lifting) - 1  # the nominal plan's time
            rows.append((t[i], abs(fp[j, 3 * k + 1] - fp[i, 3 * k + 1])))
        moved[on] = rows
    assert all(m < 0.005 for ti, m in moved[True] if ti < start), moved[True]
    assert max(m for ti, m in moved[True] if ti > start) >= 0.05, moved[True]
    assert max(m for _, m in moved[False]) < 0.01, moved[False]
    # undisturbed, the lift-off plans change nothing the robot does, nor the one-step prediction
    # error (which leaves them out: the nominal plan replaces them)
    runs = [balance.simulate("realistic", seed=1, duration=6.0, params={"plan_at_liftoff": on}) for on in (True, False)]
    assert np.array_equal(runs[0][0]["qpos"], runs[1][0]["qpos"])
    errors = [balance.metrics_from_log(*r)["planner_prediction_error_rms_m"] for r in runs]
    assert errors[0] == errors[1], errors


def test_no_restep_while_the_odometry_and_the_motion_capture_disagree():
    """`restep_consistency` (robots/hume.toml): the re-step's decision rests on the velocity
    estimate at the end of a landing transition, where a foot's bounce can corrupt the leg
    odometry; while the odometry's and the motion capture's base velocities differ by more than
    the bound, the feet alternate. With a bound no real estimate meets (1 µm/s) no foot steps
    again; with the check off the same pushes (16 N s leftward at 3.12 s, realistic, three seeds)
    make the landed foot step again (9 times when this was written; before the swing loops'
    deflection-rate damping the case was 16 N s rightward at 3.18 s). The step abort (`abort_margin`), which
    answers some of these pushes a step earlier, is off here: this checks the re-step alone."""
    from wbosc.experiments import balance

    assert balance.parameters()["restep_consistency"] > 0.0  # on by default
    push = [{"start": 3.12, "duration": 0.1, "force": [0.0, 160.0, 0.0]}]
    again = {}
    for bound in (0.0, 1e-6):
        again[bound] = sum(a for seed in (0, 1, 2)
                           for _, _, a in _restep_decisions(balance.simulate("realistic", seed=seed, duration=5.0, pushes=push,
                                                                              params={"restep_consistency": bound,
                                                                                      "abort_margin": -1.0})[0]))
    assert again[0.0] >= 2, again
    assert again[1e-6] == 0, again


def test_a_step_whose_foot_could_only_land_beside_the_stance_foot_is_aborted():
    """`abort_margin` (robots/hume.toml): a leftward push just after the left foot lands carries
    the capture point outward past it while the right foot lifts; that foot could only land
    beside the left one (no crossing), and the left would step out a whole step later. The step
    is aborted instead: the right foot is put back down and the left steps at once. 6.5 N s at
    3.12 s in the realistic world: recovered with the abort on 6 of 6 seeds, fallen without it on
    6 of 6 (three seeds here). What it buys over random pushes is a rate (docs/experiments.md)."""
    from wbosc.experiments import balance

    push = [{"start": 3.12, "duration": 0.1, "force": [0.0, 65.0, 0.0]}]
    assert balance.parameters()["abort_margin"] >= 0.0  # on by default
    on = [balance.simulate("realistic", seed=s, duration=6.0, pushes=push) for s in (0, 1, 2)]
    off = [balance.simulate("realistic", seed=s, duration=6.0, pushes=push, params={"abort_margin": -1.0})
           for s in (0, 1, 2)]
    assert all(log["robot_step_aborts"][-1] == 1 and not fell for log, _, fell, _ in on)
    assert all(log["robot_step_aborts"][-1] == 0 for log, _, _, _ in off)
    assert sum(fell for _, _, fell, _ in off) >= 2


def test_a_wide_stance_does_not_abort_and_undisturbed_stepping_never_meets_the_rule():
    """The abort is taken only where the linear pendulum says the stance foot's own step then meets
    the smaller outward CoM velocity. With the ideal world's wide stance (0.21 m) the aborted way
    pivots on a far foot: a 7.5 N s leftward push at 3.18 s carries the capture point past the
    margin outward of the stance foot while the right foot lifts, yet the step is not aborted and
    the robot recovers (aborting on the margin alone felled it). Undisturbed runs are the same to
    the last digit with the rule on and off."""
    import numpy as np
    from wbosc.experiments import balance

    margin = balance.parameters()["abort_margin"]
    push = [{"start": 3.18, "duration": 0.1, "force": [0.0, 75.0, 0.0]}]
    log, _, fell, _ = balance.simulate("ideal", duration=6.0, pushes=push)
    assert not fell and log["robot_step_aborts"][-1] == 0
    # the margin was met: the capture point outward of the stance (left) foot in the right's lifting
    c, v, lf = log["com_position"], log["com_velocity"], log["foot_position"][:, :3]
    omega = np.sqrt(9.81 / (c[:, 2] - lf[:, 2] + 0.01))
    lifting = (log["robot_phase"] == 3) & (log["robot_swing_left"] == 0) & (log["time"][:, 0] < 3.4)
    assert np.max((c[:, 1] + v[:, 1] / omega - lf[:, 1])[lifting]) > margin + 0.005
    for preset in ("ideal", "realistic"):
        on = balance.simulate(preset, seed=1, duration=8.0)[0]
        off = balance.simulate(preset, seed=1, duration=8.0, params={"abort_margin": -1.0})[0]
        assert all(np.array_equal(on[k], off[k]) for k in on), preset
