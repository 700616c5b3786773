"""Jacobians and J̇q̇ of RobotModel against finite differences along the exact flow q(t) = q ⊕ v t."""
import numpy as np
import pinocchio as pin
import pytest

from .conftest import random_state

FRAMES = ("lfoot", "rfoot", "torso", "imu")


@pytest.fixture(scope="module")
def setup(hume_info):
    model = hume_info.robot_model()
    pm = pin.buildModelFromUrdf(str(hume_info.urdf), pin.JointModelFreeFlyer())
    return model, pm


def positions(model, q):
    model.update(q, np.zeros(model.nv))
    out = {f: model.frame_position(f) for f in FRAMES}
    out["com"] = model.com_position()
    out.update({f + "_R": model.frame_rotation(f) for f in FRAMES})
    return out


def test_jacobians_match_finite_differences(setup, rng):
    model, pm = setup
    h = 1e-6
    for _ in range(10):
        q, v = random_state(model, rng)
        model.update(q, v)
        J = {f: model.frame_jacobian(f) for f in FRAMES}
        Jc = model.com_jacobian()
        for i in range(model.nv):
            dv = np.zeros(model.nv)
            dv[i] = h
            p_plus = positions(model, pin.integrate(pm, q, dv))
            p_minus = positions(model, pin.integrate(pm, q, -dv))
            for f in FRAMES:
                lin = (p_plus[f] - p_minus[f]) / (2 * h)
                assert np.allclose(J[f][:3, i], lin, atol=1e-7), (f, i)
                # angular: R(+h) R(-h)ᵀ ≈ exp([ω]× 2h) with ω in world coordinates
                dR = p_plus[f + "_R"] @ p_minus[f + "_R"].T
                w = pin.log3(dR) / (2 * h)
                assert np.allclose(J[f][3:, i], w, atol=1e-6), (f, i)
            assert np.allclose(Jc[:, i], (p_plus["com"] - p_minus["com"]) / (2 * h), atol=1e-7)


def test_jdot_qdot_matches_second_difference_of_the_flow(setup, rng):
    """With q̈ = 0 (constant v along the exponential flow), ẍ = J̇q̇ for points and the CoM."""
    model, pm = setup
    h = 1e-4
    for _ in range(20):
        q, v = random_state(model, rng)
        model.update(q, v)
        jd = {f: model.frame_jdot_qdot(f)[:3] for f in FRAMES}
        jd_com = model.com_jdot_qdot()
        p0 = positions(model, q)
        pp = positions(model, pin.integrate(pm, q, v * h))
        pm_ = positions(model, pin.integrate(pm, q, -v * h))
        scale = 1.0 + np.linalg.norm(v) ** 2
        for f in FRAMES:
            acc = (pp[f] - 2 * p0[f] + pm_[f]) / h**2
            assert np.linalg.norm(jd[f] - acc) <= 1e-5 * scale, f
        acc = (pp["com"] - 2 * p0["com"] + pm_["com"]) / h**2
        assert np.linalg.norm(jd_com - acc) <= 1e-5 * scale


def test_angular_jdot_qdot_matches_derivative_of_jacobian_times_v(setup, rng):
    model, pm = setup
    h = 1e-6
    for _ in range(10):
        q, v = random_state(model, rng)
        model.update(q, v)
        ref = {f: model.frame_jdot_qdot(f)[3:] for f in FRAMES}
        model.update(pin.integrate(pm, q, v * h), v)
        wp = {f: model.frame_jacobian(f)[3:] @ v for f in FRAMES}
        model.update(pin.integrate(pm, q, -v * h), v)
        wm = {f: model.frame_jacobian(f)[3:] @ v for f in FRAMES}
        for f in FRAMES:
            assert np.allclose(ref[f], (wp[f] - wm[f]) / (2 * h), atol=1e-5), f


def test_mass_matrix_inverse_and_symmetry(setup, rng):
    model, _ = setup
    for _ in range(20):
        q, v = random_state(model, rng)
        model.update(q, v)
        A, Ainv = model.mass_matrix(), model.mass_matrix_inverse()
        assert np.allclose(A, A.T, atol=1e-13)
        assert np.allclose(A @ Ainv, np.eye(model.nv), atol=1e-9)
        assert np.allclose(Ainv, Ainv.T, atol=1e-9)
