"""Fuzzing the command line with Hypothesis: random configuration overrides (keys of the real
configuration; values of the wrong type, out of range, non-finite, huge) always end in exit 0 or
2, never a traceback, and never leave a partial folder. Derandomized with a fixed budget, so CI
runs the same cases every time."""
import contextlib
import io
import json
import math

import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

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


@pytest.mark.slow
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


PARAM_KEYS = ["kappa", "t_prime", "dual_time", "replan_velocity_error", "settle_time", "lift_height", "torque_limit",
              "start_shift", "nonsense"]


@BUDGET
@given(key=st.sampled_from(PARAM_KEYS), value=VALUES,
       push=st.one_of(st.none(), st.lists(TOML_NUMBER, min_size=1, max_size=6).map(",".join)),
       duration=st.one_of(st.none(), TOML_NUMBER), seed=st.one_of(st.none(), st.integers(-5, 2**70)))
@pytest.mark.slow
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
                                  "[campaign]\nexperiment = 'stand'\nruns = 1\nsuccess = ['fell <']\n",
                                  # a push factor of a word (the structural fuzzing found its traceback), a walk
                                  # without or with a bad goal, a terrain under the start feet
                                  "[campaign]\nexperiment = 'balance'\nruns = 1\n[factors.a]\nkey = 'push.start'\n"
                                  "grid = [0, 'flat']\n",
                                  "[campaign]\nexperiment = 'walk'\nruns = 1\n",
                                  "[campaign]\nexperiment = 'walk'\nruns = 1\ngoal = 'far'\n",
                                  "[campaign]\nexperiment = 'terrain'\nruns = 1\n[base]\n'terrain.type' = 'wedges'\n"])
def test_malformed_campaign_specs_exit_2(tmp_path, text):
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    code, err = run_cli(["campaign", "run", spec, "--out", tmp_path / "c"])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "c").exists()


# ---------------------------------------------------------------- structure, not only values
# Random combinations of experiment × variant × terrain × --set/--param, random campaign specs
# (factor kinds and keys, success conditions) and damaged run and campaign folders: each ends in
# exit 0 or a documented code (2 bad input, 3 an incomplete campaign) with one line, no traceback.
from wbosc import experiments  # noqa: E402
from wbosc.errors import EXIT_INCOMPLETE  # noqa: E402
from wbosc.sim import terrain as terrain_mod  # noqa: E402

STRUCTURE = settings(BUDGET, max_examples=30)
EXPERIMENT_NAMES = sorted(experiments.REGISTRY)
ALL_VARIANTS = sorted({v for e in experiments.REGISTRY.values() for v in e.variants})
TERRAIN_KEYS = sorted(k for k, _ in _leaves(world_mod.default_world_config()["terrain"]))
TERRAIN_VALUES = st.one_of(st.sampled_from(["-0.2", "0", "0.05", "0.5", "1.5", "3", "-1", "40"]),
                           st.sampled_from([f'"{t}"' for t in terrain_mod.TERRAINS] + ['"moon"']),
                           st.just("[-0.5, 0.5, -0.4, 0.4]"), st.just("[0.5, -0.5, 0, 1]"))
ANY_PARAM = sorted({k for e in experiments.REGISTRY.values() for k in e.parameters(e.default_variant)}) + ["nope"]


def _stderr_ok(code, err):
    """Exit 0 (warnings allowed, one line each) or one error line; never a traceback."""
    event(f"exit {code}")  # the mix of outcomes: pytest --hypothesis-show-statistics
    assert "Traceback" not in err, err
    lines = [x for x in err.strip().splitlines() if x]
    if code == 0:
        assert all(x.startswith("wbosc: warning:") for x in lines), err
    else:
        assert len(lines) == 1 and lines[0].startswith("wbosc: "), err


def _variants(name):
    """Mostly the experiment's own variants, sometimes none, another's or a bogus one."""
    own = list(experiments.REGISTRY[name].variants)
    return st.sampled_from(own * 4 + [None, None] + ALL_VARIANTS[:2] + ["bogus"]) if own else \
        st.sampled_from([None] * 6 + ["hold"])


SENSIBLE_TYPES = st.sampled_from(list(terrain_mod.TERRAINS) * 2 + ["bogus", None, None])


@STRUCTURE
@given(data=st.data(), exp=st.sampled_from(EXPERIMENT_NAMES), terrain=SENSIBLE_TYPES,
       sets=st.lists(st.tuples(st.sampled_from(TERRAIN_KEYS), TERRAIN_VALUES), max_size=2),
       param=st.one_of(st.none(), st.none(), st.tuples(st.sampled_from(ANY_PARAM), VALUES)),
       duration=st.sampled_from(["0.05", "0.35", "0.6"]), goal=st.booleans())
def test_random_experiment_variant_terrain_and_overrides_exit_0_or_2(tmp_path_factory, data, exp, terrain, sets,
                                                                    param, duration, goal):
    variant = data.draw(_variants(exp))
    parent = tmp_path_factory.mktemp("fuzz")
    out = parent / "run"
    args = ["run", exp, "--duration", duration, "--no-video", "--quiet", "--out", out]
    if variant is not None:
        args += ["--variant", variant]
    if terrain is not None:
        args += ["--set", f"terrain.type={terrain}"]
    for key, value in sets:
        args += ["--set", f"terrain.{key}={value}"]
    if param is not None:
        args += ["--param", f"{param[0]}={param[1]}"]
    if goal or exp == "walk" and data.draw(st.booleans()):
        args += ["--goal", "0.3", "0.1"]
    code, err = run_cli(args)
    _stderr_ok(code, err)
    check_outcome(code, err, out, parent)


FACTOR_KEYS = ["seed", "duration", "variant", "push.impulse", "push.direction_deg", "push.start", "push.duration",
               "latency.link_delay", "physics.friction", "terrain.type", "terrain.platform_height",
               "terrain.map_extent[1]", "sensors.*.*noise", "param.kappa[0]", "param.internal_force", "param.nope",
               "no.such.key", "model_error.torso_com_offset[5]"]
FACTOR_VALUES = st.one_of(st.integers(-3, 40), st.floats(-2, 5, allow_nan=False), st.sampled_from(
    ["flat", "platform", "wedges", "hold", "ideal", "realistic", True]))


@st.composite
def factor_tables(draw):
    kind = draw(st.sampled_from(["grid"] * 3 + ["uniform"] * 2 + ["normal", "choice", "integers", "both", "neither"]))
    key = draw(st.sampled_from(FACTOR_KEYS))
    lines = [f'key = "{key}"']
    if draw(st.booleans()):
        lines.append(f"scale = {draw(st.sampled_from(['true', 'false']))}")
    val = lambda: json.dumps(draw(FACTOR_VALUES))  # noqa: E731
    if kind in ("grid", "both"):
        lines.append("grid = [" + ", ".join(val() for _ in range(draw(st.integers(0, 3)))) + "]")
    if kind in ("uniform", "integers", "both"):
        lines += [f'distribution = "{kind if kind != "both" else "uniform"}"', f"low = {val()}", f"high = {val()}"]
    elif kind == "normal":
        lines += ['distribution = "normal"', f"mean = {val()}", f"std = {val()}"]
    elif kind == "choice":
        lines += ['distribution = "choice"', "values = [" + ", ".join(val() for _ in range(draw(st.integers(0, 3)))) + "]"]
    return "\n".join(lines)


CONDITIONS = st.one_of(st.sampled_from(["fell", "not fell", "crossed", "safe_state", "max_orientation_error_rad <= 0.05",
                                        "time_outside_map_s == 0", "nothing > 1", "fell <", "== 3", ""]),
                       st.lists(st.sampled_from(["not fell", "steps >= 1", "crossed"]), max_size=2))


@st.composite
def campaign_specs(draw):
    exp = draw(st.sampled_from(EXPERIMENT_NAMES * 3 + ["nope"]))
    c = [f'experiment = "{exp}"', f"runs = {draw(st.sampled_from([1, 2, 2, 0]))}", "duration = 0.05"]
    variant = draw(_variants(exp)) if exp != "nope" else "bogus"
    if variant is not None:
        c.append(f'variant = "{variant}"')
    if draw(st.booleans()):
        c.append(f"success = {json.dumps(draw(CONDITIONS))}")
    if exp == "walk" and draw(st.integers(0, 3)):
        c.append("goal = [0.3, 0.0]")
    text = "[campaign]\n" + "\n".join(c) + "\n"
    if draw(st.integers(0, 2)) == 0:
        key, value = draw(st.sampled_from(TERRAIN_KEYS)), draw(TERRAIN_VALUES)
        text += f'[base]\n"terrain.{key}" = {value}\n'
    for i in range(draw(st.sampled_from([0, 0, 1, 1, 2]))):
        text += f"[factors.f{i}]\n{draw(factor_tables())}\n"
    return text


VALID_FACTORS = ['key = "seed"\ngrid = [0, 1]', 'key = "latency.link_delay"\ndistribution = "uniform"\nlow = 0.0\nhigh = 0.0005',
                 'key = "physics.friction"\ndistribution = "choice"\nvalues = [0.6, 1.0]',
                 'key = "sensors.*.*noise"\nscale = true\ngrid = [0.0, 2.0]']


@st.composite
def runnable_campaign_specs(draw):
    """Specs that load, so that the run itself is fuzzed: any experiment and its variant, a terrain,
    success conditions (also on metrics a run may lack), a factor."""
    exp = draw(st.sampled_from(EXPERIMENT_NAMES))
    e = experiments.REGISTRY[exp]
    c = [f'experiment = "{exp}"', f"runs = {draw(st.integers(1, 2))}", "duration = 0.05"]
    if e.variants:
        c.append(f'variant = "{draw(st.sampled_from(e.variants))}"')
    if exp == "walk":
        c.append("goal = [0.3, 0.0]")
    if draw(st.booleans()):
        c.append(f"success = {json.dumps(draw(st.lists(st.sampled_from(['not fell', 'crossed', 'steps >= 1', 'time_outside_map_s == 0']), min_size=1, max_size=2)))}")
    text = "[campaign]\n" + "\n".join(c) + "\n"
    if exp != "drop":
        text += f'[base]\n"terrain.type" = "{"wedges" if exp == "wedge" else draw(st.sampled_from(["flat", "platform", "slope"]))}"\n'
        if draw(st.booleans()):
            text += f"[factors.f]\n{draw(st.sampled_from(VALID_FACTORS))}\n"
    return text


def _spec_file(tmp_path_factory, text):
    d = tmp_path_factory.mktemp("spec")
    (d / "s.toml").write_text(text)
    return d, d / "s.toml"


@settings(BUDGET, max_examples=60)
@given(text=campaign_specs())
def test_random_campaign_specs_load_or_are_refused_in_one_line(tmp_path_factory, text):
    _, spec = _spec_file(tmp_path_factory, text)
    code, err = run_cli(["campaign", "show", spec, "--run", "0"])
    assert code in (0, 2), err
    _stderr_ok(code, err)


@pytest.mark.slow
@settings(BUDGET, max_examples=10)
@given(text=st.one_of(runnable_campaign_specs(), campaign_specs()))
def test_random_campaign_specs_run_to_a_documented_exit(tmp_path_factory, text):
    d, spec = _spec_file(tmp_path_factory, text)
    code, err = run_cli(["campaign", "run", spec, "--out", d / "c", "--jobs", "1", "--quiet"])
    assert code in (0, 2, EXIT_INCOMPLETE), err
    _stderr_ok(code, err)
    if code == 2:
        assert not (d / "c").exists()
    else:
        assert (d / "c" / "summary.json").exists()


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    d = tmp_path_factory.mktemp("folders")
    code, err = run_cli(["run", "stand", "--duration", "0.05", "--no-video", "--quiet", "--out", d / "run"])
    assert code == 0, err
    (d / "s.toml").write_text('[campaign]\nexperiment = "stand"\nruns = 3\nduration = 0.05\n'
                              '[factors.d]\nkey = "latency.link_delay"\ngrid = [0.0, 0.0002]\n')
    code, err = run_cli(["campaign", "run", d / "s.toml", "--out", d / "camp", "--jobs", "1", "--quiet"])
    assert code == 0, err
    return d


DAMAGE = st.tuples(st.sampled_from(["truncate", "garbage", "delete", "append", "json"]), st.floats(0, 1),
                   st.binary(min_size=1, max_size=40))


def _damage(path, how, at, junk):
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: int(at * len(data))])
    elif how == "garbage":
        k = int(at * len(data))
        path.write_bytes(data[:k] + junk + data[k + len(junk):])
    elif how == "delete":
        path.unlink()
    elif how == "append":
        path.write_bytes(data + junk)
    else:
        path.write_text(json.dumps([at, junk.hex()]))


@settings(BUDGET, max_examples=25)
@given(target=st.sampled_from(["run/log.npz", "run/metrics.json", "run/.wbosc", "run/config.toml",
                               "camp/results.jsonl", "camp/campaign.toml", "camp/.wbosc", "camp/errors.jsonl"]),
       damage=DAMAGE, resume=st.booleans())
@pytest.mark.slow
def test_damaged_folders_report_or_refuse_in_one_line(folders, tmp_path_factory, target, damage, resume):
    import shutil

    d = tmp_path_factory.mktemp("damaged")
    which, name = target.split("/")
    f = d / which
    shutil.copytree(folders / which, f)
    if (f / name).exists():
        _damage(f / name, *damage)
    if which == "run":
        code, err = run_cli(["report", f])
    elif resume:
        code, err = run_cli(["campaign", "run", folders / "s.toml", "--out", f, "--jobs", "1", "--quiet"])
    else:
        code, err = run_cli(["campaign", "report", f])
    assert code in (0, 2), err
    _stderr_ok(code, err)
    assert [p.name for p in d.iterdir() if p.name.startswith(".")] == []
