"""The simulated world: sensors (rates, noise, bias, delays, occlusion), the wire carries no
truth, planarizer, determinism, bad configuration."""
import numpy as np
import pytest

from wbosc import _core, config as C, hume
from wbosc.errors import InputError
from wbosc.experiments import stand
from wbosc.sim import world as W


def recorded_run(overrides, duration=1.0, seed=0, support=True):
    info = hume()
    cfg = C.merge(W.default_world_config(), {"planarizer": {"enabled": True}})
    cfg = C.merge(cfg, overrides)
    q0 = stand.start_pose(info, stand.defaults(info))
    sim = W.make_simulation(cfg, info, q0, seed=seed, support_time=duration if support else 0.0)
    robot = _core.RecordingRobot(6)
    sim.set_recording_robot(robot)
    sim.run(duration)
    cols = {n: i for i, n in enumerate(_core.RecordingRobot.columns)}
    rows = robot.rows()
    return {n: rows[:, i] for n, i in cols.items()}, sim.log(), cfg


QUIET = {"sensors": {"imu": {"gyro_bias": 0.0, "gyro_drift": 0.0}, "mocap": {"dropout_rate": 0.0}}}


def test_gyro_noise_and_bias_match_configuration():
    rec, log, cfg = recorded_run({"sensors": {"imu": {"gyro_bias": 0.0, "gyro_drift": 0.0, "gyro_noise": 0.01},
                                              "mocap": {"dropout_rate": 0.0}}})
    # the torso is held by the support; its slow true motion barely changes between 1 ms samples,
    # so successive differences are the noise (std · √2)
    _, first = np.unique(rec["imu_stamp"], return_index=True)
    g = np.stack([rec["gyro_x"], rec["gyro_y"], rec["gyro_z"]], axis=1)[first][10:]
    assert np.std(np.diff(g, axis=0), axis=0) / np.sqrt(2) == pytest.approx([0.01] * 3, rel=0.12)
    rec2, log2, _ = recorded_run({"sensors": {"imu": {"gyro_noise": 0.0, "gyro_drift": 0.0, "gyro_bias": 0.00436},
                                              "mocap": {"dropout_rate": 0.0}}}, duration=2.0)
    t, tl = rec2["time"], log2["time"][:, 0]
    g2 = np.stack([rec2["gyro_x"], rec2["gyro_y"], rec2["gyro_z"]], axis=1)[t > 0.5]
    true_mean = log2["gyro_true"][tl > 0.5].mean(axis=0)  # what the torso really did, on average
    assert np.linalg.norm(g2.mean(axis=0) - true_mean) == pytest.approx(0.00436, rel=0.05)  # 0.25 deg/s


def test_rates_and_delays_match_configuration():
    rec, _, cfg = recorded_run(QUIET, duration=1.0)
    t = rec["time"]
    mocap = np.unique(rec["mocap_stamp"][rec["mocap_stamp"] >= 0])
    imu = np.unique(rec["imu_stamp"][rec["imu_stamp"] >= 0])
    assert len(mocap) == pytest.approx(480 * 0.995, abs=4)   # frames captured in the first ~995 ms
    assert len(imu) == pytest.approx(1000 * 1.0, abs=4)
    fresh = rec["mocap_fresh"] > 0
    age = t[fresh] - rec["mocap_stamp"][fresh]
    servo = cfg["latency"]["servo_period"]
    dt = cfg["physics"]["timestep"]
    assert age.min() >= 0.005 - 1e-9 and age.max() <= 0.005 + servo + dt + 1e-9
    joint_age = t[10:] - rec["joint_stamp"][10:]
    link = cfg["latency"]["link_delay"]
    assert joint_age.min() >= link - 1e-9 and joint_age.max() <= link + dt + 1e-9
    # the robot sees a new joint sample each tick: 1.5 kHz ticks of a 3 kHz sensor
    assert np.allclose(np.diff(rec["joint_stamp"][10:]), servo, atol=1e-9)


def test_occluded_leds_are_absent_and_dropouts_happen():
    rec, _, cfg = recorded_run({"sensors": {"mocap": {"occlusion_probability": 0.2, "dropout_rate": 3.0,
                                                      "dropout_duration": 0.05}}}, duration=2.0)
    fresh = rec["mocap_fresh"] > 0
    visible = rec["visible_leds"][fresh]
    assert 1 - visible.mean() / 7 == pytest.approx(0.2, abs=0.04)
    # every hidden LED arrives as NaN (absent), none with a position
    assert np.array_equal(rec["hidden_leds_absent"][fresh], 7 - visible)
    gaps = np.diff(np.unique(rec["mocap_stamp"][rec["mocap_stamp"] >= 0]))
    assert gaps.max() >= 0.05 - 1e-6  # whole frames dropped
    assert np.median(gaps) == pytest.approx(1 / 480, rel=0.1)


def test_joint_and_torque_sensor_noise():
    rec, log, _ = recorded_run({"sensors": {"joint_encoder": {"noise": 0.002}, "spring_torque": {"noise": 0.5}}})
    q = np.stack([rec[f"q{j}"] for j in range(6)], axis=1)[400:]
    # the held robot's joints move slowly: noise dominates the sample-to-sample differences
    assert np.std(np.diff(q, axis=0)) / np.sqrt(2) == pytest.approx(0.002, rel=0.15)
    tau = np.stack([rec[f"tau{j}"] for j in range(6)], axis=1)[400:]
    assert np.std(np.diff(tau, axis=0)) / np.sqrt(2) == pytest.approx(0.5, rel=0.2)


def test_robot_side_receives_no_truth_fields():
    fields = _core.sensor_reading_fields()
    truth_words = ("truth", "qpos", "qvel", "base", "com", "contact_force", "xpos", "foot_position")
    assert not [f for f in fields if any(w in f for w in truth_words)]
    assert set(fields) >= {"joint_position", "spring_torque", "gyro", "led", "contact"}


def test_planarizer_keeps_the_robot_in_the_sagittal_plane():
    pushes = [{"start": 0.8, "duration": 0.2, "force": [0.0, 60.0, 0.0]}]  # sideways
    log, timing, fell, _ = stand.simulate(duration=1.5, pushes=pushes)
    assert not fell
    assert np.abs(log["base_position"][:, 1] - log["base_position"][0, 1]).max() < 1e-9  # y is fixed
    quat = log["base_quaternion_wxyz"]
    roll = np.arctan2(2 * (quat[:, 0] * quat[:, 1] + quat[:, 2] * quat[:, 3]), 1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2))
    assert np.abs(roll).max() < 0.02  # the fixture is only slightly flexible in roll


def test_same_seed_same_log_different_seed_differs():
    a, _, _, _ = stand.simulate(seed=3, duration=0.3)
    b, _, _, _ = stand.simulate(seed=3, duration=0.3)
    c, _, _, _ = stand.simulate(seed=4, duration=0.3)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert not np.array_equal(a["gyro_measured"], c["gyro_measured"])


def test_physics_replay_retraces_the_closed_loop_bit_for_bit():
    """The benchmark's physics-only reference replays the loop's motor torques with nothing else
    running; it must do the same physics (same trajectory, so the same contacts and solver work),
    or the ratio of the two wall times would compare different worlds."""
    info = hume()
    p = stand.defaults()
    q0 = stand.start_pose(info, p)
    cfg = C.merge(W.default_world_config(), {"planarizer": {"enabled": True}})
    push = W.validate_pushes([{"start": 0.9, "duration": 0.1, "force": [-20.0, 0.0, 0.0]}])
    loop = W.make_simulation(cfg, info, q0, seed=1, pushes=push, support_time=p["support_time"])
    robot = stand.make_robot(info, p, release_time=p["release_time"])
    loop.set_stand_robot(robot)
    loop.record_motor_torques(True)
    loop.run(1.2)
    torques = loop.motor_torque_record()
    assert torques.shape == (round(1.2 * 3000), 6) and np.abs(torques).max() > 1.0
    replay = W.make_simulation(cfg, info, q0, seed=1, pushes=push, support_time=p["support_time"])
    replay.run_physics_replay(torques)
    assert replay.time == loop.time
    assert np.array_equal(replay.qpos, loop.qpos) and np.array_equal(replay.qvel, loop.qvel)
    assert np.array_equal(replay.rotor_angles, loop.rotor_angles)
    # and it is a real check: other torques give another trajectory
    other = W.make_simulation(cfg, info, q0, seed=1, pushes=push, support_time=p["support_time"])
    other.run_physics_replay(torques * 0.99)
    assert not np.allclose(other.qpos, loop.qpos, atol=1e-6)
    with pytest.raises(ValueError, match="one column per joint"):
        other.run_physics_replay(torques[:, :5])


@pytest.mark.parametrize("override, words", [
    ({"terrain": {"type": "lava"}}, "terrain.type 'lava'"),
    ({"sea": {"spring_stiffness": [-1.0, 450, 455, 440, 360, 415]}}, "sea.spring_stiffness"),
    ({"latency": {"link_delay": -0.001}}, "latency.link_delay"),
    ({"sensors": {"mocap": {"delay": -0.01}}}, "sensors.mocap.delay"),
    ({"sensors": {"mocap": {"rate": 0.0}}}, "sensors.mocap.rate"),
    ({"nonsense": 1}, "unknown config key 'nonsense'"),
    ({"model_error": {"mass_scale": 0.0}}, "model_error.mass_scale"),
    ({"model_error": {"torso_com_offset": [0.0, 0.5, 0.0]}}, "model_error.torso_com_offset"),
])
def test_bad_world_configuration_is_rejected_before_running(override, words):
    with pytest.raises(InputError, match=words.replace("[", r"\[").replace(".", r"\.")):
        stand.simulate(duration=0.1, world=override)


def test_cli_bad_world_exits_2_and_leaves_no_folder(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "run", "stand", "--set", "sea.rotor_inertia=[0,1,1,1,1,1]",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "sea.rotor_inertia" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_model_error_changes_the_world_robot_only():
    """[model_error] scales the world's link masses and moves the torso's centre of mass; the
    controller's model (hume.urdf) is untouched."""
    import mujoco

    info = hume()
    q0 = stand.start_pose(info, stand.defaults(info))
    base = W.default_world_config()
    err = C.merge(base, {"model_error": {"mass_scale": 1.05, "torso_mass_scale": 1.1,
                                         "torso_com_offset": [0.01, -0.005, 0.0]}})
    m0 = mujoco.MjModel.from_xml_string(W.world_xml_for(base, info, q0))
    m1 = mujoco.MjModel.from_xml_string(W.world_xml_for(err, info, q0))
    torso = m0.body("torso").id
    legs = [b for b in range(m0.nbody) if b != torso and m0.body(b).name != "world" and m0.body_mass[b] > 1e-3]
    assert legs and np.allclose(m1.body_mass[legs], 1.05 * m0.body_mass[legs])
    assert np.allclose(m1.body_inertia[legs], 1.05 * m0.body_inertia[legs])
    assert m1.body_mass[torso] == pytest.approx(1.05 * 1.1 * m0.body_mass[torso])
    assert np.allclose(m1.body_ipos[torso] - m0.body_ipos[torso], [0.01, -0.005, 0.0])
    assert info.robot_model().total_mass == pytest.approx(float(m0.body_mass[1:].sum()), rel=1e-6)


def test_faults_reach_the_sensors_and_motors_as_configured():
    """[faults] on the world side (what the robot receives; the robot's reaction is tests/test_faults.py)."""
    faults = {"mocap_outage": {"enabled": True, "start": 0.2, "duration": 0.1},
              "gyro": {"enabled": True, "start": 0.4, "duration": 0.05, "mode": "spike", "axis": "y", "value": 7.0},
              "contact": {"enabled": True, "start": 0.5, "duration": 0.2, "foot": "left", "stuck": "closed"},
              "encoder": {"enabled": True, "start": 0.6, "duration": 0.0, "joint": "l_hip"},
              "torque_limit": {"enabled": True, "start": 0.3, "duration": 0.4, "joint": "r_knee", "scale": 0.5}}
    info = hume()
    cfg = C.merge(C.merge(W.default_world_config(), {"planarizer": {"enabled": True}}), {"faults": faults})
    q0 = stand.start_pose(info, stand.defaults(info))
    sim = W.make_simulation(cfg, info, q0, seed=0, support_time=1.0)
    robot = _core.RecordingRobot(6)
    robot.torque = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 120.0])  # more than half the right knee's 150 N m
    sim.set_recording_robot(robot)
    sim.run(1.0)
    cols = {n: i for i, n in enumerate(_core.RecordingRobot.columns)}
    rows = robot.rows()
    rec = {n: rows[:, i] for n, i in cols.items()}
    t, fresh = rec["time"], rec["mocap_fresh"] > 0
    stamp = rec["mocap_stamp"]
    # the outage: frames keep arriving, with no LED visible, for exactly the frames captured in it
    out = fresh & (stamp >= 0.2) & (stamp < 0.3)
    assert out.sum() > 40 and (rec["visible_leds"][out] == 0).all()
    assert (rec["visible_leds"][fresh & ((stamp < 0.2 - 1e-3) | (stamp > 0.3 + 1e-3))] > 0).all()
    # the spike: +7 rad/s on y in the samples taken in its window, not elsewhere
    _, first = np.unique(rec["imu_stamp"], return_index=True)
    g, gs = rec["gyro_y"][first], rec["imu_stamp"][first]
    inside = (gs >= 0.4) & (gs < 0.45)
    assert np.abs(g[inside] - 7.0).max() < 0.5 and np.abs(g[(gs > 0.1) & ~inside]).max() < 0.5
    # the left switch reads closed while stuck; the held robot's left foot is in the air, open otherwise
    js = rec["joint_stamp"]
    stuck = (t >= 0.5 + 0.001) & (t < 0.7)
    assert (rec["contact0"][stuck] == 1).all() and (rec["contact0"][((t > 0.1) & (t < 0.49)) | (t >= 0.71)] == 0).all()
    # the frozen encoder repeats one reading, bit for bit; the others keep their noise
    frozen = js >= 0.6
    assert frozen.sum() > 500 and np.unique(rec["q1"][frozen]).size == 1
    assert np.unique(rec["q0"][frozen]).size > 500
    # the weak motor: the right knee's motor torque within 75 N m while the fault lasts, beyond it after
    log = sim.log()
    tl = log["time"][:, 0]
    tau = log["motor_torque"][:, 5]
    win = (tl > 0.3 + 1e-3) & (tl < 0.7)  # a row logs the motor torque of the step before it
    assert np.abs(tau[win]).max() <= 75.0 + 1e-9 and np.abs(tau[tl >= 0.75]).max() > 80.0
    # the world's record: each fault as it first applied, and the log channel of active faults
    inj = W.outcome_metrics(sim)["faults_injected"]
    assert [(e["name"], e["where"]) for e in sorted(inj, key=lambda e: e["time_s"])] == [
        ("mocap_outage", None), ("torque_limit", "r_knee"), ("gyro_spike", "y"), ("contact_stuck_closed", "left"),
        ("encoder_frozen", "l_hip")]
    assert [e["time_s"] for e in sorted(inj, key=lambda e: e["time_s"])] == pytest.approx([0.2, 0.3, 0.4, 0.5, 0.6], abs=4e-4)
    bits = log["faults_active"][:, 0].astype(int)
    names = _core.fault_names()
    assert (bits[(tl >= 0.21) & (tl < 0.29)] & (1 << names.index("mocap_outage"))).all()
    assert not (bits[tl >= 0.31] & (1 << names.index("mocap_outage"))).any()


@pytest.mark.parametrize("override, words", [
    ({"faults": {"gyro": {"mode": "wobble"}}}, "faults.gyro.mode 'wobble'"),
    ({"faults": {"contact": {"foot": "middle"}}}, "faults.contact.foot 'middle'"),
    ({"faults": {"encoder": {"joint": "l_ankle"}}}, "faults.encoder.joint 'l_ankle'"),
    ({"faults": {"mocap_outage": {"enabled": True, "duration": 0.0}}}, "faults.mocap_outage.duration"),
    ({"faults": {"torque_limit": {"start": -1.0}}}, "faults.torque_limit.start"),
    ({"faults": {"torque_limit": {"scale": 1.5}}}, "faults.torque_limit.scale"),
])
def test_bad_fault_configuration_is_rejected_before_running(override, words):
    with pytest.raises(InputError, match=words.replace("[", r"\[").replace(".", r"\.")):
        stand.simulate(duration=0.1, world=override)


def test_actuator_limit_scale_weakens_every_motor_and_is_checked():
    """[actuator_limits] scale (the torque-limits campaign): every SEA motor's limit x scale, the
    rest of the mechanics unchanged; a scale outside (0, 1] is refused by name."""
    cfg = W.default_world_config()
    full = W.sea_parameters(cfg)
    weak = W.sea_parameters(C.merge(cfg, {"actuator_limits": {"scale": 0.4}}))
    for a, b in zip(full, weak):
        assert b.torque_limit == pytest.approx(0.4 * a.torque_limit)
        assert b.stiffness == a.stiffness and b.rotor_inertia == a.rotor_inertia
    for bad in (0.0, 1.5):
        with pytest.raises(InputError, match=r"actuator_limits.scale must be in \(0, 1\]"):
            W.validate_world_config(C.merge(cfg, {"actuator_limits": {"scale": bad}}))
