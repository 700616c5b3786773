"""``wbosc run drop``: Hume dropped onto flat ground with its joints held by a PD.

The first world experiment (before the SEA world and WBOSC exist): it shows the MuJoCo model
and the controller's model describe the same robot (the start pose is computed with the
controller's RobotModel and checked in the MuJoCo world), and that the world integrates the
stiff contact stably. A point-foot biped has no support polygon, so with joints merely held it
tips over once it lands: that is the expected outcome, recorded in ``metrics.json``.
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

from .. import conventions
from ..errors import InputError
from .. import config as config_mod, robots
from .base import Experiment, Outcome, RunConfig

DEFAULTS = {"duration": 2.0, "drop_height": 0.05, "kp": 300.0, "kd": 10.0, "log_rate": 200.0}


def start_state(info, drop_height: float):
    """Crouched pose, base placed so the lowest foot sphere is `drop_height` above the floor."""
    model = info.robot_model(tracked_frames=list(info.foot_frames.values()))
    q = model.with_joint_positions(model.neutral_configuration(), np.asarray(info.metadata["crouched_pose"], float))
    model.update(q, np.zeros(model.nv))
    lowest = min(model.frame_position(f)[2] for f in info.foot_frames.values())
    q[2] = -lowest + info.metadata["foot_sphere_radius"] + drop_height
    return q


def drop_config(robot=None) -> dict:
    """DEFAULTS with the robot description's [experiments.drop] on top (e.g. its PD gains)."""
    return config_mod.overlay(DEFAULTS, robots.load(robot).table("experiments").get("drop", {}))


def simulate(seed: int = 0, duration: float | None = None, robot=None) -> tuple[dict, dict]:
    """(log, metrics) of one drop of the robot's own MuJoCo model (its description's, or the one
    built from its URDF) on the plain floor."""
    import mujoco

    from ..sim.robot_mjcf import robot_mjcf

    info = robots.load(robot)
    cfg = drop_config(info)
    duration = cfg["duration"] if duration is None else float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise InputError(f"--duration must be a positive number of seconds, got {duration}")
    m = mujoco.MjModel.from_xml_string(robot_mjcf(info))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)

    q0 = start_state(info, cfg["drop_height"])
    joints = np.asarray(info.metadata["crouched_pose"], float)
    joints = joints + rng.normal(0.0, 1e-3, size=joints.size)  # the seed perturbs the pose slightly
    d.qpos[:7] = conventions.pinocchio_to_mujoco_configuration(q0[:7].copy())
    d.qpos[7:] = joints  # MuJoCo: one entry per hinge
    mujoco.mj_forward(m, d)
    q_hold = d.qpos[7:].copy()
    kp, kd = cfg["kp"], cfg["kd"]

    steps = int(round(duration / m.opt.timestep))
    every = max(1, int(round(1.0 / (cfg["log_rate"] * m.opt.timestep))))
    foot_sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f) for f in info.foot_frames.values()]
    log = {k: [] for k in ("time", "base_position", "base_quaternion_wxyz", "joint_position", "foot_height",
                           "joint_torque", "energy")}
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    t_wall = time.perf_counter()
    for k in range(steps):
        tau = kp * (q_hold - d.qpos[7:]) - kd * d.qvel[6:]
        d.qfrc_applied[6:] = tau
        mujoco.mj_step(m, d)
        if k % every == 0:
            log["time"].append(d.time)
            log["base_position"].append(d.qpos[:3].copy())
            log["base_quaternion_wxyz"].append(d.qpos[3:7].copy())
            log["joint_position"].append(d.qpos[7:].copy())
            log["foot_height"].append([d.site_xpos[s][2] for s in foot_sites])
            log["joint_torque"].append(tau.copy())
            log["energy"].append(d.energy.sum())
    wall = time.perf_counter() - t_wall
    arrays = {k: np.asarray(v) for k, v in log.items()}
    if not all(np.isfinite(a).all() for a in arrays.values()):
        raise RuntimeError("drop: the simulation produced non-finite values")

    foot_h = arrays["foot_height"]
    landed = np.nonzero(foot_h.min(axis=1) <= info.metadata["foot_sphere_radius"] + 1e-3)[0]
    base_z = arrays["base_position"][:, 2]
    metrics = {
        "experiment": "drop",
        "seed": seed,
        "duration_s": duration,
        "real_time_factor": duration / wall,
        "start_base_height_m": float(q0[2]),
        "touchdown_time_s": float(arrays["time"][landed[0]]) if landed.size else None,
        "final_base_height_m": float(base_z[-1]),
        "min_foot_sphere_height_m": float(foot_h.min()),
        "fell": bool(base_z[-1] < 0.5 * q0[2]),
        "truth_used_by_robot": False,
    }
    arrays["time"] = arrays["time"].reshape(-1, 1)
    return arrays, metrics


def figures(arrays: dict, metrics: dict, folder: pathlib.Path) -> None:
    plot(arrays, pathlib.Path(folder) / "drop.png")


def plot(arrays: dict, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arrays["time"].ravel()
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    ax[0].plot(t, arrays["base_position"][:, 2], label="base height")
    ax[0].plot(t, arrays["foot_height"], label=["left foot", "right foot"])
    ax[0].set_ylabel("height [m]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, arrays["joint_position"])
    ax[1].set_ylabel("joint position [rad]")
    ax[2].plot(t, arrays["energy"])
    ax[2].set_ylabel("energy [J]")
    ax[2].set_xlabel("time [s]")
    fig.suptitle("Hume dropped onto flat ground, joints held by PD")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _simulate(cfg: RunConfig, quiet: bool = True) -> Outcome:
    log, metrics = simulate(cfg.seed, cfg.duration, robot=cfg.robot)
    return Outcome(log, metrics)


EXPERIMENT = Experiment(
    name="drop", summary="the robot dropped onto flat ground, joints held by a PD (its plain model file)",
    simulate=_simulate, figures=figures, default_duration=lambda v, robot=None: drop_config(robot)["duration"],
    world=lambda v, robot=None: {}, parameters=lambda v, robot=None: drop_config(robot), accepts=frozenset(), video=False,
    # a point-foot biped with held joints tips over once it lands: success is a clean landing
    success=lambda m: m.get("touchdown_time_s") is not None and m["min_foot_sphere_height_m"] > 0.005)
