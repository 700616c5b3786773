"""Configure and run the closed loop: world configuration (TOML) -> C++ Simulation."""
from __future__ import annotations

import math

import numpy as np

from .. import _core, config as config_mod, conventions
from ..errors import InputError
from . import terrain as terrain_mod
from .world_model import build_world_xml


def default_world_config(robot=None) -> dict:
    """config/world.toml with the robot's own values on top (its description's [world] table: its
    actuators, and whatever of this world it sets otherwise). `robot`: a ModelInfo, a robot name
    or description path (None: the default robot, Hume)."""
    from .. import robots

    info = robot if hasattr(robot, "description") else robots.load(robot)
    return config_mod.overlay(config_mod.load("world"), info.table("world"))


def validate_world_config(cfg: dict) -> None:
    """Physical sanity, before anything runs (the C++ side checks rates and delays again)."""
    if ("sea" in cfg) == ("direct_drive" in cfg):
        raise InputError("the world needs the robot's actuators: exactly one of [sea] (series elastic) and "
                         "[direct_drive] (from the robot description's [world] table)")
    if "sea" in cfg:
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
    else:
        validate_direct_drive(cfg["direct_drive"])
    if not 0 < cfg["actuator_limits"]["scale"] <= 1:
        raise InputError(f"actuator_limits.scale must be in (0, 1], got {cfg['actuator_limits']['scale']}")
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
    terrain_mod.validate(cfg["terrain"])
    if cfg["planarizer"]["linkage_mass"] < 0:
        raise InputError("planarizer.linkage_mass must be >= 0")
    me = cfg["model_error"]
    for key in ("mass_scale", "torso_mass_scale"):
        if not (np.isfinite(me[key]) and me[key] > 0):
            raise InputError(f"model_error.{key} must be a positive factor, got {me[key]}")
    off = me["torso_com_offset"]
    if len(off) != 3 or not all(np.isfinite(x) and abs(x) < 0.2 for x in off):
        raise InputError(f"model_error.torso_com_offset must be 3 finite values within 0.2 m, got {off}")
    if "faults" in cfg:  # (configurations saved before [faults] existed have none: no faults)
        validate_faults(cfg["faults"])


DIRECT_DRIVE_KEYS = ("torque_limit", "time_constant", "joint_damping", "joint_friction")


def validate_direct_drive(dd: dict, joints: int | None = None) -> None:
    """[direct_drive]: motors geared to the joints without springs (docs/robots.md). torque_limit
    (N m at the joint) and joint_damping (N m s/rad), joint_friction (N m) per joint, time_constant
    (s) of the current loop's lag."""
    extra = sorted(set(dd) - set(DIRECT_DRIVE_KEYS))
    if extra:
        raise InputError(f"direct_drive: unknown key '{extra[0]}' (known: {', '.join(DIRECT_DRIVE_KEYS)})")
    for key in DIRECT_DRIVE_KEYS:
        if key not in dd:
            raise InputError(f"direct_drive.{key} is missing")
    n = len(dd["torque_limit"])
    for key in ("torque_limit", "joint_damping", "joint_friction"):
        v = dd[key]
        if not isinstance(v, list) or len(v) != (joints or n):
            raise InputError(f"direct_drive.{key} needs one value per joint ({joints or n}), got {v!r}")
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v):
            raise InputError(f"direct_drive.{key} must hold finite numbers, got {v}")
        if any(not (x > 0) if key == "torque_limit" else x < 0 for x in v):
            raise InputError(f"direct_drive.{key} must be {'positive' if key == 'torque_limit' else '>= 0'} for every joint, got {v}")
    tc = dd["time_constant"]
    if isinstance(tc, bool) or not isinstance(tc, (int, float)) or not (math.isfinite(tc) and 0 <= tc < 1):
        raise InputError(f"direct_drive.time_constant must be in [0, 1) s, got {tc!r}")


FAULT_CHOICES = {("gyro", "mode"): ("spike", "saturate"), ("gyro", "axis"): ("x", "y", "z"),
                 ("contact", "foot"): ("left", "right"), ("contact", "stuck"): ("open", "closed")}


def validate_faults(faults: dict, joints=None) -> None:
    """[faults]: times finite (start >= 0, duration >= 0; an outage needs a length), choices known,
    joints among the robot's actuated joints."""
    for name, f in faults.items():
        if not (math.isfinite(f["start"]) and f["start"] >= 0):
            raise InputError(f"faults.{name}.start must be a time >= 0 (s), got {f['start']}")
        if not (math.isfinite(f["duration"]) and f["duration"] >= 0):
            raise InputError(f"faults.{name}.duration must be >= 0 (s; 0: to the end of the run), got {f['duration']}")
        for (table, key), known in FAULT_CHOICES.items():
            if table == name and f[key] not in known:
                raise InputError(f"faults.{name}.{key} '{f[key]}' is unknown (known: {', '.join(known)})")
    if faults["mocap_outage"]["enabled"] and not faults["mocap_outage"]["duration"] > 0:
        raise InputError("faults.mocap_outage.duration must be positive (the outage's length, s)")
    if not math.isfinite(faults["gyro"]["value"]):
        raise InputError("faults.gyro.value must be finite (rad/s)")
    if not 0 <= faults["torque_limit"]["scale"] <= 1:
        raise InputError(f"faults.torque_limit.scale must be in [0, 1], got {faults['torque_limit']['scale']}")
    if joints is not None:
        for name in ("encoder", "torque_limit"):
            if faults[name]["joint"] not in joints:
                raise InputError(f"faults.{name}.joint '{faults[name]['joint']}' is unknown (known: {', '.join(joints)})")


def fault_config(faults: dict, joints) -> _core.FaultConfig:
    """The [faults] table -> the C++ world's FaultConfig (indices: feet left 0, right 1; joints in
    the model's order)."""
    validate_faults(faults, joints)
    fc = _core.FaultConfig()
    m, g, c, e, t = (faults[k] for k in ("mocap_outage", "gyro", "contact", "encoder", "torque_limit"))
    fc.mocap_outage, fc.mocap_outage_start, fc.mocap_outage_duration = m["enabled"], m["start"], m["duration"]
    fc.gyro, fc.gyro_start, fc.gyro_duration, fc.gyro_value = g["enabled"], g["start"], g["duration"], g["value"]
    fc.gyro_saturate, fc.gyro_axis = g["mode"] == "saturate", "xyz".index(g["axis"])
    fc.contact, fc.contact_start, fc.contact_duration = c["enabled"], c["start"], c["duration"]
    fc.contact_foot, fc.contact_closed = ("left", "right").index(c["foot"]), c["stuck"] == "closed"
    fc.encoder, fc.encoder_start, fc.encoder_duration = e["enabled"], e["start"], e["duration"]
    fc.encoder_joint = list(joints).index(e["joint"])
    fc.torque_limit, fc.torque_limit_start, fc.torque_limit_duration = t["enabled"], t["start"], t["duration"]
    fc.torque_limit_joint, fc.torque_limit_scale = list(joints).index(t["joint"]), t["scale"]
    return fc


def sea_parameters(cfg: dict) -> list:
    """The SEA mechanics per joint (model order) from the world configuration's [sea] table."""
    sea = cfg["sea"]
    keys = ("spring_stiffness", "rotor_inertia", "rotor_damping", "rotor_friction", "spring_damping",
            "motor_torque_limit")
    scale = {k: 1.0 for k in keys} | {"motor_torque_limit": cfg["actuator_limits"]["scale"]}
    return [_core.SeaParameters(*(float(sea[k][j]) * scale[k] for k in keys)) for j in range(len(sea["spring_stiffness"]))]


def _sea_config(sc, cfg: dict) -> None:
    """The SEA mechanics and the joint torque controllers (DSPs) from [sea] and [torque_control]."""
    sc.seas = sea_parameters(cfg)
    tc = cfg["torque_control"]
    sc.torque_rate = tc["rate"]
    ff = tc["feedforward"]
    damping = {}
    for key in ("stance_deflection_damping", "swing_deflection_damping"):
        w = tc.get(key, 0.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 <= w <= 1.0:
            raise InputError(f"torque_control.{key} must be a number in [0, 1], not {w!r}")
        damping[key] = float(w)
    sc.stance_gains = [_core.JointTorqueGains(kp, ki, kd, tc["integral_limit"], ff,
                                              damping["stance_deflection_damping"])
                       for kp, ki, kd in zip(tc["stance_kp"], tc["stance_ki"], tc["kd_motor"])]
    sc.swing_gains = [_core.JointTorqueGains(kp, ki, kd, tc["integral_limit"], ff, damping["swing_deflection_damping"])
                      for kp, ki, kd in zip(tc["swing_kp"], tc["swing_ki"], tc.get("swing_kd_motor", tc["kd_motor"]))]


def sim_config(cfg: dict, info, seed: int, pushes=(), support_time: float = 0.0) -> _core.SimConfig:
    sc = _core.SimConfig()
    meta = info.metadata
    sc.joints = list(meta["actuated_joints"])
    sc.leds = list(meta["torso_leds"])
    sc.feet = [meta["foot_frames"]["left"], meta["foot_frames"]["right"]]
    sc.foot_geoms = [f"{f}_sphere" for f in sc.feet]
    sc.torso = meta["base_frame"]
    lat, s = cfg["latency"], cfg["sensors"]
    sc.servo_period = lat["servo_period"]
    sc.link_delay = lat["link_delay"]
    body = cfg.get("body", {})
    if body:
        sc.fall_height = body["fall_height"]
        sc.support_stiffness, sc.support_damping = body["support_stiffness"], body["support_damping"]
        sc.support_rot_stiffness, sc.support_rot_damping = body["support_rot_stiffness"], body["support_rot_damping"]
    if "sea" in cfg:
        _sea_config(sc, cfg)
    else:
        dd = cfg["direct_drive"]
        sc.direct_drives = [_core.DirectDriveParameters(float(lim) * cfg["actuator_limits"]["scale"], float(dd["time_constant"]))
                            for lim in dd["torque_limit"]]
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
    sc.faults = fault_config(cfg["faults"], sc.joints) if "faults" in cfg else _core.FaultConfig()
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
    joints = np.asarray(info.metadata["crouched_pose"], dtype=float)  # one position per joint
    q = model.with_joint_positions(model.neutral_configuration(), joints)
    q[0], q[1], q[2] = base_xy[0], base_xy[1], 0.8 if base_height is None else base_height
    feet = info.metadata["foot_frames"]
    targets = {feet["left"]: np.asarray(left_foot, float), feet["right"]: np.asarray(right_foot, float)}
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
        joints += dx
        q = model.with_joint_positions(q, joints)
    lo, hi = model.joint_lower_limits, model.joint_upper_limits
    if np.linalg.norm(e) > 1e-6 or np.any(joints < lo) or np.any(joints > hi):
        raise InputError("the requested foot placement is not reachable within the joint limits")
    return q


def split_stance_pose(info, split: float, com_height_offset: float, foot_y: float):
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
    # one MuJoCo hinge/slide entry per joint: the joint positions (a continuous joint's angle, not its cos/sin)
    joints = info.robot_model(tracked_frames=[]).joint_positions(q_pin)
    for name, value in zip(info.metadata["actuated_joints"], joints):
        put(name, value)
    return qpos, np.zeros(m.nv)


def world_xml_for(cfg: dict, info, q_pin: np.ndarray, seed: int = 0) -> str:
    """The world's MJCF: the robot's own MuJoCo model where its description names one, else the
    model built from its URDF and description (sim/robot_mjcf.py)."""
    from .robot_mjcf import robot_mjcf

    return build_world_xml(robot_mjcf(info, cfg), info, cfg, start_base_height=float(q_pin[2]), seed=seed)


def perceived_height_map(cfg: dict, seed: int = 0):
    """The terrain's height map as the robot's perception gives it (with [terrain] map_offset and
    map_noise), for WalkingOptions.terrain."""
    x0, y0, res, grid = terrain_mod.height_map(cfg["terrain"], seed, perceived=True)
    try:
        return _core.HeightMap(x0, y0, res, grid)
    except ValueError as e:
        raise InputError(str(e)) from None


_WARNED_UNPERCEIVED: set = set()


def warn_unperceived(t: dict, box, seed: int = 0) -> bool:
    """Warn on stderr (once per terrain and reach in a process) when the terrain within the robot's
    reach `box` extends past map_extent and differs there from the map's edge values, which is
    what the robot perceives outside the map. True if the terrain does."""
    import sys

    where = terrain_mod.unperceived(t, box, seed)
    if where is None:
        return False
    key = (repr(sorted(t.items())), tuple(box), seed if t["type"] == "rough" else None)
    if key not in _WARNED_UNPERCEIVED:
        _WARNED_UNPERCEIVED.add(key)
        x, y, true, seen = where
        print(f"wbosc: warning: terrain '{t['type']}' extends past terrain.map_extent {list(t['map_extent'])} where "
              f"the robot can reach ({box[0]:.2f}..{box[1]:.2f} m in x, {box[2]:.2f}..{box[3]:.2f} in y): at "
              f"(x, y) = ({x:.2f}, {y:.2f}) it is {true:+.3f} m, the robot perceives the map's edge value {seen:+.3f} m "
              "(metric time_outside_map_s: the time spent outside the map)", file=sys.stderr)
    return True


def make_simulation(cfg: dict, info, q0: np.ndarray, seed: int = 0, pushes=(), support_time: float = 0.0,
                    truth_to_robot: bool = False, ideal_torque: bool = False):
    """Validated world configuration + start pose -> a ready C++ Simulation (robot not set)."""
    validate_world_config(cfg)
    xml = world_xml_for(cfg, info, q0, seed)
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
    LAST_WORLD["joints"] = list(info.metadata["actuated_joints"])
    LAST_WORLD["simulation"] = sim
    return sim


def last_simulation():
    """The Simulation make_simulation built last (the experiments' simulate() functions return
    its log, not the object): pass it to outcome_metrics after a run."""
    return LAST_WORLD.get("simulation")


def _where(name: str, index: int):
    """A fault's place by name: the foot, the joint or the gyro axis (None if it has none)."""
    if index < 0:
        return None
    if name == "safe_state":  # the reason the robot gave up
        return ("gyro_failed", "mocap_timeout", "bad_torque", "tilt")[index] if index < 4 else str(index)
    if name.startswith("contact"):
        return ("left", "right")[index] if index < 2 else str(index)
    if name.startswith("gyro"):
        return "xyz"[index] if index < 3 else str(index)
    joints = LAST_WORLD.get("joints", [])
    return joints[index] if index < len(joints) else str(index)


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _events(events) -> list[dict]:
    return [{"name": e["name"], "where": _where(e["name"], e["index"]), "time_s": _finite(e["time"])} for e in events]


def outcome_metrics(sim) -> dict:
    """How the run ended and what went wrong on the way, for metrics.json (every value finite or
    None, JSON-ready):

    outcome            "diverged" (the physics blew up: the run stopped there, see below), "fell"
                       (torso below 0.3 m) or "completed"
    diverged           bool; diverged_time_s: simulated time of the step that diverged, else None;
                       divergence_reason: "mujoco_badqacc" / "mujoco_badqvel" / "mujoco_badqpos"
                       (MuJoCo's warning) or "state_qpos" / "state_qvel" / "state_rotor"
                       (non-finite or beyond 1e10 in the world's own check), else None
    physics_warnings   MuJoCo's warnings seen: [{"warning": type, "count": n, "text": last one}]
    physics_messages   MuJoCo's warning callback texts (first 32), physics_message_count: all
    faults_injected    [{"name", "where", "time_s"}]: world faults as they first applied
    faults_detected    the same for what the robot software detected ([] if it keeps no record)
    safe_state         bool: the robot gave up and damps its joints; safe_state_time_s
    """
    detected = _events(sim.robot_faults or [])
    safe = [e["time_s"] for e in detected if e["name"] == "safe_state"]
    diverged = bool(sim.diverged)
    return {
        "outcome": "diverged" if diverged else ("fell" if sim.fell else "completed"),
        "diverged": diverged,
        "diverged_time_s": _finite(sim.diverged_time) if diverged else None,
        "divergence_reason": sim.divergence_reason or None,
        "physics_warnings": [{"warning": w["warning"], "count": int(w["count"]), "text": w["text"]}
                             for w in sim.physics_warnings],
        "physics_messages": list(sim.physics_messages),
        "physics_message_count": int(sim.physics_message_count),
        "faults_injected": _events(sim.faults_injected),
        "faults_detected": detected,
        "safe_state": bool(safe),
        "safe_state_time_s": safe[0] if safe else None,
    }


def json_safe(value):
    """A metrics structure with every non-finite float replaced by None (JSON has no NaN)."""
    from ..rundir import finite_json

    return finite_json(value)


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
