"""``wbosc run balance``: unsupported dynamic balancing by continuous stepping on flat ground
(Sec. VI-A), with the phase-space planner (Sec. V) and the stepping state machine (Fig. 6a).
``wbosc run walk --goal X Y`` walks to a goal and keeps balancing there; ``wbosc run terrain``
steps over the 7 cm platform following a moving goal with the CoM surface conforming to the
terrain (Fig. 5).

World presets (``--variant``): ``realistic`` (default: SEAs and torque loops, sensor noise and
bias, delays, the Appendix C estimator) and ``ideal`` (the paper's own simulation, Sec. V-A: zero
delay, perfect sensors, ideal torque sources, the true state).
"""
from __future__ import annotations

import functools
import math
import pathlib

import numpy as np

from .. import _core, config as config_mod
from ..errors import InputError
from .. import robots
from ..sim import world as world_mod
from ..sim.progress import run_with_progress
from .base import Experiment, Outcome

_CFG = config_mod.load("experiments")
SUPPORT_TIME = _CFG["balance"]["support_time"]


def experiment_config(robot, name: str) -> dict:
    """config/experiments.toml's [name] with the robot description's [experiments.name] on top."""
    info = robot if hasattr(robot, "description") else robots.load(robot)
    return config_mod.overlay(_CFG.get(name, {}), info.table("experiments").get(name, {}))

IDEAL_WORLD = {
    "latency": {"link_delay": 0.0},
    "sensors": {
        "joint_encoder": {"noise": 0.0, "velocity_noise": 0.0},
        "motor_encoder": {"noise": 0.0},
        "spring_torque": {"noise": 0.0},
        "imu": {"gyro_noise": 0.0, "gyro_bias": 0.0, "gyro_drift": 0.0, "accel_noise": 0.0},
        "mocap": {"delay": 0.0, "noise": 0.0, "occlusion_probability": 0.0, "dropout_rate": 0.0},
    },
}
PRESETS = ("realistic", "ideal")


def walking_world(info) -> dict:
    """The stepping experiments' changes to the robot's world: an SEA robot's torque loops pass the
    reference torque to the motor (Vallery's form, f = 1): the planner's model assumes the torque
    is delivered as commanded (the description's [experiments.balance] torque_feedforward; the
    stand and wedge keep the world's f = 0). A direct drive delivers it as it is."""
    b = experiment_config(info, "balance")
    if "torque_feedforward" in b and "torque_control" in info.table("world"):
        return {"torque_control": {"feedforward": float(b["torque_feedforward"])}}
    return {}


def start_feet(info) -> list:
    """(x, y) of the start pose's foot points (start_pose): under the hips, [experiments.balance] foot_y."""
    y = experiment_config(info, "balance")["foot_y"]
    return [(0.0, y), (0.0, -y)]


def start_pose(info, base_height=None, foot_y=None, shift=None):
    """Both feet under the hips, the torso shifted `shift` toward the left (first stance) foot:
    like the paper's robot, released as it takes its first step, not from a symmetric stance.
    Defaults: the description's [experiments.balance] base_height, foot_y and start_shift."""
    b = experiment_config(info, "balance")
    base_height = b["base_height"] if base_height is None else base_height
    foot_y = b["foot_y"] if foot_y is None else foot_y
    shift = b["start_shift"] if shift is None else shift
    r = info.metadata["foot_sphere_radius"] + 0.002
    return world_mod.stance_pose(info, [0.0, foot_y, r], [0.0, -foot_y, r], base_xy=(0.0, shift),
                                 base_height=base_height)


# the robot description's stepping tables and the WalkingOptions group each one sets, field for field
# (walking_options.hpp): a key is a C++ field's name; a field the table does not set keeps its C++
# default, the only default. [planner] sets PlannerParams (its kappa and t_prime pairs are the x and
# y values; paper_* and eigenvalues_* are Table II's values, kept for the stability check).
ROBOT_TABLES = {"timing": "timing", "replanning": "replanning", "foot_choice": "foot_choice", "dcm": "dcm", "swing": "swing",
               "terrain_perception": "terrain_options", "estimator": "estimator", "planner": "planner.params",
                "fault_monitor": "faults", "qp": "qp"}
_PLANNER_PAIRS = {"kappa", "t_prime"}
_PLANNER_REFERENCE = {"paper_kappa", "paper_t_prime", "eigenvalues_x", "eigenvalues_y"}
# The stepping's --param names and the field each sets (group as in ROBOT_TABLES' values; "" for
# WalkingOptions itself). kappa, t_prime, lift_height and torque_limit are the experiments' own.
STEPPING_PARAMS = {
    **{n: ("replanning", n) for n in ("replan_velocity_error", "replan_until", "replan_consistency",
                                      "early_landing_travel", "plan_at_liftoff")},
    **{n: ("foot_choice", n) for n in ("restep_margin", "restep_consistency", "abort_margin", "abort_landing",
                                        "min_pendulum_height")},
    **{n: ("planner.params", n) for n in ("dual_time", "adapt_timing", "max_timing_delay", "min_switch_velocity",
                                          "max_extension", "max_goal_bias", "max_step_x", "min_step_y", "max_step_y",
                                          "min_foot_separation", "max_foot_separation")},
    "min_landing_time": ("planner.params", "min_time_to_switch"),
    "pivot_at_footstep": ("planner", "pivot_at_footstep"),
    "step_strategy": ("", "step_strategy"),
    "internal_force_method": ("", "internal_force_method"),
    "controller": ("", "controller"), "controller_friction": ("", "friction"), "qp_solver": ("qp", "solver"),
    **{f"dcm_{n}": ("dcm", n) for n in ("step_width", "goal_gain", "max_goal_step", "offset_weight", "step_weight",
                                        "timing_weight", "min_landing", "max_landing")},
    "settle_time": ("estimator", "settle_time"),
    "swing_clearance": ("swing", "clearance"), "swing_reach": ("swing", "reach"), "swing_quintic": ("swing", "quintic"),
    "swing_lateral_reach": ("swing", "lateral_reach"), "swing_min_landing_duration": ("swing", "min_landing_duration"),
    "path_clearance": ("swing", "path_clearance"),
    **{n: ("terrain_options", n) for n in ("com_spacing", "edge_height", "edge_keepout", "drop_keepout")},
}


def _group(o, path: str):
    for part in filter(None, path.split(".")):
        o = getattr(o, part)
    return o


def _fields(obj) -> set:
    return {k for k in dir(obj) if not k.startswith("_") and not callable(getattr(obj, k))}


def apply_robot_config(o, robot_cfg) -> None:
    """Set WalkingOptions `o` from a robot description's stepping tables (ROBOT_TABLES); an unknown key
    is refused by name (a typo would otherwise leave the C++ default in force silently). The groups
    are WalkingOptions' own members (the bindings return references), set in place."""
    for table, path in ROBOT_TABLES.items():
        obj = _group(o, path)
        fields = _fields(obj)
        for key, value in robot_cfg.get(table, {}).items():
            if table == "planner" and key in _PLANNER_REFERENCE:
                continue
            if table == "planner" and key in _PLANNER_PAIRS:
                setattr(obj, f"{key}_x", value[0])
                setattr(obj, f"{key}_y", value[1])
            elif key in fields:
                setattr(obj, key, value)
            else:
                known = sorted(fields | (_PLANNER_PAIRS | _PLANNER_REFERENCE if table == "planner" else set()))
                where = robot_cfg.get("name", "the robot")
                raise InputError(f"robot description '{where}' [{table}]: unknown key '{key}' (known: {', '.join(known)})")


def configured_options(robot_cfg):
    """WalkingOptions with the C++ defaults and a robot description's stepping tables applied."""
    o = _core.WalkingOptions()
    apply_robot_config(o, robot_cfg)
    return o


def stepping_value(name: str, options):
    """A stepping option by its --param name, read from configured WalkingOptions."""
    path, field = STEPPING_PARAMS[name]
    return getattr(_group(options, path), field)


def walking_options(info, robot_cfg, params, height_map=None):
    """The robot software's options, grouped as WalkingOptions is (timing, swing, planner,
    estimator, terrain), from the robot description and the run's parameters."""
    o = _core.WalkingOptions()
    o.urdf = str(info.urdf)
    o.armature = info.armature
    o.left_foot, o.right_foot = info.metadata["foot_frames"]["left"], info.metadata["foot_frames"]["right"]
    est = o.estimator
    est.led_pattern = info.led_pattern()
    est.use_truth_state = params["state"] == "truth"
    apply_robot_config(o, robot_cfg)
    sea = robot_cfg.get("world", {}).get("sea")
    if sea is not None and "spring_stiffness" not in robot_cfg.get("fault_monitor", {}):
        o.faults.spring_stiffness = np.asarray(sea["spring_stiffness"], dtype=float)  # the robot knows its springs
    # the run's --param values on top
    for name, (path, field) in STEPPING_PARAMS.items():
        if name in params:
            obj = _group(o, path)
            value = params[name]
            setattr(obj, field, bool(value) if isinstance(getattr(obj, field), bool) else value)
    tm = o.timing
    tm.release_time = SUPPORT_TIME
    pp = o.planner.params
    if "kappa" in params:
        pp.kappa_x, pp.kappa_y = params["kappa"]
    if "t_prime" in params:
        pp.t_prime_x, pp.t_prime_y = params["t_prime"]
    pp.goal_x, pp.goal_y = params["goal"]
    pp.step_period = tm.transition * 2 + tm.lifting + tm.landing + tm.dual_support
    sp = o.planner
    sp.goal_speed = params["goal_speed"]
    sp.goal_x_end = params["goal_x_end"]
    sw = o.swing
    sw.lift_height = params["lift_height"]
    if height_map is not None:
        o.terrain = height_map
    g = robot_cfg["gains"]
    dual = [g["dual_support"][k] for k in ("com_z", "yaw", "pitch", "roll")]
    single = [g["single_support"][k] for k in ("com_z", "pitch", "roll", "foot_x", "foot_y", "foot_z")]
    o.dual_gains = _core.TaskGains(*(np.array([d[k] for d in dual]) for k in ("kp", "ki", "kd")))
    o.single_gains = _core.TaskGains(*(np.array([d[k] for d in single]) for k in ("kp", "ki", "kd")))
    o.torque_limit_stance = np.array(params["torque_limit"], dtype=float)
    o.foot_radius = info.metadata["foot_sphere_radius"]
    return o


def defaults(info) -> dict:
    """A stepping run's parameters before the run's own (the robot's lift height and torque limits)."""
    b = experiment_config(info, "balance")
    return {"state": None, "goal": (0.0, 0.0), "lift_height": b["lift_height"], "goal_speed": 0.0,
            "torque_limit": b["torque_limit"], "goal_x_end": 0.0, "start_shift": b["start_shift"]}


def simulate(preset="realistic", seed=0, duration=10.0, pushes=(), world=None, params=None, quiet=True,
             tick_timer=None, robot=None):
    """One stepping run: (log, timing, fell, steps). tick_timer (a _core.TickTimer, benchmarks
    only) times every tick of the robot software. `robot`: a name or description path (None: Hume)."""
    if preset not in PRESETS:
        raise InputError(f"unknown world preset '{preset}' (known: {', '.join(PRESETS)})")
    info = robots.load(robot)
    p = dict(defaults(info), **(params or {}))
    if p["state"] is None:
        p["state"] = "truth" if preset == "ideal" else "estimator"
    if not np.isfinite(duration) or duration <= 0:
        raise InputError(f"--duration must be a positive number of seconds, got {duration}")
    cfg = _stepping_world(preset, info)
    if p.get("world_terrain"):
        cfg = config_mod.merge(cfg, {"terrain": p["world_terrain"]})
    if world:
        cfg = config_mod.merge(cfg, world)
    q0 = start_pose(info, shift=p["start_shift"])
    pushes = world_mod.validate_pushes(pushes)
    ideal_torque = p.get("ideal_torque", preset == "ideal")
    sim = world_mod.make_simulation(cfg, info, q0, seed=seed, pushes=pushes, support_time=SUPPORT_TIME,
                                    truth_to_robot=p["state"] == "truth", ideal_torque=ideal_torque)
    try:
        o = walking_options(info, info.description, p, world_mod.perceived_height_map(cfg, seed))
        o.torque_limit_stance = o.torque_limit_stance * cfg["actuator_limits"]["scale"]  # the robot knows its motors
        walker = _core.WalkingBehavior(o)
    except ValueError as e:  # an impossible terrain option (the map itself was checked)
        raise InputError(str(e)) from None
    from ..sim import terrain as terrain_mod

    world_mod.warn_unperceived(cfg["terrain"], terrain_mod.reach_box(
        (0.0, p["start_shift"]), p["goal"],
        p["goal_x_end"] if p["goal_speed"] > 0 else None), seed)
    if tick_timer is None:
        sim.set_walking_robot(walker)
    else:
        sim.set_timed_walking_robot(walker, tick_timer)
    run_with_progress(sim, duration, quiet, steps=lambda: walker.steps)
    log = sim.log()
    tele = log.pop("telemetry")
    for i, name in enumerate(_core.WalkingBehavior.telemetry_names):
        log[f"robot_{name}"] = tele[:, i]
    return log, sim.timing, sim.fell, walker.steps


def robot_config(robot=None) -> dict:
    """A robot's description (its controller's tables: gains, timing, planner, ...), a copy."""
    import copy

    return copy.deepcopy(robots.load(robot).description)


def plan_samples(log):
    """Log sample indices at which a new plan shows: the nominal plans and the re-plans, not the
    lift-off plans (`plan_at_liftoff`, made as the lifting starts: the log sample before them is in
    the lift transition), which the nominal plan replaces."""
    t, pt, phase = log["time"][:, 0], log["robot_plan_time"], log["robot_phase"]
    change = np.nonzero(np.diff(pt) != 0)[0] + 1
    return [i for i in change if phase[max(int(np.searchsorted(t, pt[i])) - 1, 0)] != 2]


def step_events(log):
    """Touchdown times and the plans that predicted them (plan_samples)."""
    t = log["time"][:, 0]
    td = np.unique(log["robot_touchdown_time"][log["robot_touchdown_time"] > 0])
    pt = log["robot_plan_time"]
    plans = [{"time": pt[i], "switch": (log["robot_plan_switch_x"][i], log["robot_plan_switch_y"][i])}
             for i in plan_samples(log)]
    return t, td, plans


def metrics_from_log(log, timing, fell, steps):
    t = log["time"][:, 0]
    rel = (log["robot_released"] > 0.5) & (t > SUPPORT_TIME + 0.05)
    quat = log["base_quaternion_wxyz"]
    w, x, y, z = quat.T
    tilt = np.arccos(np.clip(1 - 2 * (x ** 2 + y ** 2), -1, 1))  # angle of the torso z axis from vertical
    com = log["com_position"]
    _, td, plans = step_events(log)
    errors = []
    for plan in plans:  # the touchdown that follows each plan
        later = td[td > plan["time"]]
        if len(later):
            k = np.searchsorted(t, later[0])
            if k < len(t):
                errors.append(np.hypot(com[k, 0] - plan["switch"][0], com[k, 1] - plan["switch"][1]))
    vel = log["com_velocity"]
    jumps = []
    for ttd in td:
        a, b = np.searchsorted(t, ttd - 0.004), np.searchsorted(t, ttd + 0.004)
        if 0 < a and b < len(t):
            jumps.append(np.linalg.norm(vel[b, :2] - vel[a, :2]))
    out = {
        "steps": int(steps),
        # steps aborted because their foot could only land beside the stance foot (abort_margin)
        "step_aborts": int(log["robot_step_aborts"][-1]) if len(t) else 0,
        "fell": bool(fell),
        "duration_s": float(timing["sim_time"]),
        "real_time_factor": float(timing["sim_time"] / max(timing["wall"], 1e-9)),
        "max_orientation_error_rad": float(tilt[rel].max()) if rel.any() else None,
        "max_com_height_error_m": float(np.abs(com[rel, 2] - log["robot_com_height_des"][rel]).max()) if rel.any() else None,
        "planner_prediction_error_rms_m": float(np.sqrt(np.mean(np.square(errors)))) if errors else None,
        "touchdown_com_velocity_jump_rms_mps": float(np.sqrt(np.mean(np.square(jumps)))) if jumps else None,
        "yaw_drift_max_rad": float(np.abs(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y ** 2 + z ** 2)))[rel].max()) if rel.any() else None,
        "truth_used_by_robot": False,
    }
    # the estimator against truth and its two baselines, from the same run's messages (the
    # estimator runs in every run; with --state truth the controller just does not use it)
    from .stand import orientation_errors

    out.update(orientation_errors(log, rel))
    return out


TERRAIN_VARIANTS = ("stairs", "slope", "rough", "slippery")  # besides realistic and ideal (the platform)


def terrain_kind(variant: str | None) -> str:
    return variant if variant in TERRAIN_VARIANTS else "platform"


def terrain_world(kind: str = "platform") -> dict:
    """The world's [terrain] for a terrain walk: the default geometry of `kind` (config/world.toml)."""
    return dict(world_mod.default_world_config()["terrain"], type=kind)


def terrain_params(kind: str = "platform", terrain: dict | None = None, robot=None) -> dict:
    """A terrain walk (Fig. 5): the world's terrain of `kind`, and a goal that moves along x at
    goal_speed until goal_past_end beyond the far end of `terrain` (the world's effective [terrain];
    default: the default geometry of `kind`). A terrain without a far end (flat, wedges) has the
    goal move goal_past_end from the start. The robot perceives the terrain as a height map
    (landing heights, edges, swing clearance and the CoM surface from it)."""
    from ..sim import terrain as terrain_mod

    tc = experiment_config(robots.load(robot), "terrain")
    end = terrain_mod.crossing_end(terrain if terrain is not None else terrain_world(kind))
    return {"world_terrain": {"type": kind}, "goal_speed": tc["goal_speed"],
            "goal_x_end": (0.0 if end is None else end) + tc["goal_past_end"],
            "swing_quintic": tc["swing_quintic"]}


def parameters(mode: str = "balance", robot=None) -> dict:
    """What a run may override (--param KEY=VALUE): the planner's and the stepping's own numbers
    (defaults from the robot description's [planner], [estimator] and [experiments.balance], and
    config/experiments.toml)."""
    info = robots.load(robot)
    hc = info.description
    pl = hc["planner"]
    d = defaults(info)
    p = {"kappa": list(pl["kappa"]), "t_prime": list(pl["t_prime"]),
         "lift_height": d["lift_height"], "torque_limit": list(d["torque_limit"]), "start_shift": d["start_shift"]}
    o = configured_options(hc)
    p.update({name: stepping_value(name, o) for name in STEPPING_PARAMS})
    if mode == "terrain":
        t = terrain_params(robot=info)
        p.update(goal_speed=t["goal_speed"], swing_quintic=t["swing_quintic"])
    return p


def _stepping_world(preset: str | None, info=None) -> dict:
    """The robot's world with the stepping experiments' torque loops, and the ideal preset's changes."""
    info = info if info is not None else robots.load(None)
    cfg = config_mod.merge(world_mod.default_world_config(info), walking_world(info))
    return config_mod.merge(cfg, IDEAL_WORLD) if (preset or "realistic") == "ideal" else cfg


def world(variant: str | None = None, mode: str = "balance", robot=None) -> dict:
    cfg = _stepping_world(variant, robots.load(robot))
    if mode == "terrain":
        cfg = config_mod.merge(cfg, {"terrain": terrain_params(terrain_kind(variant), robot=robot)["world_terrain"]})
    return cfg


def _simulate(cfg, quiet: bool = True, mode: str = "balance"):
    from ..sim.world import LAST_WORLD

    variant = cfg.variant or "realistic"
    preset = "ideal" if variant == "ideal" else "realistic"
    # default: the ideal world controls on the true state, the realistic one on its estimator
    state = cfg.state or ("truth" if preset == "ideal" else "estimator")
    params = {"state": state}
    if mode == "walk":
        if cfg.goal is None:
            raise InputError("walk needs --goal X Y")
        params["goal"] = tuple(cfg.goal)
    if mode == "terrain":
        params.update(terrain_params(terrain_kind(variant), _EXPERIMENTS[mode].effective_terrain(cfg), robot=cfg.robot))
    if cfg.params:
        params.update(config_mod.merge(parameters(mode, cfg.robot), cfg.params))
    log, timing, fell, steps = simulate(preset, cfg.seed, cfg.duration, cfg.pushes, cfg.world, params, quiet=quiet,
                                        robot=cfg.robot)
    metrics = dict(experiment=mode, preset=variant, seed=cfg.seed, state_source=state,
                   **metrics_from_log(log, timing, fell, steps))
    metrics["truth_used_by_robot"] = state == "truth"
    if mode == "walk":
        com = log["com_position"][-1]
        metrics["goal"] = list(cfg.goal)
        metrics["final_distance_to_goal_m"] = float(np.hypot(com[0] - cfg.goal[0], com[1] - cfg.goal[1]))
    if mode == "terrain":
        metrics["terrain"] = LAST_WORLD["config"]["terrain"]["type"]
        metrics.update(crossing(log, LAST_WORLD["config"]["terrain"], standing_height=_standing_height(cfg.robot)))
    metrics["time_outside_map_s"] = time_outside_map(log, LAST_WORLD["config"]["terrain"])
    from ..contact_metrics import run_contact_metrics

    limit = np.asarray(dict(defaults(robots.load(cfg.robot)), **params)["torque_limit"], dtype=float)
    limit = limit * LAST_WORLD["config"]["actuator_limits"]["scale"]  # the controllers' limits of the run
    metrics.update(run_contact_metrics(log, LAST_WORLD["config"], cfg.robot, limit, cfg.seed))
    metrics.update(world_mod.outcome_metrics(LAST_WORLD["simulation"]))  # divergence, faults, safe state
    return Outcome(log, metrics, LAST_WORLD["xml"], LAST_WORLD["config"])


def figures(log, metrics, folder) -> None:
    from ..report.figures import stepping_figures

    stepping_figures(log, pathlib.Path(folder))


def _standing_height(robot) -> float:
    """m above the ground under it: the torso origin higher than this is standing (crossing(); the
    description's [experiments.terrain] standing_height)."""
    return float(experiment_config(robots.load(robot), "terrain")["standing_height"])


def _terrain_duration(variant: str | None, robot=None) -> float:
    """Long enough for the moving goal to take the CoM past the terrain's far end, and 12 s more:
    the realistic robot trails the goal by about 0.45 m (0.2 m before the swing loops damped the
    deflection rate, with 8 s more; docs/world.md) and then stands."""
    t = terrain_params(terrain_kind(variant), robot=robot)
    past = experiment_config(robots.load(robot), "terrain")["goal_past_end"]
    return float(max(25.0, math.ceil((t["goal_x_end"] - past + 0.1) / t["goal_speed"] + 12.0)))


def _experiment(mode: str, summary: str, duration: float, **kw) -> Experiment:
    accepts = {"world", "pushes", "state", "params"} | ({"goal"} if mode == "walk" else set())
    variants = PRESETS + (TERRAIN_VARIANTS if mode == "terrain" else ())
    exp = Experiment(name=mode, summary=summary, simulate=functools.partial(_simulate, mode=mode), figures=figures,
                     default_duration=_terrain_duration if mode == "terrain" else (lambda v, robot=None: duration),
                     world=lambda v, robot=None: world(v, mode, robot), parameters=lambda v, robot=None: parameters(mode, robot),
                     variants=variants, accepts=frozenset(accepts), check=functools.partial(_check, mode=mode), **kw)
    _EXPERIMENTS[mode] = exp
    return exp


_EXPERIMENTS: dict = {}  # mode -> its Experiment


def plot(log, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["time"][:, 0]
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(t, log["com_position"][:, 0], label="CoM x")
    ax[0].plot(t, log["com_position"][:, 1], label="CoM y")
    ax[0].plot(t, log["foot_position"][:, 0], lw=0.6, label="left foot x")
    ax[0].plot(t, log["foot_position"][:, 4], lw=0.6, label="right foot y")
    ax[0].legend(fontsize=7)
    ax[0].set_ylabel("m")
    ax[1].plot(t, log["com_position"][:, 2], label="CoM z")
    ax[1].plot(t, log["robot_com_height_des"], "--", label="set point")
    ax[1].legend(fontsize=7)
    ax[2].plot(t, log["robot_phase"], label="phase")
    ax[2].plot(t, log["robot_steps"] / max(1, log["robot_steps"].max()), label="steps (normalised)")
    ax[2].legend(fontsize=7)
    ax[2].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def crossing(log, terrain: dict | None = None, standing_height: float = 0.5) -> dict:
    """crossed: the CoM got 0.1 m beyond the terrain's far end (the platform's far edge, the
    last stair, the top of the slope, the end of the rough or slippery patch) with the robot
    standing (torso origin above `standing_height` m over the ground there: the robot
    description's [experiments.terrain] standing_height) at that moment; `fell` still reports a
    later fall. `terrain`:
    the world's [terrain] (default: the platform). A terrain without a far end (flat, wedges)
    has nothing to cross: crossed and crossing_time_s are None."""
    from ..sim import terrain as terrain_mod

    terrain = terrain if terrain is not None else terrain_world("platform")
    end = terrain_mod.crossing_end(terrain)
    t = log["time"][:, 0]
    if end is None:
        return {"crossed": None, "crossing_time_s": None, "max_com_x_m": float(log["com_position"][:, 0].max())}
    beyond = np.nonzero(log["com_position"][:, 0] > end + 0.1)[0]
    standing = log["base_position"][:, 2] > standing_height + float(terrain_mod.height(terrain, end + 0.1, 0.0))
    crossed = bool(len(beyond) and standing[beyond[0]])
    return {"crossed": crossed, "crossing_time_s": float(t[beyond[0]]) if crossed else None,
            "max_com_x_m": float(log["com_position"][:, 0].max())}


def time_outside_map(log, terrain: dict) -> float:
    """Seconds during which a foot point or the CoM's ground projection was outside the perceived
    height map's map_extent (the robot perceives the map's edge values there)."""
    from ..sim import terrain as terrain_mod

    t = log["time"][:, 0]
    if len(t) < 2:
        return 0.0
    feet, com = log["foot_position"], log["com_position"]
    out = (terrain_mod.outside_map(terrain, com[:, 0], com[:, 1]) | terrain_mod.outside_map(terrain, feet[:, 0], feet[:, 1])
           | terrain_mod.outside_map(terrain, feet[:, 3], feet[:, 4]))
    return float(np.count_nonzero(out) * np.median(np.diff(t)))


def _check(cfg, mode: str) -> None:
    """The stepping experiments start with both feet on level ground at z = 0, the torso between
    the feet (start_shift)."""
    from ..sim import terrain as terrain_mod

    shift = (cfg.params or {}).get("start_shift")
    if shift is not None:
        foot_y = experiment_config(robots.load(cfg.robot), "balance")["foot_y"]
        if not (math.isfinite(shift) and abs(shift) < foot_y):
            raise InputError(f"start_shift must be a finite lateral shift of the torso (m) within the start feet "
                             f"(|start_shift| < {foot_y:g}), got {shift}")

    if cfg.world.get("terrain"):
        terrain_mod.check_level_start(_EXPERIMENTS[mode].effective_terrain(cfg), start_feet(robots.load(cfg.robot)),
                                      mode, cfg.seed)


def largest_recovered_push(preset="ideal", direction=(1.0, 0.0, 0.0), duration=0.1, start=3.0, horizon=4.0,
                           hi=40.0, iterations=6, seed=0, robot=None):
    """Bisection on the impulse (N·s) of a `duration` push on the torso in `direction` (world):
    the largest for which the robot keeps stepping for `horizon` s after it."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    lo = 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        push = [{"start": start, "duration": duration, "force": (d * mid / duration).tolist()}]
        _, _, fell, _ = simulate(preset, seed=seed, duration=start + duration + horizon, pushes=push, robot=robot)
        lo, hi = (mid, hi) if not fell else (lo, mid)
    return lo


BALANCE = _experiment("balance", "unsupported balancing by continuous stepping on flat ground (Sec. VI-A)", 20.0)
WALK = _experiment("walk", "walk to --goal X Y and keep balancing there", 20.0)
TERRAIN_EXPERIMENT = _experiment(
    "terrain", "walk over terrain following a moving goal: the 7 cm platform (Fig. 5; variants realistic, "
    "ideal), stairs, slope, rough, slippery", 25.0,
    # crossed is None on a terrain with nothing to cross (flat, wedges): standing is then the success
    success=lambda m: m.get("crossed") is not False and not m.get("fell", False) and not m.get("safe_state", False))
