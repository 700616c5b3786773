"""The contact and actuator metrics of every run (wbosc.contact_metrics), on hand-built logs whose
values are known, and in a closed-loop run."""
import math

import numpy as np
import pytest

from wbosc.contact_metrics import contact_metrics
from wbosc.sim.world import default_world_config


def log_of(feet, forces, tau, dt=0.002):
    n = len(feet)
    return {"time": (np.arange(n) * dt)[:, None], "foot_position": np.asarray(feet, float),
            "foot_force": np.asarray(forces, float), "torque_command": np.asarray(tau, float)}


def world(**terrain):
    w = default_world_config()
    w["terrain"].update(terrain)
    return w


def test_known_values_on_flat_ground():
    n = 10
    feet = [[0.001 * i, 0.1, 0.01, 0.0, -0.1, 0.01] for i in range(n)]  # foot 0 slides 1 mm a sample
    # foot 0 loaded, 50 N tangential on 100 N normal; foot 1 barely touching (2 N) with 10 N sideways
    forces = [[30.0, 40.0, 100.0, 10.0, 0.0, 2.0]] * n
    tau = np.zeros((n, 6))
    tau[2:5, 3] = 50.0  # three samples at joint 3's limit
    m = contact_metrics(log_of(feet, forces, tau), world(type="flat"), mass=10.0, torque_limit=[50.0] * 6)
    assert m["friction_cone_use_max"] == pytest.approx(0.5)  # the unloaded foot's 5.0 is not a grip
    assert m["foot_slip_total_m"] == pytest.approx(0.009)
    assert m["time_at_torque_limit_s"] == pytest.approx(3 * 0.002)


def test_unloaded_slide_is_not_slip_and_patch_friction_counts():
    n = 6
    feet = [[0.7 + 0.01 * i, 0.0, 0.01, 0.0, -0.1, 0.01] for i in range(n)]
    forces = [[20.0, 0.0, 100.0, 0.0, 0.0, 0.0]] * 3 + [[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]] * 3
    m = contact_metrics(log_of(feet, forces, np.zeros((n, 6))), world(type="slippery"), mass=10.0,
                        torque_limit=[50.0] * 6)
    # on the slippery patch (0.6-1.2 m, mu 0.4): 20 / (0.4 x 100)
    assert m["friction_cone_use_max"] == pytest.approx(0.5)
    assert m["foot_slip_total_m"] == pytest.approx(0.02)  # the two loaded intervals only
    assert m["time_at_torque_limit_s"] == 0.0


def test_normal_of_a_slope():
    """A force straight along the slope's normal uses none of the cone; along the world's z it
    uses tan(slope) / mu."""
    a = math.radians(5.0)
    n = np.array([-math.sin(a), 0.0, math.cos(a)])
    feet = [[1.0, 0.0, 0.05, 3.0, 0.0, 0.01]] * 4  # foot 0 on the ramp (0.5-2.0 m), foot 1 on the floor beyond
    along = [list(100 * n) + [0.0, 0.0, 100.0]] * 4
    m = contact_metrics(log_of(feet, along, np.zeros((4, 6))), world(type="slope"), mass=10.0, torque_limit=[1.0] * 6)
    assert m["friction_cone_use_max"] == pytest.approx(0.0, abs=1e-9)
    vertical = [[0.0, 0.0, 100.0, 0.0, 0.0, 100.0]] * 4
    m = contact_metrics(log_of(feet, vertical, np.zeros((4, 6))), world(type="slope"), mass=10.0, torque_limit=[1.0] * 6)
    assert m["friction_cone_use_max"] == pytest.approx(math.tan(a), rel=1e-6)


def test_a_stand_run_reports_them():
    from wbosc import experiments

    _, out = experiments.execute(experiments.RunConfig("stand", duration=1.5, seed=2))
    m = out.metrics
    assert 0.0 < m["friction_cone_use_max"] < 0.8  # 30 N pushing the feet apart on friction 1
    assert 0.0 <= m["foot_slip_total_m"] < 0.005 and m["time_at_torque_limit_s"] == 0.0


def test_a_foot_beside_a_step_stands_on_level_ground():
    """A foot on the floor 3 mm before the slippery mat's edge: its normal is the floor's, not
    one tilted by a difference quotient across the 5 mm step."""
    feet = [[0.597, 0.0, 0.01, 0.0, -0.1, 0.01]] * 4
    forces = [[1.0, 0.0, 100.0, 0.0, 0.0, 0.0]] * 4
    m = contact_metrics(log_of(feet, forces, np.zeros((4, 6))), world(type="slippery"), mass=10.0,
                        torque_limit=[50.0] * 6)
    assert m["friction_cone_use_max"] == pytest.approx(0.01)
