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


def test_cli_unknown_experiment_exits_2(tmp_path):
    r = run_cli("run", "moonwalk", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "unknown experiment 'moonwalk'" in r.stderr
