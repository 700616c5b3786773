"""RobotModel's update against Pinocchio's own algorithms, to 1e-12.

The update takes short cuts the floor does not need (docs/benchmarks.md): the CRBA in the world
convention gives the joint Jacobians, the CoM and its Jacobian (the centroidal momentum matrix's
linear rows over the mass) in one pass; the CoM's J̇q̇ is the RNEA backward pass's root force over
the mass; and there is no A⁻¹ in it (solves against the Cholesky factor instead, A⁻¹ on demand).
Each result is compared here with Pinocchio's reference algorithm on the same URDF and armature
(crba, centerOfMass, jacobianCenterOfMass, nonLinearEffects, computeGeneralizedGravity,
getFrameJacobian, getFrameClassicalAcceleration, cholesky computeMinv) at random states of every
model of the benchmarks (Hume, the triped and the quadrupeds of models/legged).
"""
import numpy as np
import pinocchio as pin
import pytest

from wbosc.models import LEGGED, hume, legged

from .conftest import random_state

TOL = 1e-12
N_STATES = 20


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / max(1.0, float(np.max(np.abs(b))))


@pytest.fixture(scope="module", params=["hume", *LEGGED])
def pair(request):
    info = hume() if request.param == "hume" else legged(request.param)
    frames = list(info.foot_frames.values()) if request.param == "hume" else list(info.foot_frames)
    model = info.robot_model(tracked_frames=frames)
    ref = pin.buildModelFromUrdf(str(info.urdf), pin.JointModelFreeFlyer())
    ref.armature[6:] = model.armature
    return model, ref, frames


def test_update_matches_pinocchio(pair, rng):
    model, ref, frames = pair
    data = ref.createData()
    worst = {}
    for _ in range(N_STATES):
        q, v = random_state(model, rng)
        model.update(q, v)
        q = model.q  # normalised as the model uses it
        M = pin.crba(ref, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        pin.centerOfMass(ref, data, q, v, np.zeros(ref.nv))
        com, vcom, acom = data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()
        Jcom = pin.jacobianCenterOfMass(ref, data, q).copy()
        g = pin.computeGeneralizedGravity(ref, data, q).copy()
        b = pin.nonLinearEffects(ref, data, q, v).copy() - g
        pin.cholesky.decompose(ref, data)
        Minv = pin.cholesky.computeMinv(ref, data).copy()
        pin.forwardKinematics(ref, data, q, v, np.zeros(ref.nv))
        pin.computeJointJacobians(ref, data, q)
        pin.updateFramePlacements(ref, data)
        errs = {"mass_matrix": rel(model.mass_matrix(), M), "com": rel(model.com_position(), com),
                "com_velocity": rel(model.com_velocity(), vcom), "com_jdot_qdot": rel(model.com_jdot_qdot(), acom),
                "com_jacobian": rel(model.com_jacobian(), Jcom), "gravity": rel(model.gravity(), g),
                "coriolis": rel(model.coriolis(), b), "mass_matrix_inverse": rel(model.mass_matrix_inverse(), Minv)}
        X = rng.normal(size=(ref.nv, 7))
        errs["solve_mass_matrix"] = rel(model.solve_mass_matrix(X), Minv @ X)
        for f in frames:
            fid = ref.getFrameId(f)
            J = pin.getFrameJacobian(ref, data, fid, pin.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(ref, data, fid, pin.LOCAL_WORLD_ALIGNED)
            errs[f"{f}_jacobian"] = rel(model.frame_jacobian(f), J)
            errs[f"{f}_jdot_qdot"] = rel(model.frame_jdot_qdot(f), np.concatenate([acc.linear, acc.angular]))
            errs[f"{f}_position"] = rel(model.frame_position(f), data.oMf[fid].translation)
        for k, e in errs.items():
            worst[k] = max(worst.get(k, 0.0), e)
    bad = {k: e for k, e in worst.items() if not e <= TOL}
    assert not bad, f"beyond {TOL} of Pinocchio: {bad}"
    assert len(worst) >= 9 + 3 * len(frames)


def test_solve_needs_nv_rows(pair):
    model, _, _ = pair
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    with pytest.raises(ValueError, match="rows"):
        model.solve_mass_matrix(np.zeros((model.nv + 1, 2)))


def test_mass_matrix_inverse_follows_the_update(pair, rng):
    """A⁻¹ is computed on demand: after a new update it is that state's, not the previous one's."""
    model, _, _ = pair
    q, v = random_state(model, rng)
    model.update(q, v)
    first = model.mass_matrix_inverse()
    q2, v2 = random_state(model, rng)
    model.update(q2, v2)
    second = model.mass_matrix_inverse()
    assert np.abs(second - first).max() > 1e-6
    assert np.allclose(model.mass_matrix() @ second, np.eye(model.nv), atol=1e-9)


SIMD_PROBE = """
import sys
import numpy as np
from wbosc.models import LEGGED, hume, legged
out = []
for name in ["hume", *LEGGED]:
    info = hume() if name == "hume" else legged(name)
    model = info.robot_model()
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = model.neutral_configuration()
        q[:3] = rng.normal(0, 0.2, 3)
        q[3:7] = rng.normal(size=4); q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] = rng.uniform(-1, 1, model.nv - 6)
        model.update(q, rng.normal(0, 1, model.nv))
        for cols in (1, 5, 13, 2 * model.nv):  # widths 4, 8, 16 and beyond
            out.append(model.solve_mass_matrix(rng.normal(size=(model.nv, cols))))
sys.stdout.buffer.write(np.concatenate([o.ravel() for o in out]).tobytes())
"""


def test_solve_same_bits_with_and_without_avx2():
    """solveMassMatrix's substitution is built twice (baseline x86-64 and AVX2, chosen by the CPU):
    element-wise operations without fused multiply-add, so both builds give the same bits.
    WBOSC_SIMD=baseline forces the baseline build (on a CPU without AVX2 both runs take it)."""
    import os
    import subprocess
    import sys

    runs = {}
    for simd in ("default", "baseline"):
        env = dict(os.environ)
        env.pop("WBOSC_SIMD", None)
        if simd == "baseline":
            env["WBOSC_SIMD"] = "baseline"
        runs[simd] = subprocess.run([sys.executable, "-c", SIMD_PROBE], env=env, capture_output=True, check=True).stdout
    assert len(runs["default"]) > 1000 * 8
    a = np.frombuffer(runs["default"], dtype=np.float64)
    b = np.frombuffer(runs["baseline"], dtype=np.float64)
    assert np.all(np.isfinite(a))
    assert a.tobytes() == b.tobytes(), f"max difference {np.max(np.abs(a - b)):.3g}"
