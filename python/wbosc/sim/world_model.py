"""Build the world's MuJoCo model (MJCF text) from the robot's MJCF and a world configuration.

Adds to the robot's MJCF (its own, e.g. ``models/hume/hume.xml``, or the one built from its URDF,
sim/robot_mjcf.py): the terrain, the planarizer with its sliding linkage, IMU and contact sensors,
and the physics timestep. Series elastic actuators are not MuJoCo bodies: the world integrates
each rotor behind its spring itself (``SeriesElasticActuator``, C++) and drives the link through
``qfrc_applied``. The reflected rotor inertia, which the controller's model carries as armature,
is therefore removed from the link joints of an SEA robot: it sits behind the spring. A
direct-drive robot's rotor is geared rigidly to its joint: the armature stays.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..errors import InputError
from . import terrain as terrain_mod



def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def build_world_xml(robot_xml: str, info, cfg: dict, start_base_height: float = 1.0, seed: int = 0) -> str:
    """The world's MJCF text from the robot's MJCF text `robot_xml` and its ModelInfo `info`."""
    root = ET.fromstring(robot_xml)
    joints = list(info.metadata["actuated_joints"])
    base = info.metadata["base_frame"]
    feet = [info.metadata["foot_frames"]["left"], info.metadata["foot_frames"]["right"]]
    physics, terrain, planar = cfg["physics"], cfg["terrain"], cfg["planarizer"]
    option = root.find("option")
    option.set("timestep", _f(physics["timestep"]))
    # Elliptic friction cones with impratio 10 make MuJoCo's soft friction stiff: with the
    # default pyramidal cones a loaded point foot creeps by centimetres per second.
    option.set("cone", "elliptic")
    option.set("impratio", "10")
    # and a few no-slip iterations remove the remaining creep (about 1 mm/s under a standing load)
    option.set("noslip_iterations", str(int(physics.get("noslip_iterations", 2))))
    world = root.find("worldbody")
    bodies = {b.get("name"): b for b in root.iter("body")}
    parent_of = {c.get("name"): p for p in root.iter("body") for c in p.findall("body")}

    # ---- terrain (sim/terrain.py: the same description gives the robot's height map)
    terrain_mod.add_geoms(root, terrain, physics["friction"], seed, foot_geoms=[f"{f}_sphere" for f in feet])

    # ---- base: free joint, or the planarizer (x, z slides carrying the linkage mass; pitch; flexible roll)
    if base not in bodies:
        raise InputError(f"the robot's MuJoCo model has no body '{base}' (its base_frame)")
    torso = bodies[base]
    torso.set("pos", f"0 0 {_f(start_base_height)}")
    if planar["enabled"]:
        free = torso.find("freejoint")
        torso.remove(free)
        world.remove(torso)
        carriage = ET.SubElement(world, "body", name="planarizer_carriage", pos=f"0 0 {_f(start_base_height)}")
        ET.SubElement(carriage, "joint", name="planar_x", type="slide", axis="1 0 0")
        ET.SubElement(carriage, "joint", name="planar_z", type="slide", axis="0 0 1")
        m = planar["linkage_mass"]
        ET.SubElement(carriage, "inertial", pos="-0.25 0 0.2", mass=_f(max(m, 1e-6)), diaginertia="0.01 0.01 0.01")
        ET.SubElement(carriage, "geom", type="capsule", fromto="-0.25 0 0.2 -0.6 0 0.2", size="0.02",
                      rgba="0.3 0.3 0.3 1")
        torso.set("pos", "0 0 0")
        carriage.append(torso)
        pitch = ET.Element("joint", name="planar_pitch", type="hinge", axis="0 1 0")
        roll = ET.Element("joint", name="planar_roll", type="hinge", axis="1 0 0",
                          stiffness=_f(planar["roll_stiffness"]), damping=_f(planar["roll_damping"]))
        torso.insert(0, roll)
        torso.insert(0, pitch)

    # ---- model error: the world's robot is not exactly the controller's model
    me = cfg["model_error"]
    for body in torso.iter("body"):
        inertial = body.find("inertial")
        if inertial is None:
            continue
        scale = me["mass_scale"] * (me["torso_mass_scale"] if body is torso else 1.0)
        inertial.set("mass", _f(float(inertial.get("mass")) * scale))
        for key in ("fullinertia", "diaginertia"):
            if inertial.get(key) is not None:
                inertial.set(key, _vec(float(x) * scale for x in inertial.get(key).split()))
        if body is torso:
            pos = [float(x) for x in inertial.get("pos", "0 0 0").split()]
            inertial.set("pos", _vec(p + d for p, d in zip(pos, me["torso_com_offset"])))

    # ---- SEAs: the link joints carry no armature here; the reflected rotor inertia sits behind the
    # spring, in the world's own SEA mechanics (cpp/include/wbosc/sim/series_elastic_actuator.hpp),
    # which drive the links through qfrc_applied
    for jname in joints:
        joint = next((j for j in root.iter("joint") if j.get("name") == jname), None)
        if joint is None:
            raise InputError(f"the robot model has no joint named '{jname}'")
        if "sea" in cfg:
            joint.set("armature", "0")

    # ---- sensors the world samples (noise, rates and delays are added by the C++ sensor models)
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "gyro", name="imu_gyro", site="imu")
    ET.SubElement(sensor, "accelerometer", name="imu_accel", site="imu")
    for foot in feet:
        ET.SubElement(sensor, "touch", name=f"touch_{foot}", site=foot)
    return ET.tostring(root, encoding="unicode")
