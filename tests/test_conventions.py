"""The one module of MuJoCo <-> Pinocchio conversions, checked against both libraries."""
import mujoco
import numpy as np
import pinocchio as pin

from wbosc import conventions as cv


def test_configuration_round_trip(rng):
    for _ in range(50):
        q = rng.normal(size=13)
        q[3:7] /= np.linalg.norm(q[3:7])
        qpos = cv.pinocchio_to_mujoco_configuration(q)
        assert np.allclose(qpos[3:7], [q[6], q[3], q[4], q[5]])  # w first in MuJoCo
        assert np.array_equal(cv.mujoco_to_pinocchio_configuration(qpos), q)


def test_quaternion_gives_same_rotation_in_both_libraries(rng):
    for _ in range(20):
        q = np.zeros(7)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        qpos = cv.pinocchio_to_mujoco_configuration(q)
        R_pin = pin.Quaternion(q[3:7]).toRotationMatrix()  # pinocchio's (x, y, z, w) constructor
        R_mj = np.zeros(9)
        mujoco.mju_quat2Mat(R_mj, qpos[3:7])
        assert np.allclose(R_pin, R_mj.reshape(3, 3), atol=1e-14)


def test_velocity_round_trip_and_map(rng):
    for _ in range(50):
        q = rng.normal(size=13)
        q[3:7] /= np.linalg.norm(q[3:7])
        v = rng.normal(size=12)
        qpos = cv.pinocchio_to_mujoco_configuration(q)
        qvel = cv.pinocchio_to_mujoco_velocity(q, v)
        assert np.allclose(cv.mujoco_to_pinocchio_velocity(qpos, qvel), v, atol=1e-14)
        assert np.allclose(cv.velocity_map(qpos, 12) @ v, qvel, atol=1e-14)
        # angular velocity is body-frame in both: untouched
        assert np.array_equal(qvel[3:6], v[3:6])


def test_velocity_integrates_to_the_same_motion(rng):
    """Integrating each library's velocity over a short step lands on the same configuration."""
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    for _ in range(10):
        q = pin.randomConfiguration(model, -np.ones(7), np.ones(7))
        v = rng.normal(size=6)
        dt = 1e-7
        q_next = pin.integrate(model, q, v * dt)
        qpos = cv.pinocchio_to_mujoco_configuration(q)
        qvel = cv.pinocchio_to_mujoco_velocity(q, v)
        qpos_next = qpos.copy()
        mujoco.mj_integratePos  # noqa: B018 (needs a model; integrate the free joint by hand below)
        qpos_next[:3] += qvel[:3] * dt
        quat = qpos[3:7].copy()
        mujoco.mju_quatIntegrate(quat, qvel[3:6], dt)
        qpos_next[3:7] = quat
        assert np.allclose(cv.pinocchio_to_mujoco_configuration(q_next), qpos_next, atol=1e-12)
