"""What a run did to its contacts and its actuators, from the world's truth log, for every
controller and robot: how close the simulated contact forces came to the friction cone, how far the
loaded feet slid, and how long a joint's torque command sat at its limit.

friction_cone_use_max   max over the loaded samples of |f_t| / (μ f_n): the tangential part of a
                        foot's contact force over what the ground's friction holds (1: the cone's
                        edge; the foot slides beyond). f_n along the terrain's normal under the
                        foot (the terrain description's surfaces: level pieces up, the ramp's and
                        the panels' own, rough ground by central differences), μ the
                        ground's there (the slippery patch's on it, else physics.friction)
foot_slip_total_m       how far the loaded feet slid: each loaded interval's net horizontal
                        displacement of the foot, summed over both feet and the run
time_at_torque_limit_s  time during which some joint's torque command was at its limit (within
                        0.1 %)

A foot is loaded where f_n exceeds LOADED_FRACTION of the robot's weight (below that the ratio is
the noise of a touching foot, not a grip).
"""
from __future__ import annotations

import math

import numpy as np

from .sim import terrain as terrain_mod

LOADED_FRACTION = 0.05
G = 9.81


def ground_normals(terrain: dict, x, y, seed: int = 0, h: float = 0.005) -> np.ndarray:
    """Unit normals (N, 3) of the terrain's surfaces at (x, y). Level pieces (flat, the platform,
    stairs, the slippery mat) point up: a difference quotient across a step's edge would tilt the
    normal of a foot standing beside it. The slope's ramp and the wedges' panels have their own;
    rough ground is smooth, its normal from central differences."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    n = np.zeros(x.shape + (3,))
    n[..., 2] = 1.0
    kind = terrain["type"]
    if kind == "slope":
        a, length, ang = terrain["slope_start"], terrain["slope_length"], math.radians(terrain["slope_deg"])
        on = (x > a) & (x < a + length) & (np.abs(y) <= 1.0)
        n[on] = [-math.sin(ang), 0.0, math.cos(ang)]
    elif kind == "wedges":
        ang = math.radians(terrain["wedge_angle_deg"])
        r = np.abs(x) - terrain["wedge_gap"] / 2
        on = (r > 0) & (np.abs(y) <= 0.5)
        s = np.sign(x[on])
        n[on] = np.stack([-s * math.sin(ang), np.zeros_like(s), np.full_like(s, math.cos(ang))], axis=-1)
    elif kind == "rough":
        dzdx = (terrain_mod.height(terrain, x + h, y, seed) - terrain_mod.height(terrain, x - h, y, seed)) / (2 * h)
        dzdy = (terrain_mod.height(terrain, x, y + h, seed) - terrain_mod.height(terrain, x, y - h, seed)) / (2 * h)
        n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return n


def ground_friction(terrain: dict, mu: float, x, y) -> np.ndarray:
    """The Coulomb coefficient of the ground at (x, y)."""
    out = np.full(np.shape(x), float(mu))
    if terrain.get("type") == "slippery":
        a, length = terrain["patch_start"], terrain["patch_length"]
        out[(x >= a) & (x <= a + length) & (np.abs(y) <= 1.0)] = terrain["patch_friction"]
    return out


def contact_metrics(log: dict, world: dict, mass: float, torque_limit, seed: int = 0) -> dict:
    """The three metrics above from a run's log and its effective world configuration."""
    t = log["time"][:, 0]
    if len(t) < 2:
        return {"friction_cone_use_max": None, "foot_slip_total_m": None, "time_at_torque_limit_s": None}
    dt = float(np.median(np.diff(t)))
    feet, forces = log["foot_position"], log["foot_force"]
    terrain, mu = world["terrain"], world["physics"]["friction"]
    use_max, slip = 0.0, 0.0
    for k in range(feet.shape[1] // 3):
        p, f = feet[:, 3 * k:3 * k + 3], forces[:, 3 * k:3 * k + 3]
        n = ground_normals(terrain, p[:, 0], p[:, 1], seed)
        fn = np.sum(f * n, axis=1)
        ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
        loaded = fn > LOADED_FRACTION * mass * G
        if loaded.any():
            m = ground_friction(terrain, mu, p[:, 0], p[:, 1])
            use_max = max(use_max, float(np.max(ft[loaded] / (m[loaded] * fn[loaded]))))
        # each loaded interval's net horizontal displacement (robust to the contact's micrometre
        # jitter, which a path length would sum up)
        edges = np.flatnonzero(np.diff(np.r_[0, loaded.astype(np.int8), 0]))
        for s, e in zip(edges[::2], edges[1::2]):
            slip += float(np.linalg.norm(p[e - 1, :2] - p[s, :2]))
    limit = np.asarray(torque_limit, dtype=float)
    tau = log["torque_command"]
    at_limit = np.any(np.abs(tau) >= 0.999 * limit[None, :], axis=1)
    return {"friction_cone_use_max": use_max, "foot_slip_total_m": slip,
            "time_at_torque_limit_s": float(np.count_nonzero(at_limit) * dt)}


def run_contact_metrics(log: dict, world: dict, robot, torque_limit, seed: int = 0) -> dict:
    """contact_metrics for a run of `robot` (a ModelInfo, name or description path): its mass from
    its model."""
    from . import robots

    info = robots.load(robot)
    return contact_metrics(log, world, info.robot_model(tracked_frames=[]).total_mass, torque_limit, seed)
