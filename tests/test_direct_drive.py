"""The C++ world and robot software for robots other than Hume: direct-drive actuators
(SimConfig.direct_drives), the fall height and the start-up support's gains, and the feet's frame
names (WalkingOptions.left_foot / right_foot). Hume's world serves as the test bed: its SEAs
replaced by direct drives."""
import math

import mujoco
import numpy as np
import pytest

from wbosc import _core, config as C, hume, models
from wbosc.experiments import stand
from wbosc.sim import world as W

INFO = hume()
CFG = C.merge(W.default_world_config(), {})
Q0 = stand.start_pose(INFO, stand.defaults(INFO))
XML = W.world_xml_for(CFG, INFO, Q0)
JOINTS = list(INFO.metadata["actuated_joints"])
DT = mujoco.MjModel.from_xml_string(XML).opt.timestep


def config(direct=True, limit=5.0, time_constant=0.0, support_time=0.3, **fields):
    """Hume's SimConfig, its SEAs replaced by direct drives (no DSP gains) when `direct`."""
    sc = W.sim_config(CFG, INFO, 0, support_time=support_time)
    if direct:
        sc.seas = []
        sc.direct_drives = [_core.DirectDriveParameters(limit, time_constant) for _ in JOINTS]
        sc.stance_gains, sc.swing_gains = [], []
    for k, v in fields.items():
        setattr(sc, k, v)
    return sc


def simulation(sc, torque=None):
    sim = _core.Simulation(XML, sc)
    qpos, qvel = W.initial_mujoco_state(XML, INFO, Q0, planarizer=CFG["planarizer"]["enabled"])
    sim.set_state(qpos, qvel)
    robot = _core.RecordingRobot(len(JOINTS))
    if torque is not None:
        robot.torque = np.asarray(torque, float)
    sim.set_recording_robot(robot)
    return sim, robot


REF = np.array([10.0, -10.0, 3.0, 0.0, 1.0, -7.0])  # N m: beyond the 5 N m limit on joints 0, 1, 5


def test_a_constant_reference_reaches_the_links_exactly_clamped_after_the_link_delay():
    sc = config(support_time=0.0, link_delay=0.001, log_rate=3000.0)
    sc.sensors.torque_noise, sc.sensors.torque_bias = 0.0, 0.25
    sim, robot = simulation(sc, REF)
    sim.record_motor_torques(True)
    sim.run(0.02)
    applied = sim.motor_torque_record()  # the torque of every physics step, joint order
    delay = math.ceil(0.001 / DT - 1e-9)
    assert delay == 3
    expected = np.tile(np.clip(REF, -5.0, 5.0), (len(applied), 1))
    expected[:delay] = 0.0
    assert np.array_equal(applied, expected)
    # what MuJoCo received in qfrc_applied: the same world stepped from Python with exactly the
    # clamped torques (and nothing else) retraces the closed loop bit for bit
    m = mujoco.MjModel.from_xml_string(XML)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    d = mujoco.MjData(m)
    qpos, qvel = W.initial_mujoco_state(XML, INFO, Q0, planarizer=CFG["planarizer"]["enabled"])
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in JOINTS]
    for row in expected:
        d.qfrc_applied[dofs] = row
        mujoco.mj_step(m, d)
    assert np.array_equal(d.qpos, sim.qpos)
    # the log: the applied torque in motor_torque and (no spring) in spring_torque; the motor
    # encoder is the link's
    log = sim.log()
    assert np.array_equal(log["motor_torque"][-1], np.clip(REF, -5.0, 5.0))
    assert np.array_equal(log["spring_torque"], log["motor_torque"])
    assert np.array_equal(log["motor_position"], log["joint_position"])
    assert np.array_equal(sim.rotor_angles, sim.qpos[[m.jnt_qposadr[m.joint(n).id] for n in JOINTS]])
    assert sim.direct_drive
    # the torque sensor: the applied torque plus its bias (noise 0 here), after the delays
    rows = robot.rows()
    cols = list(_core.RecordingRobot.columns)
    tau = rows[-1, [cols.index(f"tau{j}") for j in range(6)]]
    assert np.array_equal(tau, np.clip(REF, -5.0, 5.0) + 0.25)


def test_the_current_loop_lag_reaches_1_minus_1_over_e_at_one_time_constant():
    T = 30 * DT  # 10 ms
    sim, _ = simulation(config(limit=100.0, time_constant=T, log_rate=3000.0), np.full(6, 2.0))
    sim.record_motor_torques(True)
    sim.run(0.05)
    y = sim.motor_torque_record()[:, 2] / 2.0
    first = int(np.argmax(y > 0))  # the first step with the reference delivered
    n = np.arange(1, len(y) - first + 1)
    assert np.allclose(y[first:], 1.0 - np.exp(-n * DT / T), rtol=0, atol=1e-12)
    target = 1.0 - 1.0 / math.e
    assert abs(y[first + 29] - target) < 1e-12  # after 30 steps of the lag: one time constant
    assert y[first + 28] < target < y[first + 30]
    assert np.all(np.diff(y[first:]) > 0)


def test_ideal_torque_passes_the_reference_unclamped_and_a_torque_limit_fault_clamps_a_direct_drive():
    sim, _ = simulation(config(time_constant=0.01, ideal_torque=True, support_time=0.05), REF)
    sim.record_motor_torques(True)
    sim.run(0.01)
    applied = sim.motor_torque_record()
    assert np.array_equal(applied[-1], REF)  # no lag, no limit
    sc = config(support_time=0.05)
    f = sc.faults
    f.torque_limit, f.torque_limit_start, f.torque_limit_joint, f.torque_limit_scale = True, 0.0, 5, 0.5
    sim, _ = simulation(sc, REF)
    sim.record_motor_torques(True)
    sim.run(0.01)
    assert [e["name"] for e in sim.faults_injected] == ["torque_limit"]
    assert sim.motor_torque_record()[-1, 5] == -2.5  # joint 5 at half its 5 N m
    assert sim.motor_torque_record()[-1, 0] == 5.0


@pytest.mark.parametrize("change, words", [
    (dict(limit=math.inf), "torque_limit of joint 'l_abduction'"),
    (dict(limit=-1.0), "torque_limit of joint 'l_abduction' must be positive"),
    (dict(limit=0.0), "torque_limit"),
    (dict(limit=math.nan), "torque_limit"),
    (dict(time_constant=-0.001), "time_constant of joint 'l_abduction' must be a finite value >= 0"),
    (dict(time_constant=math.inf), "time_constant"),
])
def test_bad_direct_drive_parameters_are_refused_by_name(change, words):
    with pytest.raises(ValueError, match=words):
        _core.Simulation(XML, config(**change))


def test_the_actuators_are_either_seas_or_direct_drives_for_every_joint():
    sc = config()
    sc.seas = W.sea_parameters(CFG)
    with pytest.raises(ValueError, match="not both"):
        _core.Simulation(XML, sc)
    sc = config()
    sc.direct_drives = sc.direct_drives[:5]
    with pytest.raises(ValueError, match=r"direct_drives\) must be given for every joint: 6 joints, 5 drives"):
        _core.Simulation(XML, sc)
    sc = config(direct=False)
    sc.seas = []
    with pytest.raises(ValueError, match="SEA parameters must be given for every joint"):
        _core.Simulation(XML, sc)
    sc = config()
    sc.stance_gains = W.sim_config(CFG, INFO, 0).stance_gains[:3]
    with pytest.raises(ValueError, match="torque controller gains"):
        _core.Simulation(XML, sc)
    # SEA gains given in full are accepted (and unused) with direct drives
    sc = config()
    full = W.sim_config(CFG, INFO, 0)
    sc.stance_gains, sc.swing_gains = full.stance_gains, full.swing_gains
    _core.Simulation(XML, sc)


def test_direct_drive_parameters_bind_read_write():
    p = _core.DirectDriveParameters(torque_limit=1.5)
    assert (p.torque_limit, p.time_constant) == (1.5, 0.0)
    p.time_constant = 0.002
    p.torque_limit = 2.0
    assert (p.torque_limit, p.time_constant) == (2.0, 0.002)
    sc = _core.SimConfig()
    assert (sc.fall_height, sc.support_stiffness, sc.support_damping, sc.support_rot_stiffness,
            sc.support_rot_damping) == (0.3, 20000.0, 1000.0, 2000.0, 100.0)
    assert sc.direct_drives == [] and _core.FaultMonitorOptions().series_elastic


@pytest.mark.parametrize("direct", [False, True])
def test_fall_height_is_honoured(direct):
    sim, _ = simulation(config(direct=direct, fall_height=5.0))  # above the start height
    sim.run(0.1)
    assert sim.fell and sim.time == pytest.approx(DT)
    limp = dict(support_stiffness=0.0, support_damping=0.0, support_rot_stiffness=0.0, support_rot_damping=0.0)
    sim, _ = simulation(config(direct=direct, **limp))  # the default 0.3 m: a limp Hume falls below it
    sim.run(0.4)
    assert sim.fell
    sim, _ = simulation(config(direct=direct, fall_height=-1.0, **limp))
    sim.run(0.4)
    assert not sim.fell and sim.time == pytest.approx(0.4)
    with pytest.raises(ValueError, match="fall_height"):
        _core.Simulation(XML, config(fall_height=math.nan))


def test_support_gains_change_the_hold():
    def drop(**gains):
        sim, _ = simulation(config(support_time=0.3, fall_height=-1.0, **gains))  # a limp robot
        sim.run(0.3)
        z = sim.log()["base_position"][:, 2]
        return z[0] - z.min()
    held = drop()
    assert held < 0.02  # Hume's defaults hold the torso within 2 cm
    assert drop(support_stiffness=2 * 20000.0) < 0.75 * held  # a stiffer hold sags less
    assert drop(support_stiffness=0.0) > 0.04  # no spring: only damping, the torso sinks
    assert drop(support_stiffness=0.0, support_damping=0.0, support_rot_stiffness=0.0, support_rot_damping=0.0) > 0.2
    with pytest.raises(ValueError, match="support_rot_damping"):
        _core.Simulation(XML, config(support_rot_damping=-1.0))


def test_the_stand_balances_hume_on_direct_drives():
    """The closed loop on direct drives (150 N m, a 2 ms current loop): the stand's robot software
    holds Hume up as it does on its SEAs, and the fault monitor sees nothing wrong (the measured
    torque is the current-sensed one)."""
    p = stand.defaults(INFO)
    cfg = C.merge(W.default_world_config(), {"planarizer": {"enabled": True}})
    xml = W.world_xml_for(cfg, INFO, Q0)
    sc = W.sim_config(cfg, INFO, 3, support_time=p["support_time"])
    sc.seas, sc.stance_gains, sc.swing_gains = [], [], []
    sc.direct_drives = [_core.DirectDriveParameters(150.0, 0.002) for _ in JOINTS]
    sim = _core.Simulation(xml, sc)
    sim.set_state(*W.initial_mujoco_state(xml, INFO, Q0, planarizer=True))
    robot = stand.make_robot(INFO, p, release_time=p["release_time"])
    sim.set_stand_robot(robot)
    sim.run(2.0)
    z = sim.log()["base_position"][:, 2]
    assert not sim.fell and sim.time == pytest.approx(2.0)
    assert robot.faults_detected == [] and not robot.safe_state
    assert abs(z[-1] - z[0]) < 0.02


# ---- the feet's frame names


def walking_options(urdf):
    o = _core.WalkingOptions()
    o.urdf = str(urdf)
    o.dual_gains = _core.TaskGains(np.ones(4), np.zeros(4), np.ones(4))
    o.single_gains = _core.TaskGains(np.ones(6), np.zeros(6), np.ones(6))
    o.estimator.led_pattern = [np.array([0.05, 0.0, 0.02]), np.array([-0.05, 0.03, 0.02]), np.array([0.0, -0.04, 0.03])]
    return o


def test_walking_behavior_on_bolt_with_its_foot_frames():
    robots = models.example_robot_data_dir()
    if robots is None:
        pytest.skip("example-robot-data is not installed (the `robots` extra): no Bolt URDF")
    o = walking_options(robots / "bolt_description" / "robots" / "bolt.urdf")
    assert (o.left_foot, o.right_foot) == ("lfoot", "rfoot")
    with pytest.raises(ValueError, match="WalkingOptions.left_foot: unknown frame 'lfoot' in model 'bolt'"):
        _core.WalkingBehavior(o)
    o.left_foot, o.right_foot = "FL_FOOT", "FR_FOOT"
    robot = _core.WalkingBehavior(o)
    assert robot.steps == 0 and not robot.safe_state
    s = _core.StandOptions()
    s.urdf, s.left_foot, s.right_foot = o.urdf, "FL_FOOT", "FR_FOOT"
    s.led_pattern = o.estimator.led_pattern
    _core.StandBehavior(s)


@pytest.mark.parametrize("field", ["left_foot", "right_foot"])
def test_walking_behavior_refuses_a_foot_frame_hume_does_not_have_by_name(field):
    o = walking_options(INFO.urdf)
    _core.WalkingBehavior(o)  # the defaults: Hume's lfoot, rfoot
    setattr(o, field, "no_such_foot")
    with pytest.raises(ValueError, match=f"WalkingOptions.{field}: unknown frame 'no_such_foot' in model"):
        _core.WalkingBehavior(o)
    s = _core.StandOptions()
    s.urdf = str(INFO.urdf)
    s.led_pattern = o.estimator.led_pattern
    setattr(s, field, "no_such_foot")
    with pytest.raises(ValueError, match=f"StandOptions.{field}: unknown frame 'no_such_foot'"):
        _core.StandBehavior(s)


def test_the_two_feet_must_be_different_frames():
    o = walking_options(INFO.urdf)
    o.right_foot = "lfoot"
    with pytest.raises(ValueError, match="left_foot and right_foot must be two different frames, both are 'lfoot'"):
        _core.WalkingBehavior(o)
