"""Small worlds for actuator tests: Hume's links in MuJoCo with the torso fixed in the air, driven
by the world's own SEA mechanics (``_core.SeriesElasticActuator``) exactly as the C++ world steps
them (``Simulation::stepPhysics``): spring torques at the start of the step, +τ_s on the links
through ``qfrc_applied``, ``mj_step``, then the rotors with −τ_s."""
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from wbosc import _core, hume
from wbosc import config as C
from wbosc.sim import world as W
from wbosc.sim.world_model import build_world_xml


class SeaWorld:
    def __init__(self, lock_links=True, gravity=False, friction=None, damping=None):
        info = hume()
        cfg = C.merge(W.default_world_config(), {})
        if friction is not None:
            cfg["sea"]["rotor_friction"] = [friction] * 6
        if damping is not None:
            cfg["sea"]["rotor_damping"] = [damping] * 6
            cfg["sea"]["spring_damping"] = [0.0] * 6
        xml = build_world_xml(info.mjcf.read_text(), info, cfg, start_base_height=1.5)
        root = ET.fromstring(xml)
        torso = next(b for b in root.iter("body") if b.get("name") == "torso")
        torso.remove(torso.find("freejoint"))
        if not gravity:
            root.find("option").set("gravity", "0 0 0")
        if lock_links:
            for j in root.iter("joint"):
                if j.get("name") in info.metadata["actuated_joints"]:
                    j.set("armature", "1e9")
        self.m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        self.d = mujoco.MjData(self.m)
        self.cfg, self.info = cfg, info
        self.joints = list(info.metadata["actuated_joints"])
        self.qadr = [self.m.jnt_qposadr[self.m.joint(n).id] for n in self.joints]
        self.dadr = [self.m.jnt_dofadr[self.m.joint(n).id] for n in self.joints]
        self.params = W.sea_parameters(cfg)
        self.seas = [_core.SeriesElasticActuator(p) for p in self.params]
        self.motor = np.zeros(len(self.joints))
        mujoco.mj_forward(self.m, self.d)
        for sea, qa, da in zip(self.seas, self.qadr, self.dadr):
            sea.set_state(self.d.qpos[qa], self.d.qvel[da])

    @property
    def dt(self):
        return self.m.opt.timestep

    def index(self, joint):
        return self.joints.index(joint)

    def spring_torque(self, j):
        """What joint j's torque sensor measures: stiffness × deflection."""
        return self.params[j].stiffness * (self.seas[j].angle - self.d.qpos[self.qadr[j]])

    def step(self):
        tau = [sea.spring_torque(self.d.qpos[qa], self.d.qvel[da]) for sea, qa, da in zip(self.seas, self.qadr, self.dadr)]
        for t, da in zip(tau, self.dadr):
            self.d.qfrc_applied[da] = t
        mujoco.mj_step(self.m, self.d)
        for sea, t, u in zip(self.seas, tau, self.motor):
            sea.step(u, t, self.dt)

    def energy(self):
        """Links (MuJoCo, with mjENBL_ENERGY) + rotors and springs, at the current state."""
        mujoco.mj_forward(self.m, self.d)
        return float(self.d.energy.sum()) + sum(sea.energy(self.d.qpos[qa]) for sea, qa in zip(self.seas, self.qadr))
