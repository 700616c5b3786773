"""The robot's MuJoCo model (MJCF text) for the world: its own file where the robot description
names one (``[model] mjcf``), else built from its URDF and description.

Built from the URDF (every link a body, fixed joints kept as welded bodies, inertias at full
precision as the URDF gives them; MuJoCo compiles it), with what a URDF cannot say added from the
description: a free joint on the base, a contact sphere of ``[feet] radius`` centred on each foot
point with a site of the foot frame's name (the contact switch), the IMU site, the motion-capture
marker sites, the joints' armature (the reflected rotor inertia) and, for direct drives, their
damping and friction. The URDF's visual and collision elements are dropped: meshes are optional,
and the only contacts are the feet's and the base's (the box of the base's mass and principal
moments, on its principal axes: it meets the ground in a fall). Each link is drawn as a capsule
to its children (no contact, no mass). Units SI.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import InputError

# the feet's contact (hume.xml's, models/hume/generate.py): stiff, critically damped
FOOT_SOLREF = "0.004 1"
FOOT_FRICTION = "1.0 0.005 0.0001"


def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def robot_mjcf(info, cfg: dict | None = None) -> str:
    """The robot's MJCF text (no terrain, sensors or world options: sim/world_model.py adds them)."""
    if info.mjcf is not None:
        return info.mjcf.read_text()
    return mjcf_from_urdf(info, (cfg or {}).get("direct_drive"))


def _rpy_quat(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z: R = Rz(y) Ry(p) Rx(r)) as a (w, x, y, z) quaternion."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _quat_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _origin(el):
    o = el.find("origin") if el is not None else None
    xyz = [float(x) for x in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    rpy = [float(x) for x in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return xyz, rpy


def _mjcf_tree(urdf_path, name: str) -> ET.Element:
    """The URDF's kinematic tree as MJCF, at full precision (MuJoCo's own URDF import writes its
    XML with 6 significant digits, too few for the Pinocchio/MuJoCo agreement to 1e-8): every link a
    body at its joint's origin, its inertial with the URDF's frame and full inertia, revolute and
    continuous joints as hinges, prismatic as slides, fixed joints as welded bodies. No geometry."""
    try:
        urdf = ET.parse(urdf_path).getroot()
    except ET.ParseError as e:
        raise InputError(f"URDF file '{urdf_path}' is malformed XML: {e}") from None
    links = {l.get("name"): l for l in urdf.findall("link")}
    joints = urdf.findall("joint")
    children = {}
    parent_of = {}
    for j in joints:
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        children.setdefault(parent, []).append(j)
        parent_of[child] = j
    roots = [l for l in links if l not in parent_of]
    if len(roots) != 1:
        raise InputError(f"URDF file '{urdf_path}' has {len(roots)} root links; a robot has one")
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    world = ET.SubElement(root, "worldbody")

    def add(parent_el, link_name, joint):
        xyz, rpy = _origin(joint) if joint is not None else ([0.0] * 3, [0.0] * 3)
        body = ET.SubElement(parent_el, "body", name=link_name, pos=_vec(xyz), quat=_vec(_rpy_quat(rpy)))
        inertial = links[link_name].find("inertial")
        if inertial is not None:
            cxyz, crpy = _origin(inertial)
            mass = float(inertial.find("mass").get("value"))
            I = inertial.find("inertia")
            ixx, iyy, izz, ixy, ixz, iyz = (float(I.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
            R = _quat_matrix(_rpy_quat(crpy))  # the inertia's frame in the link frame
            Ib = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
            if not np.any(Ib - np.diag(np.diag(Ib))):  # diagonal (a point mass's zero inertia too,
                # which MuJoCo refuses as fullinertia but takes as diaginertia)
                ET.SubElement(body, "inertial", pos=_vec(cxyz), mass=_f(mass), diaginertia=_vec(np.diag(Ib)))
            else:
                ET.SubElement(body, "inertial", pos=_vec(cxyz), mass=_f(mass),
                              fullinertia=_vec([Ib[0, 0], Ib[1, 1], Ib[2, 2], Ib[0, 1], Ib[0, 2], Ib[1, 2]]))
        if joint is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
            axis = joint.find("axis")
            attrs = {"name": joint.get("name"), "type": "slide" if joint.get("type") == "prismatic" else "hinge",
                     "axis": _vec([float(a) for a in (axis.get("xyz") if axis is not None else "1 0 0").split()])}
            limit = joint.find("limit")
            if joint.get("type") != "continuous" and limit is not None and (
                    limit.get("lower") is not None or limit.get("upper") is not None):
                # URDF's defaults: a bound not given is 0 (as Pinocchio reads it)
                attrs["range"] = f"{_f(limit.get('lower', '0'))} {_f(limit.get('upper', '0'))}"
            ET.SubElement(body, "joint", **attrs)
        elif joint is not None and joint.get("type") != "fixed":
            raise InputError(f"URDF joint '{joint.get('name')}' is of type '{joint.get('type')}': the world "
                             "builds revolute, continuous, prismatic and fixed joints")
        for j in children.get(link_name, []):
            add(body, j.find("child").get("link"), j)

    add(world, roots[0], None)
    return root


def mjcf_from_urdf(info, direct_drive: dict | None = None) -> str:
    root = _mjcf_tree(info.urdf, info.name)
    meta = info.metadata
    for tag in ("option", "default", "asset"):
        if root.find(tag) is None:
            root.insert(1, ET.Element(tag))
    root.find("option").set("gravity", "0 0 -9.81")
    default = root.find("default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.55 0.6 0.7 1")
    ET.SubElement(default, "site", size=_f(max(0.5 * meta["foot_sphere_radius"], 0.004)), rgba="1 0.2 0.2 1")
    asset = root.find("asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", rgb1="0.25 0.3 0.35",
                  rgb2="0.35 0.4 0.45", width="512", height="512")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="8 8", reflectance="0.1")
    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="640", offheight="480")
    world = root.find("worldbody")
    bodies = {b.get("name"): b for b in root.iter("body")}
    base = meta["base_frame"]
    if base not in bodies:
        raise InputError(f"robot '{info.name}': the base frame '{base}' is not a link of the URDF with mass below it")
    torso = bodies[base]
    ET.SubElement(world, "light", pos="0 0 4", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="floor", type="plane", size="0 0 0.05", material="grid", contype="1",
                  conaffinity="1", friction=FOOT_FRICTION)
    # the free joint first in the base body
    for j in torso.findall("joint") + torso.findall("freejoint"):
        torso.remove(j)
    torso.insert(0, ET.Element("freejoint", name="base"))
    # the box of the base's mass and principal moments, on its principal axes (contype 1: it meets
    # the ground when the robot falls): half-sizes a_i = sqrt(3 (I_1 + I_2 + I_3 - 2 I_i) / (2 m))
    inertial = torso.find("inertial")
    mass = float(inertial.get("mass")) if inertial is not None else 0.0
    if inertial is not None and mass > 0:
        if inertial.get("fullinertia"):
            F = [float(x) for x in inertial.get("fullinertia").split()]
            I = np.array([[F[0], F[3], F[4]], [F[3], F[1], F[5]], [F[4], F[5], F[2]]])
        else:
            I = np.diag([float(x) for x in inertial.get("diaginertia", "0 0 0").split()])
        moments, axes = np.linalg.eigh(I)
        if np.linalg.det(axes) < 0:
            axes[:, 0] = -axes[:, 0]
        half = np.clip(np.sqrt(np.maximum(3.0 * (moments.sum() / 2 - moments) / mass, 0.0)), 0.01, 0.5)
        w = math.sqrt(max(1.0 + np.trace(axes), 1e-12)) / 2  # the axes' rotation as a quaternion
        if w > 1e-3:
            quat = [w, (axes[2, 1] - axes[1, 2]) / (4 * w), (axes[0, 2] - axes[2, 0]) / (4 * w),
                    (axes[1, 0] - axes[0, 1]) / (4 * w)]
            box = dict(quat=_vec(quat))
        else:  # a rotation by about pi: MuJoCo takes the axes themselves
            box = dict(xyaxes=_vec(np.r_[axes[:, 0], axes[:, 1]]))
        ET.SubElement(torso, "geom", name=f"{base}_box", type="box", size=_vec(half), pos=inertial.get("pos", "0 0 0"),
                      contype="1", conaffinity="0", mass="0", **box)
    # what the video shows of the links: a capsule from each body's origin to each child's (no
    # contact, no mass: the inertials are the URDF's)
    r_vis = 0.8 * meta["foot_sphere_radius"]
    for b in root.iter("body"):
        for c in b.findall("body"):
            pos = [float(x) for x in c.get("pos", "0 0 0").split()]
            if np.linalg.norm(pos) > 1e-6:
                ET.SubElement(b, "geom", type="capsule", fromto=f"0 0 0 {_vec(pos)}", size=_f(r_vis), mass="0")
    # feet: contact sphere and contact-switch site on each foot point
    r = meta["foot_sphere_radius"]
    for foot in (meta["foot_frames"]["left"], meta["foot_frames"]["right"]):
        if foot not in bodies:
            raise InputError(f"robot '{info.name}': the foot frame '{foot}' is not a link of the URDF "
                             "(the world puts its contact sphere on that link's origin)")
        b = bodies[foot]
        ET.SubElement(b, "geom", name=f"{foot}_sphere", type="sphere", size=_f(r), contype="1", conaffinity="0",
                      friction=FOOT_FRICTION, solref=FOOT_SOLREF, rgba="0.9 0.5 0.1 1", mass="0")
        ET.SubElement(b, "site", name=foot, size=_f(1.2 * r), rgba="0.9 0.5 0.1 1")
    # the IMU and the motion-capture markers
    if meta["imu_frame"] in bodies:
        ET.SubElement(bodies[meta["imu_frame"]], "site", name="imu", pos="0 0 0")
    elif meta["imu_frame"] == base or "imu_position" in info.description.get("model", {}):
        pos = info.description.get("model", {}).get("imu_position", [0.0, 0.0, 0.0])
        ET.SubElement(torso, "site", name="imu", pos=_vec(pos))
    else:
        raise InputError(f"robot '{info.name}': the IMU frame '{meta['imu_frame']}' is not a link of the URDF "
                         "(give [model] imu_position in the base frame instead)")
    if "led_positions" in meta:
        for name, pos in zip(meta["torso_leds"], meta["led_positions"]):
            ET.SubElement(torso, "site", name=name, pos=_vec(pos))
    else:
        for name in meta["torso_leds"]:
            if name not in bodies:
                raise InputError(f"robot '{info.name}': the marker frame '{name}' is not a link of the URDF "
                                 "(give [model] led_positions instead)")
            ET.SubElement(bodies[name], "site", name=name, pos="0 0 0")
    # the joints: armature (the rotor's reflected inertia), and a direct drive's damping and friction
    joints = {j.get("name"): j for j in root.iter("joint")}
    for k, name in enumerate(meta["actuated_joints"]):
        if name not in joints:
            raise InputError(f"robot '{info.name}': MuJoCo's model of the URDF has no joint '{name}'")
        j = joints[name]
        j.set("armature", _f(meta["armature"][k]))
        if direct_drive is not None:
            j.set("damping", _f(direct_drive["joint_damping"][k]))
            j.set("frictionloss", _f(direct_drive["joint_friction"][k]))
    text = ET.tostring(root, encoding="unicode")
    import mujoco

    try:
        mujoco.MjModel.from_xml_string(text)
    except ValueError as e:
        raise InputError(f"robot '{info.name}': MuJoCo refuses the model built from its URDF: {' '.join(str(e).split())}") from None
    return text
