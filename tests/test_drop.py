"""The drop experiment: a physics outcome, not just that it ran."""
import json

import numpy as np

from wbosc import experiments
from wbosc.experiments import RunConfig


def run_drop(out, seed, duration):
    return experiments.run(RunConfig("drop", seed=seed, duration=duration), out)


def test_drop_lands_when_free_fall_predicts(tmp_path):
    out = tmp_path / "drop"
    metrics = run_drop(out, 1, 0.4)
    assert (out / "metrics.json").exists() and (out / "log.npz").exists() and (out / "plots" / "drop.png").exists()
    assert json.loads((out / "metrics.json").read_text())["duration_s"] == 0.4
    # 5 cm drop: free fall takes sqrt(2 h / g) = 0.101 s
    assert abs(metrics["touchdown_time_s"] - np.sqrt(2 * 0.05 / 9.81)) < 0.01
    log = np.load(out / "log.npz")
    # feet never sink through the floor by more than a few millimetres
    assert metrics["min_foot_sphere_height_m"] > 0.01 - 0.005
    assert np.isfinite(log["base_position"]).all()
    # energy never rises above the start by more than numerical noise (PD and contact dissipate)
    assert log["energy"].max() <= log["energy"][0] + 0.5


def test_same_seed_same_log(tmp_path):
    a = run_drop(tmp_path / "a", 3, 0.1)
    b = run_drop(tmp_path / "b", 3, 0.1)
    la, lb = np.load(tmp_path / "a/log.npz"), np.load(tmp_path / "b/log.npz")
    assert np.array_equal(la["joint_position"], lb["joint_position"])
    c = run_drop(tmp_path / "c", 4, 0.1)
    assert not np.array_equal(np.load(tmp_path / "c/log.npz")["joint_position"], la["joint_position"])
    assert a["touchdown_time_s"] == b["touchdown_time_s"] and c is not None
