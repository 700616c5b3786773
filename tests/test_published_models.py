"""Every URDF that example-robot-data ships (the ``robots`` extra) loads, or is refused for a
reason that is true of the model, in one line.

Truth is checked independently, with Pinocchio's own Python bindings on the same file (free-flyer
root, as RobotModel builds it) and ElementTree: a model that loads has a positive definite
joint-space mass matrix, equal to RobotModel's, and the same mass; a refusal for a singular mass
matrix is one Pinocchio confirms (the named joint's diagonal pivot is zero); a refusal of a joint
with more than one degree of freedom names a joint Pinocchio builds with nv > 1; a refused
negative principal moment is one NumPy finds in Pinocchio's inertia of that rigid body (the link
with the links fixed to it); a <robot> without a name is
one urdfdom (under Pinocchio) refuses too. Any other refusal fails the test until its reason is
checked here. A warning (impossible inertias) is one line, and strict refuses it.
"""
import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import wbosc
from wbosc.models import example_robot_data_dir

from .conftest import random_state

ROBOTS = example_robot_data_dir()
URDFS = sorted(ROBOTS.rglob("*.urdf")) if ROBOTS else []
NOT_INSTALLED = "example-robot-data is not installed (pip install 'wbosc[robots]'; `make test` installs it)"



def _ids(paths):
    return [str(p.relative_to(ROBOTS)) for p in paths]


def pinocchio_model(path):
    """Pinocchio's model of the file, or None if Pinocchio (urdfdom) cannot build it."""
    try:
        return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    except ValueError:
        return None





def singular_pivot_joint(model):
    """Pinocchio's own sparse LDLᵀ of its mass matrix at the neutral configuration: the last joint
    (in tree order) with a pivot that is not positive, as RobotModel names it; None if all are."""
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    data.M = M
    pin.cholesky.decompose(model, data)
    scale = np.max(np.diag(M))
    for j in range(model.njoints - 1, 0, -1):
        jm = model.joints[j]
        if any(not data.D[c] > 1e-12 * scale for c in range(jm.idx_v, jm.idx_v + jm.nv)):
            return j
    return None


def test_example_robot_data_ships_urdfs():
    if ROBOTS is None:
        pytest.skip(NOT_INSTALLED)
    assert len(URDFS) >= 60, URDFS  # 6.0.0 ships 69
    assert ROBOTS / "bolt_description" / "robots" / "bolt.urdf" in URDFS


@pytest.mark.parametrize("path", URDFS or [None], ids=_ids(URDFS) if URDFS else ["not-installed"])
def test_published_urdf_loads_or_is_refused_truly(path, capfd):
    if path is None:
        pytest.skip(NOT_INSTALLED)
    ref = pinocchio_model(path)
    capfd.readouterr()
    try:
        model = wbosc.RobotModel(str(path))
    except ValueError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith(f"URDF file '{path}'"), msg
        assert capfd.readouterr().err == ""
        if "the <robot> element has no name" in msg:
            assert ET.parse(path).getroot().get("name") is None and ref is None
        elif "moves a rigid body whose inertia has a negative principal moment" in msg:
            named = re.search(r"joint '([^']+)' moves a rigid body", msg)
            j = ref.getJointId(named.group(1)) if named else 1
            assert named or "the floating base moves" in msg, msg
            moments = np.linalg.eigvalsh(ref.inertias[j].inertia)  # the body, its fixed links merged
            assert moments[0] < -(1e-6 * abs(moments[2]) + 1e-12), (moments, msg)  # not rounding
        elif "the mass matrix is singular" in msg:
            j = singular_pivot_joint(ref)
            assert j is not None, msg
            named = "the floating base" if j == 1 else f"joint '{ref.names[j]}'"
            assert named in msg, (named, msg)
        elif "degrees of freedom" in msg:
            multi = [ref.names[j] for j in range(2, ref.njoints) if ref.joints[j].nv != 1]
            assert any(f"joint '{n}' has {ref.joints[ref.getJointId(n)].nv} degrees" in msg for n in multi), msg
        else:
            pytest.fail(f"a refusal this test does not know how to confirm: {msg}")
        return
    # loaded: the warning, if any, is the one line on stderr, and strict refuses exactly that
    assert ref is not None
    err = capfd.readouterr().err.splitlines()
    # printed once per process and text: a model loaded before in this process (Bolt, by its robot
    # description in other tests) says it no more (test_warning_once_per_process)
    assert set(err) <= {f"wbosc: warning: {w}" for w in model.load_warnings} and len(err) <= 1
    assert len(model.load_warnings) <= 1
    if model.load_warnings:
        with pytest.raises(ValueError, match="physically impossible inertia"):
            wbosc.RobotModel(str(path), strict=True)
    assert singular_pivot_joint(ref) is None
    assert model.nq == ref.nq and model.nv == ref.nv
    assert model.total_mass == pytest.approx(sum(i.mass for i in ref.inertias), rel=1e-12, abs=1e-12)
    q, _ = random_state(model, np.random.default_rng(7))
    model.update(q, np.zeros(model.nv))
    data = ref.createData()
    M = pin.crba(ref, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.allclose(model.mass_matrix(), M, rtol=1e-10, atol=1e-12 * np.abs(M).max())
    np.linalg.cholesky(model.mass_matrix())  # positive definite
    angles = model.joint_positions()
    assert np.allclose(model.with_joint_positions(model.q, angles), model.q, atol=1e-12)


def test_cli_info_on_bolt():
    """The robot of issue 28: `wbosc info` loads it (a warning about its feet's inertia: mass 0
    with a non-zero tensor), and --strict refuses it, each in one line."""
    if ROBOTS is None:
        pytest.skip(NOT_INSTALLED)
    import subprocess
    import sys

    bolt = ROBOTS / "bolt_description" / "robots" / "bolt.urdf"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "info", str(bolt)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "nq=13 nv=12 (6 floating base + 6 actuated)" in r.stdout and "FL_FOOT" in r.stdout
    (line,) = r.stderr.splitlines()
    assert line.startswith("wbosc: warning: ") and "link 'FL_FOOT'" in line
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "info", "--strict", str(bolt)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stdout == ""
    (line,) = r.stderr.splitlines()
    assert line.startswith("wbosc: error: ") and line.endswith("(refused: strict)")


def test_warning_once_per_process(tmp_path):
    """A model with a warning, loaded three times in one process, says it once (a campaign run
    builds the same model several times)."""
    import subprocess
    import sys

    src = (wbosc.models.MODELS_DIR / "hume" / "hume.urdf").read_text()
    # a massless link with an inertia: loads with a warning
    i = src.index("<mass value=", src.index('<link name="abduct_l"'))
    j = src.index("/>", i)
    (tmp_path / "m.urdf").write_text(src[:i] + '<mass value="0.0"' + src[j:])
    code = ("import wbosc, sys; p = sys.argv[1]; ms = [wbosc.RobotModel(p) for _ in range(3)]; "
            "print(len(ms[0].load_warnings), len(ms[2].load_warnings))")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "m.urdf")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1", "1"]  # every load knows its warning ...
    assert len([l for l in r.stderr.splitlines() if l.startswith("wbosc: warning:")]) == 1  # ... said once
