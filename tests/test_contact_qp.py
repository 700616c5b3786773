"""Method 2 of Sec. III (eq. 11): the contact-force QP's reference fed to WBOSC, its fallback to
method 1, and the experiment option that selects it (the C++ side: cpp/tests/test_contact_force_qp.cpp)."""
import subprocess
import sys

import numpy as np
import pytest

from wbosc import _core

from .test_wbosc import PAPER_DUAL_TASKS, standing_state


@pytest.fixture(scope="module")
def model(hume_info):
    return hume_info.robot_model()


def panels(model, hume_info, rng, friction=0.5):
    """Both feet on 45° panels leaning toward each other (the statics test's case)."""
    q, v = standing_state(model, hume_info, rng, noise=0.0)
    q[3:7] = [0, 0, 0, 1]
    v[:] = 0
    model.update(q, v)
    s = np.sqrt(0.5)
    normals = (np.array([0, -s, s]), np.array([0, s, s]))
    return [_core.ContactSpec("lfoot", normals[0], friction), _core.ContactSpec("rfoot", normals[1], friction)], normals


def test_qp_reference_is_projected_and_realised_inside_the_pyramids(model, hume_info, rng):
    contacts, normals = panels(model, hume_info, rng)
    ctl = _core.WboscController(model, contacts, PAPER_DUAL_TASKS(), _core.WboscOptions())
    ctl.internal_force_mode = "qp"
    assert ctl.compute(model) == _core.Status.OK
    assert ctl.contact_qp_status == "optimal" and not ctl.internal_force_fallback
    assert ctl.contact_qp_iterations >= 0
    W = ctl.inspect(model)["W_int"]
    Fr = ctl.contact_qp_reaction_forces
    # eq. 11: F_int,ref = W_int F_r,ref, and WBOSC realises it (no feedback, no saturation)
    assert ctl.internal_force_reference[0] == pytest.approx((W @ Fr)[0], abs=1e-9)
    assert ctl.predicted_internal_forces[0] == pytest.approx(ctl.internal_force_reference[0], abs=1e-6)
    # the predicted reaction forces are the QP's, inside the 4-facet pyramids (inscribed: μ cos 45°)
    np.testing.assert_allclose(ctl.predicted_reaction_forces, Fr, atol=1e-6)
    assert ctl.contact_violations == 0
    opt = _core.WboscOptions().contact_qp
    for c, n in enumerate(normals):
        f = -Fr[3 * c:3 * c + 3]
        fn = f @ n
        t1 = np.cross(n, [0, 0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0, 0])
        t1 = t1 - (t1 @ n) * n
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        ft = f - fn * n
        assert opt.min_normal_force - 1e-9 <= fn <= opt.max_normal_force + 1e-9
        # any orthonormal tangent basis: the inscribed square's support is at most μ fn
        assert np.linalg.norm(ft) <= 0.5 * fn + 1e-9
        assert max(abs(ft @ t1), abs(ft @ t2)) <= 0.5 * fn + 1e-9
    # and the same problem's method 1 keeps the contacts inside their cones too, with a different cost
    st = _core.WboscController(model, contacts, PAPER_DUAL_TASKS(), _core.WboscOptions())
    st.internal_force_mode = "statics"
    assert st.compute(model) == _core.Status.OK and st.contact_violations == 0


def test_infeasible_qp_falls_back_to_method_1(model, hume_info, rng):
    contacts, _ = panels(model, hume_info, rng)
    o = _core.WboscOptions()
    o.contact_qp.min_normal_force = 5000.0  # above the robot's weight
    o.contact_qp.max_normal_force = 6000.0
    ctl = _core.WboscController(model, contacts, PAPER_DUAL_TASKS(), o)
    ctl.internal_force_mode = "qp"
    st = _core.WboscController(model, contacts, PAPER_DUAL_TASKS(), _core.WboscOptions())
    st.internal_force_mode = "statics"
    assert ctl.compute(model) == _core.Status.OK and st.compute(model) == _core.Status.OK
    assert ctl.contact_qp_status == "infeasible" and ctl.internal_force_fallback
    assert ctl.internal_force_reference[0] == st.internal_force_reference[0]
    np.testing.assert_array_equal(ctl.torque, st.torque)
    assert np.isfinite(ctl.torque).all()


def test_unknown_mode_names_the_choices(model):
    ctl = _core.WboscController(model, [_core.ContactSpec("lfoot"), _core.ContactSpec("rfoot")], PAPER_DUAL_TASKS())
    with pytest.raises(ValueError, match="off, user, statics, qp"):
        ctl.internal_force_mode = "quadratic"


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *args], capture_output=True, text=True)


def test_stand_runs_with_method_2_and_refuses_an_unknown_method(tmp_path):
    r = run_cli("run", "stand", "--duration", "0.3", "--param", "internal_force_method=simplex", "--out",
                str(tmp_path / "bad"), "--no-video", "--quiet")
    assert r.returncode == 2 and "internal_force_method" in r.stderr and "qp" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad").exists()
    out = tmp_path / "qp"
    r = run_cli("run", "stand", "--duration", "0.8", "--param", "internal_force_method=qp", "--out", str(out),
                "--no-video", "--quiet")
    assert r.returncode == 0, r.stderr
    log = np.load(out / "log.npz")
    rel = log["robot_released"] > 0.5
    ref = log["robot_internal_force_ref"][rel]
    assert rel.any() and np.isfinite(ref).all()
    assert np.abs(ref - 30.0).max() > 1.0  # the QP's reference, not the fixed 30 N of the default method


@pytest.mark.parametrize("method", ["statics", "qp"])
def test_walking_with_each_internal_force_method(method):
    """The walker's dual support takes its internal-force reference from either method (the
    default, "reference", is 0 N): it keeps stepping upright in the realistic world."""
    from wbosc import experiments

    _, out = experiments.execute(experiments.RunConfig("balance", duration=3.0, seed=4,
                                                       params={"internal_force_method": method}))
    m = out.metrics
    assert not m["fell"] and not m["safe_state"] and m["steps"] >= 6 and m["max_orientation_error_rad"] < 0.05
    # the method is in force: the same run with the default 0 N reference commands other torques
    _, ref = experiments.execute(experiments.RunConfig("balance", duration=3.0, seed=4))
    assert np.abs(out.log["torque_command"] - ref.log["torque_command"]).max() > 0.1


def test_walking_refuses_an_unknown_internal_force_method():
    from wbosc import experiments
    from wbosc.errors import InputError

    with pytest.raises(InputError, match="unknown internal_force_method 'magic'"):
        experiments.execute(experiments.RunConfig("balance", duration=1.0, params={"internal_force_method": "magic"}))
