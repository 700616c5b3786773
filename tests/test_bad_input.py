"""Bad input gets a clear error naming the problem; the CLI exits with code 2 and one line."""
import subprocess
import sys

import numpy as np
import pytest

import wbosc


def test_missing_file():
    with pytest.raises(ValueError, match="cannot be opened"):
        wbosc.RobotModel("/no/such/robot.urdf")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ValueError, match="malformed"):
        wbosc.RobotModel(str(bad))
    notxml = tmp_path / "notrobot.urdf"
    notxml.write_text("hello")
    with pytest.raises(ValueError, match="no <robot> element"):
        wbosc.RobotModel(str(notxml))


def test_unknown_frame(hume_info):
    with pytest.raises(ValueError, match="unknown frame 'left_toe'.*lfoot"):
        wbosc.RobotModel(str(hume_info.urdf), ["left_toe"])
    model = hume_info.robot_model()
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    with pytest.raises(ValueError, match="'thigh_l' is not tracked"):
        model.frame_position("thigh_l")


def test_wrong_armature_size(hume_info):
    with pytest.raises(ValueError, match="armature has 3 entries"):
        wbosc.RobotModel(str(hume_info.urdf), [], np.ones(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_state(hume_info, bad):
    model = hume_info.robot_model()
    q, v = model.neutral_configuration(), np.zeros(model.nv)
    model.update(q, v)
    A = model.mass_matrix()
    q2 = q.copy()
    q2[9] = bad
    with pytest.raises(ValueError, match=r"NaN or infinity at q\[9\]"):
        model.update(q2, v)
    v2 = v.copy()
    v2[4] = bad
    with pytest.raises(ValueError, match=r"at v\[4\]"):
        model.update(q, v2)
    assert model.try_update(q, v2) == wbosc.Status.NON_FINITE_INPUT
    assert np.array_equal(model.mass_matrix(), A)  # previous results kept


def test_wrong_sizes_and_zero_quaternion(hume_info):
    model = hume_info.robot_model()
    with pytest.raises(ValueError, match="q has 5 entries, expected 13"):
        model.update(np.zeros(5), np.zeros(12))
    q = model.neutral_configuration()
    q[3:7] = 0
    with pytest.raises(ValueError, match="zero norm"):
        model.update(q, np.zeros(12))


def test_results_before_update(hume_info):
    model = hume_info.robot_model()
    with pytest.raises(RuntimeError, match="no successful update"):
        model.mass_matrix()


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("content", ["<robot name='x'><link name='a'></robot>", "not xml at all"])
def test_cli_info_bad_urdf_exits_2(tmp_path, content):
    bad = tmp_path / "bad.urdf"
    bad.write_text(content)
    r = run_cli("info", str(bad))
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "malformed" in lines[0] and "Traceback" not in r.stderr


def test_cli_info_missing_file_exits_2():
    r = run_cli("info", "/no/such.urdf")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_cli_run_bad_duration_leaves_no_folder(tmp_path):
    out = tmp_path / "run"
    r = run_cli("run", "drop", "--duration", "-1", "--out", str(out))
    assert r.returncode == 2 and "--duration" in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_deflection_damping_out_of_range_exits_2(tmp_path):
    out = tmp_path / "run"
    r = run_cli("run", "balance", "--duration", "0.1", "--no-video", "--out", str(out),
                "--set", "torque_control.swing_deflection_damping=1.5")
    assert r.returncode == 2 and "swing_deflection_damping must be a number in [0, 1]" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_unknown_experiment_exits_2(tmp_path):
    r = run_cli("run", "moonwalk", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "unknown experiment 'moonwalk'" in r.stderr


# ---- regressions of what tests/test_fuzz_robot.py found (one deterministic case each)

def test_huge_quaternion_is_normalised_not_zeroed(hume_info):
    """The norm of (1e308, 0, 0, 1) overflows: dividing by it gave a zero quaternion (identity
    orientation) with status OK."""
    model = hume_info.robot_model()
    q = model.neutral_configuration()
    q[3:7] = [1e308, 0.0, 0.0, 1.0]
    model.update(q, np.zeros(model.nv))
    assert np.allclose(model.q[3:7], [1.0, 0.0, 0.0, 1e-308])
    assert np.allclose(model.base_rotation(), np.diag([1.0, -1.0, -1.0]))


@pytest.mark.parametrize("index,value", [(0, 1e308), ("v", 1e200)])
def test_overflowing_state_is_an_error_not_ok_with_nan(hume_info, index, value):
    """A finite but huge state (base x = 1e308; velocities whose squares overflow) returned OK
    with NaN/inf results."""
    model = hume_info.robot_model()
    q, v = model.neutral_configuration(), np.zeros(model.nv)
    model.update(q, v)
    if index == "v":
        v = np.full(model.nv, value)
    else:
        q = q.copy()
        q[index] = value
    assert model.try_update(q, v) == wbosc.Status.NON_FINITE_INPUT
    assert model.last_error_index == -1
    with pytest.raises(RuntimeError, match="no successful update"):
        model.mass_matrix()
    with pytest.raises(ValueError, match="results overflow"):
        model.update(q, v)
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    assert np.isfinite(model.mass_matrix()).all()


def _dual(hume_info, mode="user"):
    from wbosc import _core

    model = hume_info.robot_model()
    q = model.neutral_configuration()
    q[2] = 0.85
    q[7:] = hume_info.metadata["crouched_pose"]
    model.update(q, np.zeros(model.nv))
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [2, 1, 0])]
    opt = _core.WboscOptions()
    opt.torque_limit = np.array([50.0, 150.0, 150.0, 50.0, 150.0, 150.0])
    ctl = _core.WboscController(model, [_core.ContactSpec("lfoot"), _core.ContactSpec("rfoot")], tasks, opt)
    ctl.internal_force_mode = mode
    for name in ctl.task_names:
        t = ctl.task(name)
        t.desired_position, t.kp, t.kd = t.position, np.full(t.dim, 100.0), np.full(t.dim, 20.0)
    assert ctl.compute(model) == wbosc.Status.OK
    return model, ctl


def test_negative_integral_limit_is_refused_and_leaves_no_trace(hume_info):
    """integral_limit = −inf clamped the integral to ±inf; 0·inf = NaN made every later tick
    fail (the integral stayed poisoned after the limit was fixed)."""
    model, ctl = _dual(hume_info)
    t = ctl.task("com")
    t.integral_limit = np.array([-np.inf])
    assert ctl.compute(model) == wbosc.Status.INFEASIBLE
    t.integral_limit = np.array([np.nan])
    assert ctl.compute(model) == wbosc.Status.NON_FINITE_INPUT
    t.integral_limit = np.array([np.inf])
    assert ctl.compute(model) == wbosc.Status.OK
    assert np.isfinite(t.integral).all()


def test_failed_tick_restores_the_integrals(hume_info):
    model, ctl = _dual(hume_info)
    t = ctl.task("com")
    t.ki = np.array([10.0])
    t.desired_position = t.position + 0.01
    assert ctl.compute(model) == wbosc.Status.OK
    before = t.integral
    t.desired_acceleration = np.array([1e308])  # the torque overflows: the tick fails
    assert ctl.compute(model) == wbosc.Status.INFEASIBLE
    assert np.array_equal(t.integral, before)


def test_statics_mode_recovers_after_an_overflowing_tick(hume_info):
    """Statics mode: an overflowing tick left NaN in the internal force reference it writes, and
    every later tick failed with NON_FINITE_INPUT."""
    model, ctl = _dual(hume_info, "statics")
    ctl.task("com").desired_acceleration = np.array([1e308])
    assert ctl.compute(model) == wbosc.Status.INFEASIBLE
    assert np.isfinite(ctl.internal_force_reference).all()
    ctl.task("com").desired_acceleration = np.array([0.0])
    assert ctl.compute(model) == wbosc.Status.OK


@pytest.mark.parametrize("R", [np.zeros((3, 3)), -np.eye(3), 2 * np.eye(3), np.ones((3, 3))])
def test_desired_rotation_that_is_not_a_rotation_is_refused(hume_info, R):
    """A zero, scaled or reflected desired_rotation gave some finite torque with status OK."""
    model, ctl = _dual(hume_info)
    ctl.task("body").desired_rotation = R
    assert ctl.compute(model) == wbosc.Status.INFEASIBLE
    ctl.task("body").desired_rotation = np.eye(3)
    assert ctl.compute(model) == wbosc.Status.OK


def test_estimator_drops_a_gyro_sample_whose_norm_overflows(hume_info):
    """ω = (1e300, 1e300, 1e300) is finite, but its norm is not: the orientation became NaN for good."""
    from wbosc import _core

    model = hume_info.robot_model()
    est = _core.StateEstimator(model, [np.array(p) for p in np.eye(3)] + [np.zeros(3)])
    est.add_gyro(0.0, np.zeros(3))
    est.add_gyro(1e-3, np.full(3, 1e300))
    est.add_gyro(2e-3, np.array([0.0, 0.0, 1.0]))
    R = est.rotation
    assert np.isfinite(R).all() and np.allclose(R @ R.T, np.eye(3))
    # the dropped sample does not count: the next one covers the 2 ms since the last good one
    assert np.allclose(R[:2, :2], [[np.cos(2e-3), -np.sin(2e-3)], [np.sin(2e-3), np.cos(2e-3)]], atol=1e-15)


@pytest.mark.parametrize("param,message", [
    ("abort_landing=0", "abort_landing in (0, 1] s"),
    ("start_shift=0.3", "start_shift must be a finite lateral shift"),
    ("start_shift=-0.14", "start_shift must be a finite lateral shift"),
    ("start_shift=nan", "start_shift"),
    ("swing_min_landing_duration=0", "min_landing_duration must be in (0, 1) s"),
    ("swing_lateral_reach=-0.1", "lateral_reach a finite non-negative number"),
    ("min_pendulum_height=0", "min_pendulum_height must be a positive number of metres"),
])
def test_cli_impossible_stepping_parameter_exits_2(tmp_path, param, message):
    out = tmp_path / "run"
    r = run_cli("run", "balance", "--duration", "0.1", "--no-video", "--out", str(out), "--param", param)
    assert r.returncode == 2 and message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()
