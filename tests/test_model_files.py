"""The committed model files are exactly what models/hume/generate.py writes (one source of truth)."""
import pathlib
import subprocess
import sys

import wbosc

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_generated_files_up_to_date(tmp_path):
    subprocess.run([sys.executable, str(REPO / "models/hume/generate.py"), str(tmp_path)], check=True)
    for name in ("hume.urdf", "hume.xml"):
        committed = (REPO / "models/hume" / name).read_text()
        assert (tmp_path / name).read_text() == committed, f"{name} is stale: rerun models/hume/generate.py"
        installed = (wbosc.models.MODELS_DIR / "hume" / name).read_text()
        assert installed == committed, f"installed {name} differs from the repository's"


def test_hume_description_agrees_with_the_generator():
    """What the URDF cannot carry is written once in Hume's robot description; the generator's
    own tables (from shared/hume-facts.md) give the same values."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("hume_generate", REPO / "models/hume/generate.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    meta = gen.make_metadata()
    info = wbosc.robots.load("hume")
    for key in ("actuated_joints", "armature", "effort_limit", "crouched_pose", "foot_frames", "base_frame", "imu_frame",
                "torso_leds", "foot_sphere_radius"):
        assert info.metadata[key] == meta[key], key
    # the SEA springs: the world's [sea] table of the description
    assert info.table("world")["sea"]["spring_stiffness"] == meta["spring_stiffness"]


def test_legged_test_robots_up_to_date(tmp_path):
    """models/legged/generate.py's robots (the scaling benchmark): committed, installed, and loading
    with the DoF their legs give (6 + legs x joints per leg)."""
    subprocess.run([sys.executable, str(REPO / "models/legged/generate.py"), str(tmp_path)], check=True)
    assert sorted(p.stem for p in tmp_path.glob("*.urdf")) == sorted(wbosc.models.LEGGED)
    for name, (legs, joints) in wbosc.models.LEGGED.items():
        committed = (REPO / "models/legged" / f"{name}.urdf").read_text()
        assert (tmp_path / f"{name}.urdf").read_text() == committed, f"{name}.urdf is stale: rerun models/legged/generate.py"
        info = wbosc.models.legged(name)
        assert info.urdf.read_text() == committed, f"installed {name}.urdf differs from the repository's"
        model = info.robot_model()
        assert model.nv == 6 + legs * joints and model.tracked_frames == [f"foot_{i}" for i in range(legs)]


def test_hume_facts(hume_info):
    model = hume_info.robot_model()
    assert model.actuated_joint_names == hume_info.metadata["actuated_joints"]
    assert abs(model.total_mass - 23.3522) < 1e-9
    import numpy as np

    q = model.neutral_configuration()
    model.update(q, np.zeros(model.nv))
    # straight leg: the foot point is 0.933 m below the abduction axis, hips 0.2794 m apart
    z = -(0.03535 + 0.4575 + 0.440)
    assert np.allclose(model.frame_position("lfoot"), [0.0181, 0.1397, z], atol=1e-12)
    assert np.allclose(model.frame_position("rfoot"), [0.0181, -0.1397, z], atol=1e-12)
    assert abs(z + 0.933) < 5e-4
