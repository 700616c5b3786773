"""The committed model files are exactly what models/hume/generate.py writes (one source of truth)."""
import pathlib
import subprocess
import sys

import wbosc

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_generated_files_up_to_date(tmp_path):
    subprocess.run([sys.executable, str(REPO / "models/hume/generate.py"), str(tmp_path)], check=True)
    for name in ("hume.urdf", "hume.xml", "hume.json"):
        committed = (REPO / "models/hume" / name).read_text()
        assert (tmp_path / name).read_text() == committed, f"{name} is stale: rerun models/hume/generate.py"
        installed = (wbosc.models.MODELS_DIR / "hume" / name).read_text()
        assert installed == committed, f"installed {name} differs from the repository's"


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
