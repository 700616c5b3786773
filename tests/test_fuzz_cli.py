"""Fuzzing the command line with Hypothesis: random configuration overrides (keys of the real
configuration; values of the wrong type, out of range, non-finite, huge) always end in exit 0 or
2, never a traceback, and never leave a partial folder. Derandomized with a fixed budget, so CI
runs the same cases every time."""
import contextlib
import io
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from wbosc import cli
from wbosc.sim import world as world_mod

BUDGET = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


WORLD_KEYS = sorted(k for k, _ in _leaves(world_mod.default_world_config()))
NUMBERS = st.one_of(st.just(0), st.just(-1), st.just(1e300), st.just(-1e300), st.just(1e-300),
                    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20))
TOML_NUMBER = NUMBERS.map(lambda x: ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")) if isinstance(x, float)
                          and not math.isfinite(x) else repr(x))
VALUES = st.one_of(
    TOML_NUMBER,
    st.sampled_from(["true", "false", '"text"', "word", "[]", "[1, 2]", "{a = 1}", "[nan, 1]", "'", "=", ""]),
    st.lists(TOML_NUMBER, min_size=1, max_size=7).map(lambda xs: "[" + ", ".join(xs) + "]"),
)


def run_cli(args):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue()


def check_outcome(code, err, out, parent):
    assert code in (0, 2), err
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
        assert not out.exists()
    else:
        m = json.loads((out / "metrics.json").read_text())
        assert "NaN" not in (out / "metrics.json").read_text() and isinstance(m, dict)
    leftovers = [p.name for p in parent.iterdir() if p.name.startswith(".")]
    assert leftovers == [], leftovers  # no temporary folder or lock left behind


@BUDGET
@given(overrides=st.lists(st.tuples(st.sampled_from(WORLD_KEYS), VALUES), min_size=1, max_size=3))
def test_random_world_overrides_exit_0_or_2(tmp_path_factory, overrides):
    parent = tmp_path_factory.mktemp("fuzz")
    out = parent / "run"
    args = ["run", "stand", "--duration", "0.02", "--no-video", "--quiet", "--out", out]
    for key, value in overrides:
        args += ["--set", f"{key}={value}"]
    code, err = run_cli(args)
    check_outcome(code, err, out, parent)


PARAM_KEYS = ["kappa", "t_prime", "dual_time", "replan_velocity_error", "settle_time", "lift_height", "torque_limit", "nonsense"]


@BUDGET
@given(key=st.sampled_from(PARAM_KEYS), value=VALUES,
       push=st.one_of(st.none(), st.lists(TOML_NUMBER, min_size=1, max_size=6).map(",".join)),
       duration=st.one_of(st.none(), TOML_NUMBER), seed=st.one_of(st.none(), st.integers(-5, 2**70)))
def test_random_parameters_pushes_durations_and_seeds_exit_0_or_2(tmp_path_factory, key, value, push, duration, seed):
    parent = tmp_path_factory.mktemp("fuzz")
    out = parent / "run"
    args = ["run", "balance", "--no-video", "--quiet", "--out", out, "--param", f"{key}={value}"]
    args += ["--duration", duration if duration is not None else "0.02"]
    if push is not None:
        args += ["--push", push]
    if seed is not None:
        args += ["--seed", seed]
    try:
        code, err = run_cli(args)
    except SystemExit as e:  # argparse rejects a malformed number itself: usage line, exit 2
        code, err = e.code, ""
    check_outcome(code, err if code != 2 or err else "argparse: usage", out, parent)


@pytest.mark.parametrize("text", ["", "x", "[campaign]\nruns = 'many'\n", "[campaign]\nexperiment = 3\nruns = 2\n",
                                  "[campaign]\nexperiment = 'stand'\nruns = 1\n[factors.a]\nkey = 'seed'\ngrid = 4\n",
                                  "[campaign]\nexperiment = 'stand'\nruns = 1\n[factors]\na = 5\n",
                                  "[campaign]\nexperiment = 'stand'\nruns = 1\nsuccess = ['fell <']\n"])
def test_malformed_campaign_specs_exit_2(tmp_path, text):
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    code, err = run_cli(["campaign", "run", spec, "--out", tmp_path / "c"])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "c").exists()
