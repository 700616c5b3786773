"""Configure and run the closed loop: world configuration (TOML) -> C++ Simulation."""
from __future__ import annotations

import math

import numpy as np

from .. import _core, config as config_mod, conventions
from ..errors import InputError
from ..models import hume
from .world_model import build_world_xml


def default_world_config() -> dict:
    return config_mod.load("world")


def validate_world_config(cfg: dict) -> None:
    """Physical sanity, before anything runs (the C++ side checks rates and delays again)."""
    sea = cfg["sea"]
    lengths = {key: len(v) for key, v in sea.items()}
    if len(set(lengths.values())) != 1:
        raise InputError(f"sea: every list needs one value per joint, got lengths {lengths}")
    for key in ("spring_stiffness", "rotor_inertia"):
        if any(not (x > 0) for x in sea[key]):
            raise InputError(f"sea.{key} must be positive for every joint, got {sea[key]}")
    for key in ("rotor_damping", "rotor_friction", "spring_damping"):
        if any(not (x >= 0) for x in sea[key]):
            raise InputError(f"sea.{key} must be >= 0 for every joint, got {sea[key]}")
    if any(not (x > 0) for x in sea["motor_torque_limit"]):
        raise InputError("sea.motor_torque_limit must be positive")
    if not cfg["physics"]["timestep"] > 0:
        raise InputError("physics.timestep must be positive")
    if not cfg["physics"]["friction"] > 0:
        raise InputError("physics.friction must be positive")
    lat = cfg["latency"]
    if lat["link_delay"] < 0:
        raise InputError(f"latency.link_delay must be >= 0, got {lat['link_delay']}")
    if not lat["servo_period"] > 0:
        raise InputError("latency.servo_period must be positive")
    for name, sensor in cfg["sensors"].items():
        for k, v in sensor.items():
            if k in ("rate",) and not v > 0:
                raise InputError(f"sensors.{name}.{k} must be positive, got {v}")
            if k not in ("rate", "bias") and v < 0:
                raise InputError(f"sensors.{name}.{k} must be >= 0, got {v}")
    if not 0 <= cfg["sensors"]["mocap"]["occlusion_probability"] <= 1:
        raise InputError("sensors.mocap.occlusion_probability must be in [0, 1]")
    t = cfg["terrain"]
    if t["type"] not in ("flat", "wedges", "platform"):
        raise InputError(f"terrain.type '{t['type']}' is unknown (known: flat, wedges, platform)")
    if not 0 < t["wedge_angle_deg"] < 80:
        raise InputError("terrain.wedge_angle_deg must be in (0, 80)")
    if cfg["planarizer"]["linkage_mass"] < 0:
        raise InputError("planarizer.linkage_mass must be >= 0")
    me = cfg["model_error"]
    for key in ("mass_scale", "torso_mass_scale"):
        if not (np.isfinite(me[key]) and me[key] > 0):
            raise InputError(f"model_error.{key} must be a positive factor, got {me[key]}")
    off = me["torso_com_offset"]
    if len(off) != 3 or not all(np.isfinite(x) and abs(x) < 0.2 for x in off):
        raise InputError(f"model_error.torso_com_offset must be 3 finite values within 0.2 m, got {off}")


def sea_parameters(cfg: dict) -> list:
    """The SEA mechanics per joint (model order) from the world configuration's [sea] table."""
    sea = cfg["sea"]
    keys = ("spring_stiffness", "rotor_inertia", "rotor_damping", "rotor_friction", "spring_damping",
            "motor_torque_limit")
    return [_core.SeaParameters(*(float(sea[k][j]) for k in keys)) for j in range(len(sea["spring_stiffness"]))]


def sim_config(cfg: dict, info, seed: int, pushes=(), support_time: float = 0.0) -> _core.SimConfig:
    sc = _core.SimConfig()
    sc.joints = list(info.metadata["actuated_joints"])
    sc.leds = list(info.metadata["torso_leds"])
    sc.feet = ["lfoot", "rfoot"]
    sc.foot_geoms = ["lfoot_sphere", "rfoot_sphere"]
    sc.seas = sea_parameters(cfg)
    lat, tc, s = cfg["latency"], cfg["torque_control"], cfg["sensors"]
    sc.servo_period = lat["servo_period"]
    sc.link_delay = lat["link_delay"]
    sc.torque_rate = tc["rate"]
    ff = tc["feedforward"]
    sc.stance_gains = [_core.JointTorqueGains(kp, ki, kd, tc["integral_limit"], ff)
                       for kp, ki, kd in zip(tc["stance_kp"], tc["stance_ki"], tc["kd_motor"])]
    sc.swing_gains = [_core.JointTorqueGains(kp, ki, kd, tc["integral_limit"], ff)
                      for kp, ki, kd in zip(tc["swing_kp"], tc["swing_ki"], tc.get("swing_kd_motor", tc["kd_motor"]))]
    sens = _core.SensorConfig()
    je, me, st, imu, mc, ct = (s["joint_encoder"], s["motor_encoder"], s["spring_torque"], s["imu"], s["mocap"],
                               s["contact"])
    sens.joint_rate, sens.joint_noise, sens.joint_velocity_noise = je["rate"], je["noise"], je["velocity_noise"]
    sens.motor_rate, sens.motor_noise = me["rate"], me["noise"]
    sens.torque_noise, sens.torque_bias = st["noise"], st["bias"]
    sens.imu_rate, sens.gyro_noise, sens.gyro_bias = imu["rate"], imu["gyro_noise"], imu["gyro_bias"]
    sens.gyro_drift, sens.accel_noise, sens.imu_delay = imu["gyro_drift"], imu["accel_noise"], imu["delay"]
    sens.mocap_rate, sens.mocap_delay, sens.mocap_noise = mc["rate"], mc["delay"], mc["noise"]
    sens.occlusion_probability, sens.dropout_rate = mc["occlusion_probability"], mc["dropout_rate"]
    sens.dropout_duration = mc["dropout_duration"]
    sens.contact_rate, sens.contact_threshold, sens.contact_debounce = ct["rate"], ct["threshold"], ct["debounce"]
    sc.sensors = sens
    sc.pushes = [_core.Push(p["start"], p["duration"], np.asarray(p["force"], dtype=float)) for p in pushes]
    sc.support_time = support_time
    sc.log_rate = cfg["log"]["rate"]
    sc.seed = int(seed)
    return sc


def stance_pose(info, left_foot, right_foot, base_xy=(0.0, 0.0), base_height=None):
    """Pinocchio q with the foot points at the given world positions and the torso upright above
    base_xy: Gauss-Newton on the leg kinematics (unknowns: the six joints, and the base height
    unless `base_height` fixes it)."""
    model = info.robot_model()
    q = model.neutral_configuration()
    q[7:] = info.metadata["crouched_pose"]
    q[0], q[1], q[2] = base_xy[0], base_xy[1], 0.8 if base_height is None else base_height
    targets = {"lfoot": np.asarray(left_foot, float), "rfoot": np.asarray(right_foot, float)}
    cols = slice(6, None) if base_height is not None else np.r_[2, 6:model.nv]
    for _ in range(60):
        model.update(q, np.zeros(model.nv))
        e = np.concatenate([p - model.frame_position(f) for f, p in targets.items()])
        if np.linalg.norm(e) < 1e-10:
            break
        J = np.vstack([model.frame_jacobian(f)[:3, cols] for f in targets])
        dx = np.linalg.lstsq(J, e, rcond=None)[0]
        if base_height is None:
            q[2] += dx[0]
            dx = dx[1:]
        q[7:] += dx
    lo, hi = model.joint_lower_limits, model.joint_upper_limits
    if np.linalg.norm(e) > 1e-6 or np.any(q[7:] < lo) or np.any(q[7:] > hi):
        raise InputError("the requested foot placement is not reachable within the joint limits")
    return q


def split_stance_pose(info, split: float, com_height_offset: float = 0.0, foot_y: float = 0.1397):
    """Left foot `split` m ahead of the right on flat ground."""
    q = stance_pose(info, [split / 2, foot_y, 0.0], [-split / 2, -foot_y, 0.0])
    q[2] += com_height_offset
    return q


def initial_mujoco_state(world_xml: str, info, q_pin: np.ndarray, planarizer: bool):
    """MuJoCo qpos/qvel of the world model for a Pinocchio configuration (set by joint name;
    the C++ world starts the rotors at their link angles). With the planarizer the base must be upright, and the carriage
    starts at the torso's position (the world model was built with that start height)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(world_xml)
    qpos = m.qpos0.copy()

    def put(name, value):
        qpos[m.jnt_qposadr[m.joint(name).id]] = value

    if planarizer:
        put("planar_x", q_pin[0])
        put("planar_z", 0.0)
    else:
        adr = m.jnt_qposadr[m.joint("base").id]
        qpos[adr:adr + 7] = conventions.pinocchio_to_mujoco_configuration(q_pin[:7].copy())
    for name, value in zip(info.metadata["actuated_joints"], q_pin[7:]):
        put(name, value)
    return qpos, np.zeros(m.nv)


def world_xml_for(cfg: dict, info, q_pin: np.ndarray) -> str:
    return build_world_xml(str(info.mjcf), list(info.metadata["actuated_joints"]), cfg,
                           start_base_height=float(q_pin[2]))


def make_simulation(cfg: dict, info, q0: np.ndarray, seed: int = 0, pushes=(), support_time: float = 0.0,
                    truth_to_robot: bool = False, ideal_torque: bool = False):
    """Validated world configuration + start pose -> a ready C++ Simulation (robot not set)."""
    validate_world_config(cfg)
    xml = world_xml_for(cfg, info, q0)
    sc = sim_config(cfg, info, seed, pushes=pushes, support_time=support_time)
    sc.truth_to_robot = truth_to_robot
    sc.ideal_torque = ideal_torque
    try:
        sim = _core.Simulation(xml, sc)
    except ValueError as e:
        raise InputError(str(e)) from None
    qpos, qvel = initial_mujoco_state(xml, info, q0, planarizer=cfg["planarizer"]["enabled"])
    sim.set_state(qpos, qvel)
    LAST_WORLD["xml"] = xml
    LAST_WORLD["config"] = cfg
    return sim


# The world of the last simulation built (saved into run folders: world.xml renders the video,
# the effective configuration goes to config.toml).
LAST_WORLD: dict = {}


def validate_pushes(pushes) -> list[dict]:
    out = []
    for i, p in enumerate(pushes):
        try:
            start, duration, force = float(p["start"]), float(p["duration"]), [float(x) for x in p["force"]]
        except (KeyError, TypeError, ValueError):
            raise InputError(f"push {i} needs start, duration and a 3-vector force") from None
        if start < 0 or not duration > 0 or len(force) != 3 or not np.isfinite(force).all():
            raise InputError(f"push {i}: start must be >= 0, duration > 0, force a finite 3-vector")
        out.append({"start": start, "duration": duration, "force": force})
    return out
