"""Short closed-loop stepping runs (the long ones are experiments): physics outcomes."""
import json
import subprocess
import sys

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


def test_terrain_climb_in_the_ideal_world():
    """The robot follows the goal up onto the platform, perceived as a height map: the CoM
    surface rises with it, planned footsteps keep the keep-out (2 cm) off the riser, and a footstep on the
    platform lands at the map's height there (+ the foot radius). Whether the whole crossing
    succeeds is a rate, measured by campaigns (docs/experiments.md), not by one run. The goal
    moves at 0.12 m/s and the CoM trails it at about 0.1 m/s (the goal bias is capped at 5 cm a
    step): on top of the platform from about 10.3 s."""
    params = balance.terrain_params()
    log, timing, fell, steps = balance.simulate("ideal", duration=12.0, params=params)
    t = balance.terrain_world()
    start, end, rise = t["platform_start"], t["platform_start"] + t["platform_length"], t["platform_height"]
    assert not fell
    on_top = (log["com_position"][:, 0] > start + 0.2) & (log["com_position"][:, 0] < end - 0.2)
    assert on_top.any()
    assert (log["com_position"][on_top, 2] - log["com_position"][0, 2]).mean() > 0.05
    fx, tz = log["robot_plan_foot_x"], log["robot_swing_target_z"]
    planned = (fx != 0) & (log["robot_phase"] == 4)
    assert np.abs(fx[planned] - start).min() >= balance.parameters("terrain")["edge_keepout"] - 1e-9
    on = planned & (fx > start + 0.05) & (fx < end - 0.05)
    assert on.any() and np.allclose(tz[on], rise + 0.01, atol=1e-9)


@pytest.mark.slow
def test_terrain_crossing_in_the_realistic_world(tmp_path):
    """The realistic world (SEAs, latency, noise, estimator) steps up onto the platform and off it
    on about 97 % of the seeds (97.5 % of 200 in the `terrain` campaign, docs/experiments.md).
    One seed is a coin toss against any change of the noise stream, so this runs 36 seeds through
    the campaign pool (20 s: crossings come at 13.7-18.9 s in the campaign, 10-13 s before the
    swing loops' deflection-rate damping, with which the robot trails its moving goal further)
    and asks for at least 29: at a 97.5 % rate it fails with P = 2e-6 (at 93.5 %, without the
    step-down keep-out: 0.002; at 90 %: 0.024), the former 77 % passes with P = 0.39 and 68 %
    with P = 0.07."""
    spec = tmp_path / "terrain.toml"
    spec.write_text('[campaign]\nname = "terrain-test"\nexperiment = "terrain"\nvariant = "realistic"\n'
                    'runs = 36\nseed = 3\nduration = 20.0\n')
    out = tmp_path / "campaign"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "campaign", "run", str(spec), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 36 and {row["seed"] for row in rows} == set(range(36))
    crossed = sum(row["status"] == "success" for row in rows)
    assert crossed >= 29, [row["max_com_x_m"] for row in rows]


def test_realistic_world_balances():
    """The realistic world (SEAs and PI torque loops, latency, sensor noise and bias, the
    estimator): 20 steps without falling, orientation within the paper's bound (a step takes
    about 0.375 s: the touchdown comes after the nominal 0.359 s on most steps)."""
    log, timing, fell, steps = balance.simulate("realistic", duration=8.2)
    m = balance.metrics_from_log(log, timing, fell, steps)
    assert not fell and steps >= 20
    assert m["max_orientation_error_rad"] <= 0.05  # the paper's bound (Fig. 6d)
    assert m["orientation_estimate_error_rms_rad"] < m["orientation_mocap_only_error_rms_rad"]


@pytest.mark.slow
def test_realistic_minute_holds_tilt_heading_and_prediction():
    """A minute of realistic stepping (about 160 steps) meets the locomotion targets with margin:
    torso tilt within 0.04 rad (the long-balance campaign: 0.018-0.022 over 20 x 365 s), one-step
    prediction error under 8 mm (3-6 mm), and the heading within 0.15 rad: undamped in double
    support (Table I's yaw kd 0), the yaw correction turns into an oscillation that grows: 0.38 rad
    in this minute (0.67 on seed 10, which then fell; docs/experiments.md)."""
    log, timing, fell, steps = balance.simulate("realistic", seed=5, duration=60.0)
    m = balance.metrics_from_log(log, timing, fell, steps)
    assert not fell and steps >= 150
    assert m["max_orientation_error_rad"] <= 0.04
    assert m["planner_prediction_error_rms_m"] <= 0.008
    assert m["yaw_drift_max_rad"] <= 0.15


def test_measured_step_to_step_map_is_stable_and_no_slower_than_predicted():
    """After a small push, the sagittal switching states (x, ẋ) of the full simulation follow a
    linear step-to-step map (fitted with an offset). It is stable, and it converges at least as
    fast as the stability tool predicts for the planner's law with the coast through double
    support (0.80 at this operating point): measured (0.56, 0.21) in the ideal world, both real.
    The full robot adds the CoM-height loop, the dual-support controller and the impacts to the
    pendulum's map; the tool is the conservative one (docs/experiments.md)."""
    from wbosc import planning

    push = [{"start": 3.0, "duration": 0.1, "force": [30.0, 0.0, 0.0]}]
    log, timing, fell, steps = balance.simulate("ideal", duration=14.0, pushes=push)
    assert not fell
    t = log["time"][:, 0]
    td = np.unique(log["robot_touchdown_time"][log["robot_touchdown_time"] > 0])
    k = np.searchsorted(t, td)
    X = np.stack([log["com_position"][k, 0], log["com_velocity"][k, 0]], axis=1)[td > 3.1]
    H = np.hstack([X[:-1], np.ones((len(X) - 1, 1))])
    M = np.linalg.lstsq(H, X[1:], rcond=None)[0].T
    measured = np.abs(np.linalg.eigvals(M[:, :2])).max()
    cfg, tm = balance.robot_config()["planner"], balance.robot_config()["timing"]
    period = 2 * tm["transition"] + tm["lifting"] + tm["landing"] + tm["dual_support"]
    predicted = np.abs(planning.eigenvalues(0.91, period, cfg["t_prime"][0], cfg["kappa"][0], cfg["dual_time"])).max()
    assert measured < 1.0
    assert measured <= predicted


def test_friction_of_0_2_is_held_from_the_gaits_own_start():
    """The whole ground at μ = 0.2. A point foot's tangential force is the pendulum's, f_t/f_n ≈
    the CoM's horizontal offset over its height: released at rest 0.09 m inside the stance foot
    (the default start), the first steps swing out to about 0.24 of the height and slide; released
    where the steady gait lifts a foot (0.05 m inside it, start_shift 0.09 m) they stay inside the
    cone (docs/experiments.md, friction-0.2)."""
    log, timing, fell, steps = balance.simulate("realistic", seed=0, duration=6.0, world={"physics": {"friction": 0.2}},
                                                params={"start_shift": 0.09})
    assert not fell and steps >= 14
    assert np.abs(log["com_position"][:, 1]).max() < 0.1  # m: the sway stays between the start feet (±0.14 m)
