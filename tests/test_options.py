"""The stepping options come from one schema: robots/hume.toml's tables mirror the C++ groups of
WalkingOptions field for field, a key it does not set keeps the C++ default (no default restated in
Python), and an unknown key or strategy name is refused by name."""
import copy
import subprocess
import sys

import pytest

from wbosc import _core
from wbosc.errors import InputError
from wbosc.experiments import balance


def test_every_table_key_reaches_its_cpp_field():
    cfg = balance.robot_config()
    o = balance.configured_options(cfg)
    checked = 0
    for table, path in balance.ROBOT_TABLES.items():
        obj = balance._group(o, path)
        for key, value in cfg.get(table, {}).items():
            if table == "planner" and key in balance._PLANNER_REFERENCE:
                continue
            if table == "planner" and key in balance._PLANNER_PAIRS:
                assert [getattr(obj, f"{key}_x"), getattr(obj, f"{key}_y")] == pytest.approx(value)
            else:
                assert getattr(obj, key) == pytest.approx(value), f"[{table}] {key}"
            checked += 1
    assert checked >= 25


def test_unset_fields_keep_the_cpp_default():
    cfg = balance.robot_config()
    o = balance.configured_options(cfg)
    defaults = _core.WalkingOptions()
    for table, path in balance.ROBOT_TABLES.items():
        obj, ref = balance._group(o, path), balance._group(defaults, path)
        for field in balance._fields(ref):
            set_by_table = field in cfg.get(table, {}) or (table == "planner" and field[:-2] in balance._PLANNER_PAIRS)
            if not set_by_table and isinstance(getattr(ref, field), (int, float, bool, str)):
                assert getattr(obj, field) == getattr(ref, field), f"[{table}] {field}"


def test_param_defaults_are_the_configured_options():
    """parameters() (what --param may override) restates nothing: each value is the configured field."""
    o = balance.configured_options(balance.robot_config())
    p = balance.parameters("balance")
    for name, (path, field) in balance.STEPPING_PARAMS.items():
        assert p[name] == getattr(balance._group(o, path), field), name
    assert p["min_landing_time"] == _core.PlannerParams().min_time_to_switch  # not set in hume.toml


@pytest.mark.parametrize("table,key", [("replanning", "replan_untill"), ("planner", "kapa"), ("foot_choice", "abort")])
def test_unknown_key_is_refused_by_name(table, key):
    cfg = copy.deepcopy(balance.robot_config())
    cfg[table][key] = 1.0
    with pytest.raises(InputError, match=rf"\[{table}\]: unknown key '{key}'"):
        balance.configured_options(cfg)


def test_unknown_step_strategy_exits_2_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "run", "balance", "--duration", "0.5", "--no-video",
                        "--param", "step_strategy=no_such_strategy", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_strategy" in lines[0] and "phase_space" in lines[0]
    assert not (tmp_path / "run").exists()
