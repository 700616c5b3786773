"""``wbosc run stand``: Hume on the planarizer, standing in a fore-aft split stance on flat ground
under dual-support WBOSC (tasks CoM x, CoM z, pitch, roll; internal force between the feet),
with the full world: SEAs and their torque controllers, sensor noise/bias/delays, link latency.

The robot is held for `support_time` (the paper: "briefly supported"), then released; pushes
can be scheduled. The robot software sees sensor messages only.
"""
from __future__ import annotations

import pathlib

import numpy as np

from .. import _core, config as config_mod
from ..errors import InputError
from .. import robots
from ..sim import world as world_mod
from ..sim.progress import run_with_progress
from .base import Experiment, Outcome, RunConfig

_CFG = config_mod.load("experiments")["stand"]
# where the internal-force reference comes from (StandOptions.internal_force_method): the fixed
# `internal_force` (N), method 1 (statics) or method 2 (the contact-force QP, docs/equations.md)
INTERNAL_FORCE_METHODS = ("reference", "statics", "qp")


def check_internal_force_method(method) -> None:
    if method not in INTERNAL_FORCE_METHODS:
        raise InputError(f"--param internal_force_method must be one of {', '.join(INTERNAL_FORCE_METHODS)}, got {method!r}")


def stand_config(robot=None) -> dict:
    """config/experiments.toml's [stand] with the robot description's [experiments.stand] on top."""
    return config_mod.overlay(_CFG, robots.load(robot).table("experiments").get("stand", {}))


def defaults(robot=None) -> dict:
    """A stand run's parameters before the run's own."""
    return {**stand_config(robot), **RUN_DEFAULTS}


RUN_DEFAULTS = {
    "state": "estimator",          # estimator | truth (comparison only: the controller sees the true state)
    "terrain": None,               # world override (wedge experiment)
    "feet": None,                  # explicit foot-point targets [[x,y,z],[x,y,z]] (left, right)
    "normals": [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
    "ellipse": None,               # {"ax", "az", "period", "start"}: CoM on an ellipse (Fig. 8b)
}


def make_robot(info, params, release_time, limit_scale: float = 1.0):
    """The stand's robot software; limit_scale: the world's actuator_limits.scale (it knows its motors)."""
    opt = _core.StandOptions()
    opt.urdf = str(info.urdf)
    opt.armature = info.armature
    opt.left_foot, opt.right_foot = info.metadata["foot_frames"]["left"], info.metadata["foot_frames"]["right"]
    opt.led_pattern = info.led_pattern()
    opt.kp, opt.ki, opt.kd = (np.asarray(params[k], dtype=float) for k in ("kp", "ki", "kd"))
    opt.internal_force = params["internal_force"]
    opt.internal_force_gain = params["internal_force_gain"]
    opt.internal_force_feedback = params["internal_force_feedback"]
    opt.torque_limit = np.asarray(params["torque_limit"], dtype=float) * limit_scale
    opt.release_time = release_time
    opt.estimator_lambda = params["estimator_lambda"]
    opt.use_truth_state = params["state"] == "truth"
    opt.left_normal, opt.right_normal = (np.asarray(n, dtype=float) for n in params["normals"])
    opt.friction = params["friction"]
    opt.internal_force_method = params["internal_force_method"]
    opt.internal_force_at_release = bool(params.get("internal_force_at_release", opt.internal_force_at_release))
    opt.controller = params.get("controller", opt.controller)
    opt.qp.solver = params.get("qp_solver", opt.qp.solver)
    for key, value in info.description.get("qp", {}).items():  # the robot's QpControllerOptions
        if not hasattr(opt.qp, key):
            raise InputError(f"robot description '{info.name}' [qp]: unknown key '{key}'")
        setattr(opt.qp, key, value)
    sea = info.table("world").get("sea")
    if sea is not None:
        opt.faults.spring_stiffness = np.asarray(sea["spring_stiffness"], dtype=float)  # the robot knows its springs
    for key, value in info.description.get("fault_monitor", {}).items():  # the robot's FaultMonitorOptions
        if not hasattr(opt.faults, key):
            raise InputError(f"robot description '{info.name}' [fault_monitor]: unknown key '{key}'")
        setattr(opt.faults, key, value)
    if params.get("ellipse"):
        e = params["ellipse"]
        opt.ellipse_ax, opt.ellipse_az, opt.ellipse_period, opt.ellipse_start = e["ax"], e["az"], e["period"], e["start"]
    return _core.StandBehavior(opt)


def start_pose(info, p):
    if p.get("feet") is not None:
        return world_mod.stance_pose(info, p["feet"][0], p["feet"][1])
    q0 = world_mod.split_stance_pose(info, p["split"], p["com_height_offset"], p["foot_y"])
    q0[2] += info.metadata["foot_sphere_radius"] + 0.002  # sphere bottoms just above the floor
    return q0


def simulate(seed: int = 0, duration: float | None = None, pushes=(), world: dict | None = None,
             params: dict | None = None, quiet: bool = True, physics_reference: bool = False, robot=None):
    """Run the closed loop; returns (log dict, timing dict, fell, cfg). With `physics_reference`,
    the timing also has `physics_only_wall`: the wall time of the same world replaying the loop's
    motor torques with no sensors, DSPs, robot software or logging (the benchmark's reference).
    `robot`: a name or description path (None: Hume)."""
    info = robots.load(robot)
    p = dict(defaults(info), **(params or {}))
    duration = p["duration"] if duration is None else float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise InputError(f"--duration must be a positive number of seconds, got {duration}")
    cfg = stand_world(info)
    if p.get("terrain"):
        cfg = config_mod.merge(cfg, {"terrain": p["terrain"]})
    if world:
        cfg = config_mod.merge(cfg, world)
    pushes = world_mod.validate_pushes(pushes)
    q0 = start_pose(info, p)
    if p["state"] not in ("estimator", "truth"):
        raise InputError(f"--state must be 'estimator' or 'truth', got {p['state']!r}")
    check_internal_force_method(p["internal_force_method"])
    sim = world_mod.make_simulation(cfg, info, q0, seed=seed, pushes=pushes, support_time=p["support_time"],
                                    truth_to_robot=p["state"] == "truth")
    robot = make_robot(info, p, release_time=p["release_time"], limit_scale=cfg["actuator_limits"]["scale"])
    sim.set_stand_robot(robot)
    sim.record_motor_torques(physics_reference)
    run_with_progress(sim, duration, quiet)
    timing = sim.timing
    if physics_reference:
        replay = world_mod.make_simulation(cfg, info, q0, seed=seed, pushes=pushes, support_time=p["support_time"])
        timing["physics_only_wall"] = replay.run_physics_replay(sim.motor_torque_record())
    log = sim.log()
    tele = log.pop("telemetry")
    for i, name in enumerate(_core.StandBehavior.telemetry_names):
        log[f"robot_{name}"] = tele[:, i]
    return log, timing, sim.fell, cfg


def metrics_from_log(log, timing, fell, support_time):
    t = log["time"][:, 0]
    after = t >= support_time + 0.2
    quat = log["base_quaternion_wxyz"]
    # orientation error: angle of the torso rotation from upright
    ang = 2 * np.arccos(np.clip(np.abs(quat[:, 0]), 0, 1))
    com = log["com_position"]
    des_z = log["robot_des_com_z"]
    des_x = log["robot_des_com_x"]
    feet = log["foot_position"]
    rel = after & (log["robot_released"] > 0.5)
    slip = 0.0
    if rel.any():
        f0 = feet[np.argmax(rel)]
        slip = float(np.max(np.linalg.norm((feet[rel] - f0).reshape(-1, 2, 3)[:, :, :2], axis=2)))
    f_meas, f_ref = log["robot_internal_force_measured"], log["robot_internal_force_ref"]
    est = orientation_errors(log, rel)
    if rel.any():
        vest = np.stack([log[f"robot_est_com_v{c}"][rel] for c in "xyz"], axis=1)
        est["com_velocity_estimate_error_rms_mps"] = float(np.sqrt(np.mean(np.sum((vest - log["com_velocity"][rel]) ** 2, axis=1))))
    return {**est,
        "fell": bool(fell),
        "duration_s": float(timing["sim_time"]),
        "real_time_factor": float(timing["sim_time"] / max(timing["wall"], 1e-9)),
        "max_orientation_error_rad": float(ang[after].max()) if after.any() else None,
        "com_height_error_rms_m": float(np.sqrt(np.mean((com[rel, 2] - des_z[rel]) ** 2))) if rel.any() else None,
        "com_x_error_rms_m": float(np.sqrt(np.mean((com[rel, 0] - des_x[rel]) ** 2))) if rel.any() else None,
        "foot_slip_max_m": slip,
        "internal_force_reference_n": float(f_ref[-1]),
        "internal_force_measured_mean_n": float(f_meas[rel].mean()) if rel.any() else None,
        "planarizer_out_of_plane_max_m": float(np.abs(log["base_position"][:, 1] - log["base_position"][0, 1]).max()),
        "time_share_physics": float(timing["physics"] / max(timing["wall"], 1e-9)),
        "time_share_robot": float(timing["robot"] / max(timing["wall"], 1e-9)),
        "time_share_logging": float(timing["logging"] / max(timing["wall"], 1e-9)),
        "truth_used_by_robot": False,
    }


def _quat_angle(q_xyzw, q_wxyz):
    """Angle between rotations given as (x, y, z, w) and (w, x, y, z) quaternions (row-wise)."""
    dot = np.abs(np.sum(q_xyzw[:, [3, 0, 1, 2]] * q_wxyz, axis=1) /
                 (np.linalg.norm(q_xyzw, axis=1) * np.linalg.norm(q_wxyz, axis=1)))
    return 2 * np.arccos(np.clip(dot, 0, 1))


def orientation_errors(log, mask):
    """Estimator vs truth, and the gyro-only / mocap-only baselines from the same messages."""
    truth = log["base_quaternion_wxyz"][mask]
    if not mask.any():
        return {}
    pick = lambda prefix: np.stack([log[f"robot_{prefix}_{c}"][mask] for c in "xyzw"], axis=1)  # noqa: E731
    err = _quat_angle(pick("est_quat"), truth)
    gyro = _quat_angle(pick("gyro_only_quat"), truth)
    mocap = _quat_angle(pick("mocap_only_quat"), truth)
    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))  # noqa: E731
    return {
        "orientation_estimate_error_rms_rad": rms(err),
        "orientation_estimate_error_max_rad": float(err.max()),
        "orientation_gyro_only_error_rms_rad": rms(gyro),
        "orientation_mocap_only_error_rms_rad": rms(mocap),
    }


def _simulate(cfg: RunConfig, quiet: bool = True) -> Outcome:
    from ..sim.world import LAST_WORLD

    state = cfg.state or "estimator"
    params = config_mod.merge(parameters(cfg.robot), cfg.params) if cfg.params else {}
    log, timing, fell, _ = simulate(seed=cfg.seed, duration=cfg.duration, pushes=cfg.pushes, world=cfg.world,
                                    params={**params, "state": state}, quiet=quiet, robot=cfg.robot)
    metrics = dict(experiment="stand", seed=cfg.seed, state_source=state,
                   **metrics_from_log(log, timing, fell, stand_config(cfg.robot)["support_time"]))
    from ..contact_metrics import run_contact_metrics

    limit = np.asarray(dict(defaults(cfg.robot), **params)["torque_limit"], dtype=float)
    limit = limit * LAST_WORLD["config"]["actuator_limits"]["scale"]  # the controller's limits of the run
    metrics.update(run_contact_metrics(log, LAST_WORLD["config"], cfg.robot, limit, cfg.seed))
    metrics["truth_used_by_robot"] = state == "truth"
    if state == "truth":
        metrics["note"] = "COMPARISON RUN: the controller used the simulator's true state, not the estimator"
    metrics.update(world_mod.outcome_metrics(LAST_WORLD["simulation"]))  # divergence, faults, safe state
    return Outcome(log, metrics, LAST_WORLD["xml"], LAST_WORLD["config"])


def stand_world(robot=None) -> dict:
    """The robot's world with the planarizer (the paper's stand, Sec. VI-A)."""
    return config_mod.merge(world_mod.default_world_config(robot), {"planarizer": {"enabled": True}})


def world(variant=None, robot=None) -> dict:
    return stand_world(robot)


def parameters(robot=None) -> dict:
    """The parameters a run may override (--param KEY=VALUE): [stand] of config/experiments.toml
    and of the robot description's [experiments]."""
    p = {k: v for k, v in stand_config(robot).items() if k not in ("duration", "support_time")}
    # the whole-body controller ("wbosc" | "qp"), the QP's solver and when methods 1 and 2 compute
    # F_int,ref (every tick, or once at the release), their defaults the C++ ones
    so = _core.StandOptions()
    p.update(controller=so.controller, qp_solver=_core.QpControllerOptions().solver,
             internal_force_at_release=so.internal_force_at_release)
    return p


def figures(log, metrics, folder) -> None:
    plot(log, pathlib.Path(folder) / "stand.png")


def start_feet(params: dict) -> list:
    """(x, y) of the start foot points of a split stance (left ahead)."""
    split, foot_y = params["split"], params["foot_y"]
    return [(split / 2, foot_y), (-split / 2, -foot_y)]


def _check(cfg: RunConfig) -> None:
    """The split stance starts on level ground: a terrain under its feet is refused."""
    from ..sim import terrain as terrain_mod

    if cfg.world.get("terrain") or cfg.params:
        base = parameters(cfg.robot)
        p = config_mod.merge(base, cfg.params) if cfg.params else base
        check_internal_force_method(p["internal_force_method"])
        terrain_mod.check_level_start(EXPERIMENT.effective_terrain(cfg), start_feet(p), "stand", cfg.seed)


EXPERIMENT = Experiment(
    name="stand", summary="dual-support WBOSC on the planarizer in a split stance, internal force between the feet",
    simulate=_simulate, figures=figures, default_duration=lambda v, robot=None: stand_config(robot)["duration"],
    world=world, parameters=lambda v, robot=None: parameters(robot), check=_check)


def plot(log, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["time"][:, 0]
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t, log["com_position"][:, 0], label="CoM x (truth)")
    ax[0].plot(t, log["robot_des_com_x"], "--", label="CoM x set point")
    ax[0].plot(t, log["com_position"][:, 2], label="CoM z (truth)")
    ax[0].plot(t, log["robot_des_com_z"], "--", label="CoM z set point")
    ax[0].set_ylabel("m")
    ax[0].legend(fontsize=7)
    quat = log["base_quaternion_wxyz"]
    ax[1].plot(t, 2 * np.arccos(np.clip(np.abs(quat[:, 0]), 0, 1)), label="torso tilt (truth)")
    ax[1].set_ylabel("rad")
    ax[1].legend(fontsize=7)
    ax[2].plot(t, log["spring_torque"], lw=0.8)
    ax[2].set_ylabel("spring torque [N m]")
    ax[3].plot(t, log["robot_internal_force_ref"], "--", label="F_int ref")
    ax[3].plot(t, log["robot_internal_force_measured"], label="F_int measured")
    ax[3].plot(t, np.linalg.norm(log["push_force"], axis=1), label="push |F|")
    ax[3].set_ylabel("N")
    ax[3].set_xlabel("time [s]")
    ax[3].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
