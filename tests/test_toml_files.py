"""Configuration files are TOML written by tomli-w (`wbosc.config.dumps`) and read by tomllib: what
is written reads back to the same values, for run configs (config.toml, configs/run-N.toml) and
campaign specs (campaign.toml, `wbosc campaign show`)."""
import math
import tomllib

import numpy as np
import pytest

from wbosc import config, experiments
from wbosc.campaign import spec as spec_mod
from wbosc.experiments import RunConfig


def roundtrip(d: dict) -> dict:
    return tomllib.loads(config.dumps(d))


def test_what_the_configs_hold_reads_back_the_same():
    d = {"experiment": "balance", "seed": 3, "duration": 7.5, "flag": True, "name": 'say "hi" \\ there',
         "tiny": 1e-05, "big": 1e16, "neg": -0.0002, "pushes": [], "goal": (0.5, -0.2),
         "params": {"kappa": [0.3, 0.3], "deep": {"deeper": {"x": 1}}},
         "pushes_of_tables": [{"start": 3.1, "duration": 0.1, "force": [10.0, 2.5, 0.0], "sub": {"a": 1}}],
         "inline": [[1, 2], [3.5]], "mixed": [{"a": 1}, {"b": [1.0, 2.0]}],
         "key.with.dots": 1, "weird key": {"x y": 2}}
    back = roundtrip(d)
    assert back == {**d, "goal": [0.5, -0.2]}  # a tuple is written as an array
    assert isinstance(back["duration"], float) and isinstance(back["seed"], int)  # 7.5 stays a float, 3 an int
    assert isinstance(roundtrip({"x": 2.0})["x"], float)
    # a dotted key stays one key (the hand-written writer made it a nested table)
    assert "key" not in back and back["key.with.dots"] == 1


def test_none_is_left_out_and_numpy_values_are_plain_numbers():
    d = {"state": None, "world": {"a": None, "b": np.float64(0.1), "c": np.int64(4), "d": np.array([1.0, 2.5]),
                                  "e": np.bool_(True)}}
    back = roundtrip(d)
    assert back == {"world": {"b": 0.1, "c": 4, "d": [1.0, 2.5], "e": True}}
    assert type(back["world"]["c"]) is int and type(back["world"]["e"]) is bool


def test_infinities_and_nan_read_back():
    back = roundtrip({"force": [math.inf, -math.inf, 1.0], "t": {"x": math.nan}})
    assert back["force"] == [math.inf, -math.inf, 1.0] and math.isnan(back["t"]["x"])


@pytest.mark.parametrize("name", sorted(experiments.REGISTRY))
def test_every_experiments_run_config_round_trips(name, tmp_path):
    from wbosc.cli import _load_run_config

    exp = experiments.get(name)
    for variant in exp.variants or (None,):
        cfg = exp.resolve(RunConfig(name, variant=variant, seed=5))
        d = exp.run_config_dict(cfg, exp.world(cfg.variant) or None)
        assert roundtrip(d) == d, variant
        path = tmp_path / f"{variant}.toml"
        path.write_text(config.dumps(d))
        assert _load_run_config(str(path)) == d  # what `wbosc run --config` reads


@pytest.mark.parametrize("name", sorted(spec_mod.builtin_specs()))
def test_every_builtin_campaign_spec_and_its_run_configs_round_trip(name, tmp_path):
    spec = spec_mod.load(name)
    d = spec.to_dict()
    assert roundtrip(d) == d
    path = tmp_path / "campaign.toml"
    path.write_text(spec.dumps())
    again = spec_mod.load(str(path))  # the effective spec as a campaign folder keeps it
    assert again.to_dict() == d and again.identity() == spec.identity()
    exp = spec.experiment
    for i in (0, 1, spec.runs - 1):
        cfg = spec.run_config(i)
        rc = exp.run_config_dict(exp.resolve(cfg), cfg.world or None)
        assert roundtrip(rc) == rc, i


def test_config_load_parses_once_and_hands_out_copies(tmp_path, monkeypatch):
    """config.load caches a file's tables (campaign runs read world.toml several times) but gives
    each caller its own copy, and reads the file again once it changed."""
    from wbosc import config

    monkeypatch.setattr(config, "CONFIG_DIR", tmp_path)
    monkeypatch.setattr(config, "_PARSED", {})
    (tmp_path / "t.toml").write_text("[a]\nx = 1\n")
    first = config.load("t")
    first["a"]["x"] = 5
    assert config.load("t") == {"a": {"x": 1}}
    (tmp_path / "t.toml").write_text("[a]\nx = 22\n")
    assert config.load("t") == {"a": {"x": 22}}
