"""The exact WBOSC checks on ODRI's Bolt (example-robot-data's URDF, its robot description): the
commanded task accelerations and the internal force are what an independent constrained forward
dynamics gives for the controller's torques, in dual and single support, with the paper's task
sets on the description's feet."""
import numpy as np
import pinocchio as pin
import pytest

from wbosc import _core, robots
from wbosc.models import example_robot_data_dir

from .wbosc_helpers import make_controller, worst_task_error

pytestmark = pytest.mark.skipif(example_robot_data_dir() is None,
                                reason="Bolt's URDF comes from example-robot-data (wbosc[robots])")


@pytest.fixture(scope="module")
def bolt():
    info = robots.load("bolt")
    return info, info.robot_model()


def standing_state(model, info, rng, noise=0.15):
    """Bolt's crouched pose with noise, a tilted base and random velocities."""
    q = model.neutral_configuration()
    q[2] = 0.39
    q = model.with_joint_positions(q, np.asarray(info.metadata["crouched_pose"]) + rng.normal(0, noise, 6))
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0, 0.2, 3))).coeffs()
    return q, rng.normal(0, 0.5, model.nv)


def tasks(swing=None):
    t = [_core.TaskSpec("com", "com", [2])]
    if swing is None:
        return t + [_core.TaskSpec("body", "orientation", [2, 1, 0])]
    return t + [_core.TaskSpec("body", "orientation", [1, 0]), _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame=swing)]


@pytest.mark.parametrize("support", ["dual", "left", "right"])
def test_task_accelerations_and_internal_force_are_exact(bolt, rng, support):
    info, model = bolt
    feet = info.metadata["foot_frames"]
    contacts = [feet["left"], feet["right"]] if support == "dual" else [feet[support]]
    swing = None if support == "dual" else feet["right" if support == "left" else "left"]
    ctl = make_controller(model, contacts, tasks(swing))
    if support == "dual":
        ctl.internal_force_mode = "user"
    worst = worst_task_error(model, ctl, rng, lambda: standing_state(model, info, rng), 30,
                             (-3, 5) if support == "dual" else None, atol=1e-9)  # N: Bolt weighs 12.3 N
    assert worst < 1e-8
