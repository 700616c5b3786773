"""Divergence is its own outcome: when the physics blows up the run stops there and says so
(distinct from a fall), keeps the log up to that point, and MuJoCo's warnings are caught by the
world instead of landing in MUJOCO_LOG.TXT in the user's working directory."""
import json

import numpy as np
import pytest

from wbosc import config as C, hume
from wbosc.experiments import stand
from wbosc.sim import world as W


def stand_world(world=None, pushes=(), seed=0):
    """The stand experiment's world and robot, built as the experiment builds them."""
    info = hume()
    p = stand.defaults()
    cfg = C.merge(W.default_world_config(), {"planarizer": {"enabled": True}})
    if world:
        cfg = C.merge(cfg, world)
    q0 = stand.start_pose(info, p)
    sim = W.make_simulation(cfg, info, q0, seed=seed, pushes=W.validate_pushes(pushes), support_time=p["support_time"])
    robot = stand.make_robot(info, p, release_time=p["release_time"])
    sim.set_stand_robot(robot)
    return sim


@pytest.mark.parametrize("case", ["huge_push", "absurd_spring"])
def test_diverging_world_stops_says_so_and_keeps_its_log(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo would write MUJOCO_LOG.TXT here
    if case == "huge_push":
        # 1e12 N on the torso: accelerations beyond MuJoCo's bound at once (mjWARN_BADQACC)
        onset = 0.6
        sim = stand_world(pushes=[{"start": onset, "duration": 0.01, "force": [1e12, 0.0, 0.0]}])
    else:
        # a spring stiffness that passes validation (positive, finite) but that no explicit step
        # integrates: the rotor-spring oscillates at 1e5 rad/s against a 3 kHz step
        onset = 0.0
        sim = stand_world(world={"sea": {"spring_stiffness": [1e9] * 6}})
    sim.run(1.0)
    assert sim.diverged and not sim.fell
    t_div = sim.diverged_time
    assert onset <= t_div < 1.0 and sim.divergence_reason
    log = sim.log()
    t = log["time"][:, 0]
    assert len(t) > 0 and t[-1] <= t_div + 1e-12
    for name, data in log.items():
        assert np.isfinite(data).all(), name
    # before the divergence the run was the ordinary stand: logged rows up to the onset
    if case == "huge_push":
        assert t[-1] >= onset - 0.003
        assert log["base_position"][:, 2].min() > 0.5
    # a later run() does nothing
    sim.run(0.5)
    assert sim.diverged_time == t_div and len(sim.log()["time"]) == len(t)
    m = W.outcome_metrics(sim)
    assert m["outcome"] == "diverged" and m["diverged"] and m["diverged_time_s"] == pytest.approx(t_div)
    if case == "huge_push":
        assert any(w["warning"] == "badqacc" and w["count"] >= 1 and "QACC" in w["text"] for w in m["physics_warnings"])
        assert m["physics_message_count"] >= 1 and "QACC" in m["physics_messages"][0]
    json.dumps(m, allow_nan=False)  # nothing NaN or infinite
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert list(tmp_path.iterdir()) == []


def test_ordinary_run_reports_no_divergence_and_no_warnings():
    sim = stand_world()
    sim.run(0.8)
    m = W.outcome_metrics(sim)
    assert m["outcome"] == "completed" and not m["diverged"] and m["diverged_time_s"] is None
    assert m["physics_warnings"] == [] and m["physics_message_count"] == 0
    assert m["faults_injected"] == [] and m["faults_detected"] == [] and not m["safe_state"]
    json.dumps(m, allow_nan=False)


def test_json_safe_leaves_no_nan_or_infinity():
    d = W.json_safe({"a": float("nan"), "b": [1.0, float("inf"), np.float64(2.0)], "c": {"d": np.bool_(True)}})
    assert d == {"a": None, "b": [1.0, None, 2.0], "c": {"d": True}}
    json.dumps(d, allow_nan=False)
