"""Robot descriptions (python/wbosc/robots/, docs/robots.md): the shipped ones load, a bad one is
refused by name (exit 2, one line), and `--robot` reaches every command that takes it."""
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from wbosc import robots
from wbosc.errors import InputError
from wbosc.models import example_robot_data_dir

HAVE_ERD = example_robot_data_dir() is not None
needs_erd = pytest.mark.skipif(not HAVE_ERD, reason="Bolt's URDF comes from example-robot-data (wbosc[robots])")


def wbosc_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_shipped_descriptions():
    assert {"hume", "bolt"} <= set(robots.shipped())
    hume = robots.load("hume")
    assert hume.metadata["foot_frames"] == {"left": "lfoot", "right": "rfoot"}
    assert hume.mjcf is not None and hume.description["actuators"]["type"] == "sea"
    assert "sea" in hume.table("world") and "torque_control" in hume.table("world")
    # the led pattern from the URDF's LED frames, in the base frame
    leds = hume.led_pattern()
    assert len(leds) == 7 and all(np.isfinite(p).all() for p in leds)


@needs_erd
def test_bolt_description():
    bolt = robots.load("bolt")
    model = bolt.robot_model()
    assert model.actuated_joint_names == bolt.metadata["actuated_joints"]
    assert abs(model.total_mass - 1.25387789) < 1e-6
    assert bolt.mjcf is None  # its world is built from the URDF
    assert bolt.description["actuators"]["type"] == "direct"
    assert np.allclose(model.armature, 4.5e-6 * 81)
    assert len(bolt.led_pattern()) == 6


def _description(tmp_path, text: str) -> pathlib.Path:
    """Hume's description with `text` replacing/adding lines (a TOML snippet appended or a
    substitution 'old=>new')."""
    base = (robots.ROBOTS_DIR / "hume.toml").read_text()
    for sub in text.split("\n||\n"):
        if "=>" in sub:
            old, new = sub.split("=>", 1)
            assert old in base, old
            base = base.replace(old, new, 1)
        else:
            base += "\n" + sub + "\n"
    p = tmp_path / "robot.toml"
    p.write_text(base)
    return p


BAD = {
    "unknown foot frame": ('left = "lfoot"=>left = "lfoot_x"', "[feet] left: the URDF has no frame 'lfoot_x'"),
    "unknown led frame": ('"led_torso_6"]=>"led_torso_9"]', "the URDF has no frame 'led_torso_9'"),
    "joint missing": ('"r_knee"]\nbase_frame=>"r_kneeX"]\nbase_frame', "the URDF has no actuated joint 'r_kneeX'"),
    "joints out of order": ('joints = ["l_abduction", "l_hip", "l_knee", "r_abduction", "r_hip", "r_knee"]=>'
                            'joints = ["l_hip", "l_abduction", "l_knee", "r_abduction", "r_hip", "r_knee"]',
                            "joints must be in the model's order"),
    "armature too short": ("armature = [0.1357, 0.0873, 0.0873, 0.1357, 0.0873, 0.0873]=>armature = [0.1357]",
                           "armature needs one value per joint (6), got 1"),
    "infinite limit": ("effort_limit = [50.0,=>effort_limit = [inf,", "effort_limit must hold finite positive numbers"),
    "unknown table": ("[nonsense]\nx = 1", "unknown key 'nonsense'"),
    "unknown model key": ("urdf = \"wbosc:=>urdff = \"wbosc:", "unknown key 'urdff'"),
    "actuator type": ('type = "sea"=>type = "hydraulic"', "[actuators] type must be one of sea, direct"),
    "radius": ("radius = 0.01=>radius = -0.01", "[feet] radius must be a contact sphere radius"),
    "urdf missing": ('urdf = "wbosc:models/hume/hume.urdf"=>urdf = "nowhere.urdf"', "does not exist"),
    "unknown package": ('urdf = "wbosc:models/hume/hume.urdf"=>urdf = "nopkg:robots/x.urdf"', "unknown package 'nopkg'"),
    "unknown controller key": ("[timing]\n=>[timing]\nlifting_typo = 0.1\n", "[timing]: unknown key 'lifting_typo'"),
    "unknown qp key": ("[qp]\nmin_normal_forc = 2.0", "[qp]: unknown key 'min_normal_forc'"),
    "one foot twice": ('right = "rfoot"=>right = "lfoot"', "[feet] left and right must be two frames"),
    "actuators not a table": ('name = "hume"=>name = "hume"\nactuators = 3\n||\n[actuators]\ntype = "sea"=>',
                              "[actuators] must be a table"),
    "timing missing a phase": ("lifting = 0.145\n=>", "[timing] lifting must be a duration"),
    "kappa not a pair": ("kappa = [0.2, 0.2]=>kappa = [0.2]", "[planner] kappa must be two numbers"),
    "imu frame unknown": ('imu_frame = "imu"=>imu_frame = "nonexist"', "[model] imu_frame: the URDF has no frame 'nonexist'"),
    "base not the root": ('base_frame = "torso"=>base_frame = "imu"', "must be the URDF's root link (torso)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_description_refused_by_name(tmp_path, case):
    edit, message = BAD[case]
    path = _description(tmp_path, edit)
    with pytest.raises(InputError) as e:
        robots.load(str(path))
        # the stepping tables are checked where the walker is configured
        from wbosc.experiments import balance

        balance.configured_options(robots.load(str(path)).description)
    assert message in str(e.value)


def test_bad_description_cli_exit_2(tmp_path):
    path = _description(tmp_path, 'left = "lfoot"=>left = "nofoot"')
    out = tmp_path / "run"
    r = wbosc_cli("run", "balance", "--robot", str(path), "--duration", "1", "--out", str(out), "--quiet")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "nofoot" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()  # nothing half-written
    r = wbosc_cli("run", "balance", "--robot", "nosuchrobot", "--out", str(out))
    assert r.returncode == 2 and "nosuchrobot" in r.stderr and "hume" in r.stderr


def test_a_qp_table_reaches_both_behaviours(tmp_path):
    """A description's [qp] table (QpControllerOptions) loads and sets the stepping and the stand
    behaviours' QP options; a key it does not set keeps the C++ default."""
    from wbosc import _core
    from wbosc.experiments import balance, stand

    info = robots.load(str(_description(tmp_path, "[qp]\nmin_normal_force = 2.5\nfriction_weight = 3e-7")))
    walking = balance.configured_options(info.description).qp
    assert (walking.min_normal_force, walking.friction_weight) == (2.5, 3e-7)
    assert walking.max_normal_force == _core.QpControllerOptions().max_normal_force
    params = dict(stand.defaults(info), controller="qp")
    stand.make_robot(info, params, release_time=0.3)  # the stand's QP options from the same table
    bad = robots.load(str(_description(tmp_path, "[qp]\nmax_normal_forc = 2.5")))
    with pytest.raises(InputError, match="\\[qp\\]: unknown key 'max_normal_forc'"):
        stand.make_robot(bad, dict(stand.defaults(bad), controller="qp"), release_time=0.3)


def test_a_description_elsewhere_loads(tmp_path):
    """A copy of Hume's description outside the package, its URDF named by path: the same robot."""
    text = (robots.ROBOTS_DIR / "hume.toml").read_text()
    text = text.replace('"wbosc:models/hume/hume.urdf"', f'"{robots.PACKAGE_DIR / "models/hume/hume.urdf"}"')
    (tmp_path / "mine.toml").write_text(text)
    info = robots.load(str(tmp_path / "mine.toml"))
    assert info.metadata["actuated_joints"] == robots.load("hume").metadata["actuated_joints"]


def test_missing_package_says_what_to_install(monkeypatch):
    """Without example-robot-data, Bolt is refused in one line naming what to install."""
    monkeypatch.setitem(robots._PACKAGE_ROOTS, "example-robot-data", lambda: None)
    robots._CACHE.clear()
    with pytest.raises(InputError) as e:
        robots.load("bolt")
    assert "pip install 'wbosc[robots]'" in str(e.value)
    robots._CACHE.clear()


def test_config_show_and_info_take_robot():
    r = wbosc_cli("config", "show", "balance", "--robot", "hume")
    assert r.returncode == 0 and "[world.sea]" in r.stdout
    r = wbosc_cli("info", "--robot", "hume")
    assert r.returncode == 0 and "l_abduction" in r.stdout


@needs_erd
def test_bolt_on_the_command_line():
    r = wbosc_cli("config", "show", "balance", "--robot", "bolt")
    assert r.returncode == 0, r.stderr
    assert "[world.direct_drive]" in r.stdout and "[world.sea]" not in r.stdout
    r = wbosc_cli("info", "bolt")
    assert r.returncode == 0 and "FL_HAA" in r.stdout
    r = wbosc_cli("plan", "--robot", "bolt")
    assert r.returncode == 0 and "UNSTABLE" not in r.stdout and "bolt x" in r.stdout and "bolt y" in r.stdout
    # the wedge needs its panels within the robot's reach: Bolt has no [experiments.wedge]
    r = wbosc_cli("run", "wedge", "--robot", "bolt", "--duration", "1", "--out", "/tmp/never-written")
    assert r.returncode == 2 and "[experiments.wedge]" in r.stderr


def test_campaign_spec_takes_robot(tmp_path):
    from wbosc.campaign.spec import Spec

    spec = Spec.from_dict({"campaign": {"name": "t", "experiment": "balance", "robot": "hume", "runs": 2}})
    assert spec.run_config(0).robot == "hume"
    with pytest.raises(InputError):
        Spec.from_dict({"campaign": {"name": "t", "experiment": "balance", "robot": "nosuch", "runs": 2}})


@needs_erd
@pytest.mark.parametrize("variant", ["ideal", "realistic"])
def test_bolt_steps_without_a_fall(variant):
    """Bolt balances by stepping with the same stack (its description only): 4 s from release,
    about 16 steps, upright (the realistic world: its sensors' noise, the link latency, its torque
    limits)."""
    from wbosc import experiments

    cfg, out = experiments.execute(experiments.RunConfig("balance", variant=variant, robot="bolt", duration=4.0, seed=1))
    m = out.metrics
    assert m["robot"] == "bolt" and not m["fell"] and not m["safe_state"], m
    assert m["steps"] >= 12 and m["max_orientation_error_rad"] < 0.05 and m["max_com_height_error_m"] < 0.01
    # it stepped on Bolt's feet, in Bolt's world (direct drives: no SEA log of a spring)
    assert abs(out.log["com_position"][0, 2] - 0.339) < 0.01
    assert "direct_drive" in out.world and "sea" not in out.world


@needs_erd
def test_bench_has_every_robots_tick():
    """wbosc bench times the tick on each shipped robot beside its own dynamics floor (the tick
    contains the floor's work, so its ratio is above 1; speed itself is not asserted)."""
    from wbosc import bench

    recs = {r["name"]: r for r in bench.bench_robots(50)}
    for name in ("hume", "bolt"):
        for support in ("dual", "single"):
            r = recs[f"robot.{name}.tick.{support}"]
            assert r["samples"] == 50 and r["ratio_to_floor"] > 1.0
        assert recs[f"robot.{name}.floor.dual"]["median_us"] > 0


def test_robot_check(tmp_path):
    """`wbosc robot check`: every check passes on Hume; a start pose out of reach fails by name
    (exit 2), and a description that does not load is refused in one line."""
    r = wbosc_cli("robot", "check", "hume")
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 6 and all(l.startswith("ok ") for l in lines)
    bad = _description(tmp_path, "base_height = 0.84 =>base_height = 2.0 ")
    r = wbosc_cli("robot", "check", str(bad))
    assert r.returncode == 2
    assert any(l.startswith("FAIL start pose (balance)") for l in r.stdout.splitlines()), r.stdout
    r = wbosc_cli("robot", "check", str(_description(tmp_path, 'right = "rfoot"=>right = "nofoot"')))
    assert r.returncode == 2 and "nofoot" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_robot_list():
    r = wbosc_cli("robot", "list")
    assert r.returncode == 0 and "hume" in r.stdout and "bolt" in r.stdout


@needs_erd
def test_bolt_run_folder_with_video(tmp_path):
    """A Bolt run writes the whole run folder, its video framed on Bolt's base (the world built
    from the URDF: the base found by its free joint, not by Hume's torso name); `--config` of its
    config.toml names the robot."""
    import tomllib

    out = tmp_path / "bolt"
    r = wbosc_cli("run", "balance", "--robot", "bolt", "--duration", "1.0", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    for name in ("log.npz", "metrics.json", "config.toml", "world.xml", "video.mp4", "index.html"):
        assert (out / name).exists(), name
    assert (out / "video.mp4").stat().st_size > 10_000
    assert tomllib.loads((out / "config.toml").read_text())["robot"] == "bolt"



@needs_erd
def test_world_from_an_unusual_urdf_agrees_with_pinocchio(tmp_path):
    """The world built from a URDF whose legs come in another order than Pinocchio's (which sorts
    siblings by name), with a point-mass link of zero inertia on a fixed joint and a limit without
    its upper bound: it compiles, and Pinocchio and MuJoCo agree to 1e-8 with the joints matched by
    name (wbosc robot check)."""
    import xml.etree.ElementTree as ET

    from wbosc.robot_check import model_agreement

    src = robots.load("bolt").urdf
    root = ET.parse(src).getroot()
    joints = root.findall("joint")
    for j in joints:  # the right leg's joints first in the file
        root.remove(j)
    for j in sorted(joints, key=lambda j: not j.get("name").startswith("FR")):
        root.append(j)
    del root.find("joint[@name='FL_HFE']/limit").attrib["upper"]
    ET.SubElement(root, "link", name="sensor").append(ET.fromstring(
        '<inertial><origin xyz="0.05 0 0.02"/><mass value="0.01"/>'
        '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>'))
    j = ET.SubElement(root, "joint", name="sensor_fixed", type="fixed")
    ET.SubElement(j, "parent", link="base_link")
    ET.SubElement(j, "child", link="sensor")
    (tmp_path / "bolt_shuffled.urdf").write_text(ET.tostring(root, encoding="unicode"))
    text = (robots.ROBOTS_DIR / "bolt.toml").read_text().replace(
        'urdf = "example-robot-data:robots/bolt_description/robots/bolt.urdf"', 'urdf = "bolt_shuffled.urdf"')
    (tmp_path / "shuffled.toml").write_text(text)
    info = robots.load(str(tmp_path / "shuffled.toml"))
    worst = model_agreement(info, states=10)
    assert all(v <= 1e-8 for v in worst.values()), worst


@needs_erd
def test_base_box_has_the_base_inertia():
    """The base's contact box of a world built from a URDF has the base's mass distribution: as a
    solid of the base's mass, its inertia tensor (on its own axes) is the base's."""
    import mujoco

    from wbosc.sim.robot_mjcf import robot_mjcf

    info = robots.load("bolt")
    m = mujoco.MjModel.from_xml_string(robot_mjcf(info, info.table("world")))
    g, b = m.geom("base_link_box").id, m.body("base_link").id
    a, bb, c = m.geom_size[g]
    box = m.body_mass[b] / 3 * np.array([bb * bb + c * c, a * a + c * c, a * a + bb * bb])

    def mat(q):
        out = np.zeros(9)
        mujoco.mju_quat2Mat(out, q)
        return out.reshape(3, 3)

    Rg, Ri = mat(m.geom_quat[g]), mat(m.body_iquat[b])
    assert np.allclose(Rg @ np.diag(box) @ Rg.T, Ri @ np.diag(m.body_inertia[b]) @ Ri.T, rtol=1e-9, atol=1e-12)
    assert np.allclose(m.geom_pos[g], m.body_ipos[b])
