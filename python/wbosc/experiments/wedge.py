"""``wbosc run wedge``: balancing on a disjointed terrain with internal force feedback (Sec. VI-B,
Figs. 8-9).

Hume on the planarizer, the left foot on a front panel and the right foot on a rear panel, both
tilted in toward the robot (a convex V in the sagittal plane); the 5 kg planarizer linkage is not
in the controller's model. Tasks [CoM x, CoM z, pitch, roll], F_task,ref = 0, an internal force
pushing the feet outward into the panels, with or without sensor-based feedback (K_F).

Variants (``--variant``):
  hold      45°, feedback, CoM held (default)
  ellipse   45°, feedback, CoM on an elliptical path at constant angular rate (Fig. 8b)
  impedance 45°, feedback, low horizontal / high vertical CoM stiffness, pushed backwards and
            downwards (Fig. 8c)
  ff20      20°, feedforward only (Fig. 9)
  fb20      20°, feedback
  ff45      45°, feedforward only (the paper's robot could not stay up)
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from ..errors import InputError
from ..sim import world as world_mod
from .. import _core, robots
from . import stand
from .base import Experiment, Outcome, RunConfig

from .. import config as config_mod

_CFG = config_mod.load("experiments")["wedge"]
FEEDBACK_GAIN = _CFG["feedback_gain"]


def wedge_config(robot=None) -> dict:
    """config/experiments.toml's [wedge] with the robot description's [experiments.wedge] on top
    (internal_force, half_split, foot_y: the robot's own; a robot without that table cannot stand
    on the wedges)."""
    info = robots.load(robot)
    own = info.table("experiments").get("wedge")
    if own is None:
        raise InputError(f"the wedge experiment needs the robot description's [experiments.wedge] table "
                         f"(internal_force, half_split, foot_y); robot '{info.name}' has none")
    return config_mod.overlay(_CFG, own)

VARIANTS = {
    "hold": dict(angle=45.0, feedback=True),
    "ellipse": dict(angle=45.0, feedback=True, ellipse={"ax": 0.03, "az": 0.02, "period": 4.0, "start": 0.5}),
    "impedance": dict(angle=45.0, feedback=True, kp=[20.0, 400.0, 200.0, 210.0], kd=[9.0, 40.0, 15.0, 10.0],
                      pushes=[{"start": 2.0, "duration": 0.3, "force": [-40.0, 0.0, 0.0]},
                              {"start": 4.0, "duration": 0.3, "force": [0.0, 0.0, -80.0]}]),
    "ff20": dict(angle=20.0, feedback=False),
    "fb20": dict(angle=20.0, feedback=True),
    "ff45": dict(angle=45.0, feedback=False),
}
DEFAULT_DURATION = {"hold": 5.0, "ellipse": 8.0, "impedance": 6.0, "ff20": 5.0, "fb20": 5.0, "ff45": 5.0}


def wedge_geometry(info, angle_deg: float, half_split: float | None = None, foot_y: float | None = None,
                   clearance=0.002):
    """Foot-point targets on the two panels and the panels' normals (into the robot); half_split
    and foot_y default to the robot's [experiments.wedge] values."""
    wc = wedge_config(info)
    half_split = wc["half_split"] if half_split is None else half_split
    foot_y = wc["foot_y"] if foot_y is None else foot_y
    th = math.radians(angle_deg)
    r = info.metadata["foot_sphere_radius"] + clearance
    n_front = np.array([-math.sin(th), 0.0, math.cos(th)])
    n_rear = np.array([math.sin(th), 0.0, math.cos(th)])
    front = np.array([half_split, foot_y, half_split * math.tan(th)]) + r * n_front
    rear = np.array([-half_split, -foot_y, half_split * math.tan(th)]) + r * n_rear
    return [front.tolist(), rear.tolist()], [n_front.tolist(), n_rear.tolist()]


def params_for(variant: str, info) -> tuple[dict, list]:
    if variant not in VARIANTS:
        raise InputError(f"unknown wedge variant '{variant}' (known: {', '.join(VARIANTS)})")
    v = VARIANTS[variant]
    feet, normals = wedge_geometry(info, v["angle"])
    params = {
        "terrain": {"type": "wedges", "wedge_angle_deg": v["angle"]},
        "feet": feet,
        "normals": normals,
        "friction": 0.8,
        "internal_force": wedge_config(info)["internal_force"],
        "internal_force_method": stand.stand_config(info)["internal_force_method"],
        "internal_force_at_release": _core.StandOptions().internal_force_at_release,
        "internal_force_feedback": v["feedback"],
        "internal_force_gain": FEEDBACK_GAIN if v["feedback"] else 0.0,
        "kp": v.get("kp", stand.stand_config(info)["kp"]),
        "kd": v.get("kd", stand.stand_config(info)["kd"]),
        "ellipse": v.get("ellipse"),
        "controller": _core.StandOptions().controller,
        "qp_solver": _core.QpControllerOptions().solver,
    }
    return params, list(v.get("pushes", []))


def true_internal_force(log):
    """W_int applied to the simulator's contact forces: x̂ᵀ(F_r,left − F_r,right), F_r = forces on
    the environment (minus the forces on the robot), x̂ from the right to the left foot."""
    feet = log["foot_position"]
    x = feet[:, 0:3] - feet[:, 3:6]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    f_env_left, f_env_right = -log["foot_force"][:, 0:3], -log["foot_force"][:, 3:6]
    return np.sum(x * (f_env_left - f_env_right), axis=1)


def wedge_metrics(log, timing, fell, support_time):
    base = stand.metrics_from_log(log, timing, fell, support_time)
    t = log["time"][:, 0]
    rel = (log["robot_released"] > 0.5) & (t >= support_time + 0.2)
    com = log["com_position"][rel][:, [0, 2]]
    des = np.stack([log["robot_des_com_x"][rel], log["robot_des_com_z"][rel]], axis=1)
    track = np.linalg.norm(com - des, axis=1)
    ref = log["robot_internal_force_ref"][rel]
    meas = log["robot_internal_force_measured"][rel]
    true = true_internal_force(log)[rel]
    names = ("com_tracking_error_max_m", "com_tracking_error_rms_m", "internal_force_reference_n",
             "internal_force_statics_method1_n", "internal_force_error_ratio_rms", "internal_force_error_ratio_max",
             "internal_force_measured_mean_n", "internal_force_true_mean_n", "internal_force_true_error_ratio_rms",
             "internal_force_measured_vs_true_rms_n", "contact_violation_fraction")
    if not rel.any():  # a run that ends before 0.2 s after the release: nothing to measure (null)
        return {**base, **dict.fromkeys(names)}
    ratio = np.abs(ref - meas) / np.abs(ref)
    return {
        **base,
        "com_tracking_error_max_m": float(track.max()),
        "com_tracking_error_rms_m": float(np.sqrt(np.mean(track ** 2))),
        "internal_force_reference_n": float(ref[-1]),
        "internal_force_statics_method1_n": float(log["robot_statics_internal_force"][rel][-1]),
        "internal_force_error_ratio_rms": float(np.sqrt(np.mean(ratio ** 2))),
        "internal_force_error_ratio_max": float(ratio.max()),
        "internal_force_measured_mean_n": float(meas.mean()),
        "internal_force_true_mean_n": float(true.mean()),
        "internal_force_true_error_ratio_rms": float(np.sqrt(np.mean(((ref - true) / ref) ** 2))),
        "internal_force_measured_vs_true_rms_n": float(np.sqrt(np.mean((meas - true) ** 2))),
        "contact_violation_fraction": float(np.mean(log["robot_contact_violations"][rel] > 0)),
    }


def simulate(variant: str = "hold", seed: int = 0, duration: float | None = None, world=None, state="estimator",
             quiet: bool = True, overrides: dict | None = None, robot=None):
    info = robots.load(robot)
    params, pushes = params_for(variant, info)
    if overrides:
        params.update(config_mod.merge(parameters(variant, info), overrides))
    params["state"] = state
    duration = DEFAULT_DURATION[variant] if duration is None else duration
    log, timing, fell, cfg = stand.simulate(seed=seed, duration=duration, pushes=pushes, world=world, params=params,
                                            quiet=quiet, robot=info)
    log["true_internal_force"] = true_internal_force(log)
    return log, timing, fell, pushes


def parameters(variant: str | None = None, robot=None) -> dict:
    """What a run may override (--param KEY=VALUE): the internal force, its method (reference, statics, qp)
    and its feedback, the task gains."""
    p, _ = params_for(variant or "hold", robots.load(robot))
    return {k: p[k] for k in ("internal_force", "internal_force_method", "internal_force_at_release",
                              "internal_force_feedback", "internal_force_gain", "friction", "kp", "kd", "controller",
                              "qp_solver")}


def _simulate(cfg: RunConfig, quiet: bool = True) -> Outcome:
    from ..sim.world import LAST_WORLD

    state = cfg.state or "estimator"
    log, timing, fell, pushes = simulate(cfg.variant, cfg.seed, cfg.duration, cfg.world, state, quiet=quiet,
                                         overrides=cfg.params, robot=cfg.robot)
    base = parameters(cfg.variant, cfg.robot)
    eff = base if not cfg.params else config_mod.merge(base, cfg.params)
    metrics = dict(experiment="wedge", variant=cfg.variant, seed=cfg.seed, state_source=state,
                   angle_deg=VARIANTS[cfg.variant]["angle"], internal_force_feedback=eff["internal_force_feedback"],
                   internal_force_gain=eff["internal_force_gain"] if eff["internal_force_feedback"] else 0.0,
                   **wedge_metrics(log, timing, fell, stand.stand_config(cfg.robot)["support_time"]))
    metrics["truth_used_by_robot"] = state == "truth"
    from ..contact_metrics import run_contact_metrics

    metrics.update(run_contact_metrics(log, LAST_WORLD["config"], cfg.robot, stand.defaults(cfg.robot)["torque_limit"],
                                       cfg.seed))
    metrics.update(world_mod.outcome_metrics(LAST_WORLD["simulation"]))  # divergence, faults, safe state
    return Outcome(log, metrics, LAST_WORLD["xml"], LAST_WORLD["config"])


def world(variant: str | None = None, robot=None) -> dict:
    v = VARIANTS[variant or "hold"]
    return config_mod.merge(stand.world(None, robot), {"terrain": {"type": "wedges", "wedge_angle_deg": v["angle"]}})


def figures(log, metrics, folder) -> None:
    from ..report.figures import pushes_from_log

    plot(log, pushes_from_log(log), metrics.get("variant", "hold"), pathlib.Path(folder) / "wedge.png")


def _check(cfg: RunConfig) -> None:
    """The robot can stand on the wedges (its description has [experiments.wedge]), and the feet start
    on the variant's own panels (wedge_geometry): the terrain's shape stays the variant's."""
    wedge_config(cfg.robot)
    own = world(cfg.variant, cfg.robot)["terrain"]
    given = cfg.world.get("terrain") or {}
    for key in ("type", "wedge_angle_deg", "wedge_gap"):
        if key in given and given[key] != own.get(key, 0.0):
            raise InputError(f"the wedge experiment places the feet on its own panels: terrain.{key} must stay "
                             f"{own.get(key, 0.0)!r} for --variant {cfg.variant} (got {given[key]!r}; the 20 degree "
                             "panels are --variant ff20 or fb20)")
    if cfg.params and "internal_force_method" in cfg.params:
        stand.check_internal_force_method(cfg.params["internal_force_method"])


EXPERIMENT = Experiment(
    name="wedge", summary="balancing on two 20-45 degree panels with internal force control (Sec. VI-B, Figs. 8-9)",
    simulate=_simulate, figures=figures, default_duration=lambda v, robot=None: DEFAULT_DURATION[v], world=world,
    parameters=parameters, variants=tuple(VARIANTS), accepts=frozenset({"world", "state", "params"}), check=_check)


def plot(log, pushes, variant, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["time"][:, 0]
    rel = log["robot_released"] > 0.5
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ax[0].plot(log["robot_des_com_x"][rel], log["robot_des_com_z"][rel], "b--", label="set point")
    ax[0].plot(log["com_position"][rel, 0], log["com_position"][rel, 2], "r", lw=0.8, label="CoM (truth)")
    ax[0].set_xlabel("CoM x [m]")
    ax[0].set_ylabel("CoM z [m]")
    ax[0].axis("equal")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"wedge/{variant}: CoM path (Fig. 8b)")
    ax[1].plot(t, log["robot_internal_force_ref"], "b--", label="F_int desired")
    ax[1].plot(t, log["robot_internal_force_measured"], "r", lw=0.8, label="F_int measured (spring torques)")
    ax[1].plot(t, log["true_internal_force"], "k", lw=0.6, alpha=0.6, label="F_int true (contact forces)")
    for p in pushes:
        ax[1].axvspan(p["start"], p["start"] + p["duration"], color="orange", alpha=0.3)
    ax[1].set_xlabel("time [s]")
    ax[1].set_ylabel("N")
    ax[1].legend(fontsize=8)
    ax[1].set_title("internal force (Figs. 8-9); pushes shaded")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
