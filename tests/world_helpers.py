"""Small worlds for actuator tests: Hume's SEA construction with the torso fixed in the air."""
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from wbosc import config as C
from wbosc import hume
from wbosc.sim import world as W
from wbosc.sim.world_model import build_world_xml


def fixed_base_world(lock_links=True, gravity=False, friction=None, damping=None):
    info = hume()
    cfg = C.merge(W.default_world_config(), {})
    if friction is not None:
        cfg["sea"]["rotor_friction"] = [friction] * 6
    if damping is not None:
        cfg["sea"]["rotor_damping"] = [damping] * 6
        cfg["sea"]["spring_damping"] = [0.0] * 6
    xml = build_world_xml(str(info.mjcf), info.metadata["actuated_joints"], cfg, start_base_height=1.5)
    root = ET.fromstring(xml)
    torso = next(b for b in root.iter("body") if b.get("name") == "torso")
    torso.remove(torso.find("freejoint"))
    if not gravity:
        root.find("option").set("gravity", "0 0 0")
    if lock_links:
        for j in root.iter("joint"):
            if j.get("name") in info.metadata["actuated_joints"]:
                j.set("armature", "1e6")
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    return m, mujoco.MjData(m), cfg, info


def joint_ids(m, name):
    link, rotor = m.joint(name).id, m.joint(f"rotor_{name}").id
    return (m.jnt_qposadr[link], m.jnt_dofadr[link], m.jnt_qposadr[rotor], m.jnt_dofadr[rotor],
            m.actuator(f"motor_{name}").id, m.tendon_stiffness[m.tendon(f"spring_{name}").id])
