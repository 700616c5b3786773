"""Pinocchio (the controller's URDF) and MuJoCo (the world's MJCF) describe the same robot.

For each shipped robot (Hume's own MJCF; Bolt's built from its URDF and description,
sim/robot_mjcf.py), at 100 random configurations and velocities: mass matrix, gravity,
Coriolis, CoM, foot and IMU positions and Jacobians agree to 1e-8 relative after the convention
conversions.
"""
import mujoco
import numpy as np
import pytest

from wbosc import conventions as cv

from .conftest import random_state

N_STATES = 100
TOL = 1e-8


def rel_err(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(1.0, np.linalg.norm(b))


@pytest.fixture(scope="module", params=["hume", "bolt"])
def robot(request):
    import wbosc
    from wbosc.models import example_robot_data_dir

    if request.param == "bolt" and example_robot_data_dir() is None:
        pytest.skip("Bolt's URDF comes from example-robot-data (pip install 'wbosc[robots]')")
    return wbosc.robots.load(request.param)


@pytest.fixture(scope="module")
def both(robot):
    from wbosc.sim.robot_mjcf import robot_mjcf

    model = robot.robot_model()
    m = mujoco.MjModel.from_xml_string(robot_mjcf(robot, robot.table("world")))
    return model, m, mujoco.MjData(m)


def test_same_joints_same_order(both):
    model, m, _ = both
    mj_names = [m.joint(i).name for i in range(1, m.njnt)]
    assert mj_names == list(model.actuated_joint_names)
    assert m.nv == model.nv and m.nq == model.nq


def test_same_mass_and_armature(both, robot):
    model, m, _ = both
    assert abs(m.body_mass.sum() - model.total_mass) < 1e-12
    assert np.allclose(m.dof_armature[6:], model.armature, atol=0)
    assert np.allclose(model.armature, robot.armature)


def test_dynamics_agree_at_random_states(both, robot, rng):
    model, m, d = both
    meta = robot.metadata
    frames = [(meta["foot_frames"]["left"], meta["foot_frames"]["left"]),
              (meta["foot_frames"]["right"], meta["foot_frames"]["right"]), (meta["imu_frame"], "imu")]
    worst = {}
    for _ in range(N_STATES):
        q, v = random_state(model, rng)
        model.update(q, v)
        qpos = cv.pinocchio_to_mujoco_configuration(q)
        qvel = cv.pinocchio_to_mujoco_velocity(q, v)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        errs = {"mass": rel_err(model.mass_matrix(), cv.mujoco_to_pinocchio_mass_matrix(qpos, M_mj))}
        nle = cv.mujoco_to_pinocchio_bias(qpos, qvel, M_mj, d.qfrc_bias)
        errs["nonlinear"] = rel_err(model.coriolis() + model.gravity(), nle)
        # gravity alone: MuJoCo's bias at zero velocity
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        g_mj = cv.mujoco_to_pinocchio_force(qpos, d.qfrc_bias)
        errs["gravity"] = rel_err(model.gravity(), g_mj)
        errs["coriolis"] = rel_err(model.coriolis(), nle - g_mj)
        torso = m.body(meta["base_frame"]).id
        errs["com"] = rel_err(model.com_position(), d.subtree_com[torso])
        jc = np.zeros((3, m.nv))
        mujoco.mj_jacSubtreeCom(m, d, jc, torso)
        errs["com_jacobian"] = rel_err(model.com_jacobian(), cv.mujoco_to_pinocchio_jacobian(qpos, jc))
        for frame, site_name in frames:
            site = m.site(site_name).id
            errs[f"{frame}_position"] = rel_err(model.frame_position(frame), d.site_xpos[site])
            errs[f"{frame}_rotation"] = rel_err(model.frame_rotation(frame), d.site_xmat[site].reshape(3, 3))
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, jr, site)
            J = cv.mujoco_to_pinocchio_jacobian(qpos, np.vstack([jp, jr]))
            errs[f"{frame}_jacobian"] = rel_err(model.frame_jacobian(frame), J)
        for k, e in errs.items():
            worst[k] = max(worst.get(k, 0.0), e)
    bad = {k: e for k, e in worst.items() if not e <= TOL}
    assert not bad, f"disagreements beyond {TOL}: {bad}"
    # a check that can fail: the comparison is not vacuous
    assert len(worst) >= 14


def test_crosscheck_detects_a_wrong_model(both, robot, rng):
    """Without armature the mass matrices must disagree: the comparison is sensitive."""
    model, m, d = both
    plain = robot.robot_model(with_armature=False)
    q, v = random_state(plain, rng)
    plain.update(q, v)
    d.qpos[:] = cv.pinocchio_to_mujoco_configuration(q)
    mujoco.mj_forward(m, d)
    M_mj = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M_mj)
    # (1000 x the agreement tolerance: Bolt's armature is 4e-4 of its mass matrix, Hume's far more)
    assert rel_err(plain.mass_matrix(), cv.mujoco_to_pinocchio_mass_matrix(d.qpos, M_mj)) > 1e3 * TOL
