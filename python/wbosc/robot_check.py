"""``wbosc robot check NAME|PATH``: the checks a robot description must pass before it runs.

1. it loads: the URDF through Pinocchio (its mass matrix usable), every frame and joint it names;
2. Pinocchio and MuJoCo describe the same robot: the world's model (its own MJCF, or the one
   built from the URDF) gives the same mass matrix, gravity, CoM and foot positions at random
   states, to 1e-8 relative;
3. the start poses are reachable within the joint limits (the stepping experiments' and the
   stand's);
4. the phase-space planner's step-to-step map is stable at the robot's operating point
   (eigenvalues inside the unit circle, per axis);
5. the controller's torque limits are within the actuators' (a controller asking for more than
   the motors give is a description error).

Each check prints one line, ``ok`` or ``FAIL`` with the reason; the exit code is 0 if all pass,
2 (bad input) if one fails or the description does not load.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError

TOL = 1e-8


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(1.0, np.linalg.norm(b)))


def model_agreement(info, states: int = 20, seed: int = 0) -> dict:
    """The largest relative disagreement between Pinocchio and MuJoCo over random states: mass
    matrix, gravity, CoM and the feet."""
    import mujoco

    from . import conventions as cv
    from .sim.robot_mjcf import robot_mjcf
    from .sim.world import default_world_config

    model = info.robot_model()
    m = mujoco.MjModel.from_xml_string(robot_mjcf(info, default_world_config(info)))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    base = m.body(info.metadata["base_frame"]).id
    # MuJoCo's joints in the MJCF's order (the URDF's), Pinocchio's in its own: matched by name
    names = list(model.actuated_joint_names)
    qadr = [int(m.jnt_qposadr[m.joint(n).id]) for n in names]
    P = np.r_[np.arange(6), [int(m.jnt_dofadr[m.joint(n).id]) for n in names]]  # Pinocchio dof -> MuJoCo dof
    feet = list(info.metadata["foot_frames"].values())
    lo, hi = model.joint_lower_limits, model.joint_upper_limits
    cont = np.asarray(model.continuous_joints, dtype=bool)
    worst = {"mass_matrix": 0.0, "gravity": 0.0, "com": 0.0, "feet": 0.0}
    for _ in range(states):
        q = model.neutral_configuration()
        q[:3] = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        joints = rng.uniform(np.where(cont, -np.pi, np.maximum(lo, -np.pi)), np.where(cont, np.pi, np.minimum(hi, np.pi)))
        q = model.with_joint_positions(q, joints)
        model.update(q, np.zeros(model.nv))
        qpos = cv.pinocchio_to_mujoco_configuration(q)  # MuJoCo's conventions, Pinocchio's joint order
        d.qpos[:7] = qpos[:7]
        d.qpos[qadr] = model.joint_positions(q)
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        M = M[np.ix_(P, P)]
        qpos_p = np.r_[qpos[:7], model.joint_positions(q)]
        worst["mass_matrix"] = max(worst["mass_matrix"], _rel(model.mass_matrix(), cv.mujoco_to_pinocchio_mass_matrix(qpos_p, M)))
        worst["gravity"] = max(worst["gravity"], _rel(model.gravity(), cv.mujoco_to_pinocchio_force(qpos_p, d.qfrc_bias[P])))
        worst["com"] = max(worst["com"], _rel(model.com_position(), d.subtree_com[base]))
        for f in feet:
            worst["feet"] = max(worst["feet"], _rel(model.frame_position(f), d.site_xpos[m.site(f).id]))
    return worst


def run(spec) -> list[tuple[str, bool, str]]:
    """The checks of a robot description: (name, passed, detail) each."""
    from . import planning, robots
    from .experiments import balance, stand

    out = []
    info = robots.load(spec)  # an InputError here is the first check's failure: exit 2
    model = info.robot_model()
    out.append(("loads", True, f"{info.name}: {model.num_actuated} actuated joints, {model.total_mass:.4f} kg, "
                               f"feet {info.metadata['foot_frames']['left']} / {info.metadata['foot_frames']['right']}"))
    try:
        worst = model_agreement(info)
        bad = {k: v for k, v in worst.items() if not v <= TOL}
        out.append(("pinocchio-mujoco", not bad, ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
                    + (f" (beyond {TOL})" if bad else f" (all within {TOL})")))
    except InputError as e:
        out.append(("pinocchio-mujoco", False, str(e)))
    for name, pose in (("start pose (balance)", lambda: balance.start_pose(info)),
                       ("start pose (stand)", lambda: stand.start_pose(info, stand.defaults(info)))):
        try:
            q = pose()
            out.append((name, True, f"base at {q[2]:.3f} m, joints within their limits"))
        except (InputError, KeyError) as e:
            out.append((name, False, str(e)))
    try:
        from .cli import plan_operating_point

        op = plan_operating_point(info)
        lams = [planning.eigenvalues(op["height"], op["period"], op["t_prime"][i], op["kappa"][i], op["dual_time"])
                for i in (0, 1)]
        rho = [float(np.max(np.abs(lam))) for lam in lams]
        out.append(("planner", max(rho) < 1.0, f"h {op['height']:.3f} m, T {op['period']:.3f} s: |lambda| x "
                    + ", ".join(f"{abs(v):.3f}" for v in lams[0]) + "; y " + ", ".join(f"{abs(v):.3f}" for v in lams[1])))
    except (InputError, KeyError) as e:
        out.append(("planner", False, str(e)))
    limits = np.asarray(info.metadata["effort_limit"], float)
    world = info.table("world")
    motor = np.asarray(world["sea"]["motor_torque_limit"] if "sea" in world else world["direct_drive"]["torque_limit"], float)
    ctl = np.asarray(balance.experiment_config(info, "balance")["torque_limit"], float)
    ok = ctl.shape == motor.shape and bool(np.all(ctl <= motor + 1e-12)) and bool(np.all(ctl <= limits + 1e-12))
    out.append(("torque limits", ok, f"controller {ctl.max():g} N m at most, actuators {motor.min():g}-{motor.max():g}, "
                                     f"URDF/description {limits.min():g}-{limits.max():g}"))
    return out


def main(spec) -> int:
    results = run(spec)
    for name, passed, detail in results:
        print(f"{'ok  ' if passed else 'FAIL'} {name}: {detail}")
    return 0 if all(p for _, p, _ in results) else 2
