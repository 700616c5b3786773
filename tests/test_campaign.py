"""Campaigns: the spec and its sampling, the local pool and a Ray cluster giving identical runs,
interruptions that lose nothing and duplicate nothing, the report, and bad input."""
import json
import math
import os
import pathlib
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

import wbosc
from wbosc.campaign import report, spec as spec_mod
from wbosc.campaign.worker import VOLATILE

SPEC = """
[campaign]
name = "small"
experiment = "balance"
variant = "realistic"
runs = 8
seed = 7
duration = 1.6

[factors.impulse]
key = "push.impulse"
grid = [0.0, 30.0]

[factors.push_start]
key = "push.start"
distribution = "uniform"
low = 0.5
high = 0.6

[factors.link_delay]
key = "latency.link_delay"
distribution = "choice"
values = [0.0, 0.0002]
"""


def cli(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, **kw)


def stable(rows):
    """Rows without wall-clock measurements, by run index."""
    return {r["run"]: {k: v for k, v in r.items() if k not in VOLATILE} for r in rows}


def table(folder):
    _, rows = report.load(folder)
    return rows


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "small.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def local(spec_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("c") / "local"
    r = cli("campaign", "run", spec_file, "--out", out, "--jobs", "2", "--keep", "failures")
    assert r.returncode == 0, r.stderr
    return out


def test_wilson_interval_against_a_hand_computed_case():
    # 8 of 10, z = 1.96: centre (0.8 + 0.19208) / 1.38416, half 1.96 sqrt(0.016 + 0.009604) / 1.38416
    lo, hi = report.wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert report.wilson(0, 20)[0] == 0.0 and report.wilson(0, 20)[1] == pytest.approx(0.1611, abs=1e-4)
    assert report.wilson(20, 20)[1] == 1.0 and report.wilson(20, 20)[0] == pytest.approx(0.8389, abs=1e-4)


def test_sampled_factors_are_reproducible_and_depend_on_seed_and_index_only(spec_file):
    a, b = spec_mod.load(str(spec_file)), spec_mod.load(str(spec_file), {"runs": 50})
    assert [a.values(i) for i in range(8)] == [b.values(i) for i in range(8)]  # raising runs changes nothing
    other = spec_mod.load(str(spec_file), {"seed": 8})
    assert [a.values(i)["push_start"] for i in range(8)] != [other.values(i)["push_start"] for i in range(8)]
    # the grid is cycled through by run index; every draw lies in its bounds
    assert [a.values(i)["impulse"] for i in range(4)] == [0.0, 30.0, 0.0, 30.0]
    assert all(0.5 <= b.values(i)["push_start"] <= 0.6 for i in range(50))
    assert {b.values(i)["link_delay"] for i in range(50)} == {0.0, 0.0002}
    # a run's configuration carries its factors: the push and the world key
    cfg = a.run_config(1)
    assert cfg.seed == 1 and cfg.world == {"latency": {"link_delay": a.values(1)["link_delay"]}}
    (push,) = cfg.pushes
    assert push["start"] == a.values(1)["push_start"] and push["force"][0] == pytest.approx(30.0 / 0.1)


@pytest.mark.slow
def test_local_campaign_folder_table_summary_and_page(local, spec_file):
    import pandas as pd

    rows = table(local)
    assert sorted(r["run"] for r in rows) == list(range(8))
    df = pd.read_csv(local / "results.csv")
    assert len(df) == 8 and {"run", "seed", "impulse", "push_start", "link_delay", "status", "wall_time_s",
                             "fell", "steps"} <= set(df.columns)
    assert len(pd.read_json(local / "results.jsonl", lines=True)) == 8
    # physics: no push keeps stepping, a 30 N s shove fells it
    for r in rows:
        assert r["status"] == ("success" if r["impulse"] == 0.0 else "failure"), r
    s = json.loads((local / "summary.json").read_text())
    assert s["counts"] == {"success": 4, "failure": 4, "diverged": 0, "error": 0}
    assert s["rate"] == 0.5 and s["wilson95"] == pytest.approx(list(report.wilson(4, 8)))
    by = {lv["level"]: lv for lv in s["factors"]["impulse"]}
    assert by[0.0]["rate"] == 1.0 and by[30.0]["rate"] == 0.0 and by[0.0]["n"] == 4
    # failures keep their run folders; every run is repeatable from what the campaign recorded
    kept = sorted(p.name for p in (local / "runs").iterdir())
    assert kept == [f"run-{r['run']:06d}" for r in sorted(rows, key=lambda r: r["run"]) if r["status"] != "success"]
    assert (local / "runs" / kept[0] / "metrics.json").exists()


def test_a_recorded_run_repeats_alone_with_wbosc_run(local, tmp_path):
    row = next(r for r in table(local) if r["status"] == "failure")
    out = tmp_path / "again"
    r = cli("run", "--config", local / "configs" / f"run-{row['run']:06d}.toml", "--out", out, "--quiet",
            "--no-video")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    for k, v in row.items():
        if k in m and k not in VOLATILE:
            assert m[k] == v, k


def chromium_page(page: pathlib.Path, shot: pathlib.Path) -> str:
    """The page's DOM as headless Chromium builds it; its screenshot in `shot`."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.fail("chromium is not installed (make test installs Debian's chromium)")
    base = [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1150,2400"]
    dom = subprocess.run(base + ["--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0
    r = subprocess.run(base + [f"--screenshot={shot}", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and shot.stat().st_size > 10000
    return dom.stdout


def test_campaign_page_renders_in_headless_chromium(local, tmp_path):
    dom = chromium_page(local / "index.html", tmp_path / "page.png")
    assert 'id="rate"' in dom and "success rate: 50.0 %" in dom
    assert dom.count("<img") >= 2 and dom.count("wbosc run --config") == 4
    assert 'id="one-level"' not in dom  # every factor of this spec takes more than one value
    assert f"Written by wbosc {wbosc.__version__}" in dom


def test_campaign_files_read_back_as_the_spec_and_the_runs(local, spec_file):
    """campaign.toml and configs/run-N.toml (written by tomli-w) read back to what the spec says."""
    import tomllib

    spec = spec_mod.load(str(spec_file))
    assert tomllib.loads((local / "campaign.toml").read_text()) == spec.to_dict()
    assert spec_mod.load(str(local / "campaign.toml")).identity() == spec.identity()
    exp = spec.experiment
    for i in range(spec.runs):
        cfg = spec.run_config(i)
        assert tomllib.loads((local / "configs" / f"run-{i:06d}.toml").read_text()) == \
            exp.run_config_dict(exp.resolve(cfg), cfg.world or None), i


def test_the_summary_names_the_version_that_wrote_it_and_ran_the_runs(local):
    from wbosc.version import provenance

    s = json.loads((local / "summary.json").read_text())
    assert s["wbosc_version"] == wbosc.__version__ and s["wbosc_commit"] == provenance()["wbosc_commit"]
    assert s["runs_written_by"] == [provenance()]  # resumed by the same version: listed once
    assert json.loads((local / ".wbosc").read_text())["writers"] == [provenance()]


def test_one_level_factors_are_the_ones_that_take_a_single_value():
    spec = {"factors": {
        "a": {"key": "push.duration", "grid": [0.1]},
        "b": {"key": "push.impulse", "grid": [0.0, 30.0]},
        "c": {"key": "x", "distribution": "choice", "values": [1, 2], "weights": [1.0, 0.0]},
        "d": {"key": "y", "distribution": "choice", "values": [[1, 2], [1, 2]]},
        "e": {"key": "z", "distribution": "uniform", "low": 2.0, "high": 2.0},
        "f": {"key": "w", "distribution": "uniform", "low": 2.0, "high": 3.0},
        "g": {"key": "v", "distribution": "normal", "mean": 1.0, "std": 0.0},
        "h": {"key": "u", "distribution": "normal", "mean": 1.0, "std": 0.1},
        "i": {"key": "t", "distribution": "integers", "low": 3, "high": 3},
    }}
    assert report.one_level_factors(spec) == {"a": {"key": "push.duration", "value": 0.1},
                                              "c": {"key": "x", "value": 1}, "d": {"key": "y", "value": [1, 2]},
                                              "e": {"key": "z", "value": 2.0}, "g": {"key": "v", "value": 1.0},
                                              "i": {"key": "t", "value": 3}}


PUSH_SPEC = """
[campaign]
name = "pushes"
experiment = "balance"
variant = "realistic"
runs = 400
seed = 3
duration = 7.5

[factors.impulse]
key = "push.impulse"
distribution = "uniform"
low = 0.0
high = 10.0

[factors.direction]
key = "push.direction_deg"
distribution = "uniform"
low = 0.0
high = 360.0

[factors.push_duration]
key = "push.duration"
grid = [0.1]
"""


@pytest.fixture(scope="module")
def push_campaign(tmp_path_factory):
    """A push campaign folder whose table is made here (the report reads the table alone): 400
    pushes, falls only beyond an impulse boundary that depends on the direction (a few percent)."""
    from wbosc.campaign.runner import RESULTS
    from wbosc.rundir import write_marker
    from wbosc.version import provenance

    folder = tmp_path_factory.mktemp("push") / "c"
    folder.mkdir()
    spec_path = folder.parent / "pushes.toml"
    spec_path.write_text(PUSH_SPEC)
    spec = spec_mod.load(str(spec_path))
    (folder / "campaign.toml").write_text(spec.dumps())
    write_marker(folder, "campaign", name=spec.name, identity=spec.identity(), writers=[provenance()])
    rows = []
    for i in range(spec.runs):
        v = spec.values(i)
        fell = v["impulse"] > 9.3 + 0.7 * math.cos(math.radians(v["direction"]))
        rows.append({"run": i, "seed": 3 + i, **v, "steps": 20 - int(fell) * 10, "status": "failure" if fell else "success",
                     "success": not fell, "error": None, "wall_time_s": 1.0})
    (folder / RESULTS).write_text("".join(json.dumps(r) + "\n" for r in rows))
    r = cli("campaign", "report", folder)
    assert r.returncode == 0, r.stderr
    return folder, rows


@pytest.mark.slow
def test_the_push_campaign_page_lists_one_level_factors_and_shows_the_falls(push_campaign, tmp_path):
    import matplotlib.image

    folder, rows = push_campaign
    falls = sum(r["status"] == "failure" for r in rows)
    assert 0 < falls < 0.1 * len(rows)  # few falls among many recoveries: what the map must show
    s = json.loads((folder / "summary.json").read_text())
    assert s["one_level_factors"] == {"push_duration": {"key": "push.duration", "value": 0.1}}
    assert set(s["factors"]) == {"impulse", "direction", "push_duration"}  # the summary keeps every level
    # the success-rate figure has one panel per factor that takes more than one value: two, not three
    h = matplotlib.image.imread(folder / "plots" / "success_by_factor.png").shape[0]
    assert h == round(2 * 2.6 * 80)
    dom = chromium_page(folder / "index.html", tmp_path / "page.png")
    one = dom.split('id="one-level"', 1)[1].split("</table>", 1)[0]
    assert "push_duration" in one and "push.duration" in one and "0.1" in one
    levels = dom.split('id="levels"', 1)[1].split("</table>", 1)[0]
    assert "push_duration" not in levels and "impulse" in levels and "direction" in levels
    assert 'alt="push_recovery_map"' in dom and 'alt="success_by_factor"' in dom


def test_the_push_map_draws_the_falls_on_top_larger_and_in_a_contrasting_colour(push_campaign):
    from matplotlib.colors import to_rgb

    folder, rows = push_campaign
    s = json.loads((folder / "summary.json").read_text())
    fig = report.push_map_figure(s["push_recovery"], rows)
    try:
        ax = fig.axes[0]
        by_label = {c.get_label(): c for c in ax.collections}
        ok, fell = by_label["recovered"], by_label["fell"]
        (boundary,) = [ln for ln in ax.lines if ln.get_label().startswith("recovery boundary")]
        assert len(fell.get_offsets()) == sum(r["status"] == "failure" for r in rows)
        assert len(ok.get_offsets()) == sum(r["status"] == "success" for r in rows)
        assert fell.get_zorder() > boundary.get_zorder() > ok.get_zorder()  # the falls on top of everything
        assert fell.get_sizes().min() >= 4 * ok.get_sizes().max()  # markers twice as wide or more
        a, b = to_rgb(tuple(fell.get_facecolor()[0])), to_rgb(tuple(ok.get_facecolor()[0]))
        assert sum((x - y) ** 2 for x, y in zip(a, b)) ** 0.5 > 0.6  # far apart in colour
        assert fell.get_alpha() == 1.0 and ok.get_alpha() < 1.0
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_report_regenerates_the_same_summary_from_the_table(local, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(local, copy)
    for name in ("summary.json", "index.html", "results.csv"):
        (copy / name).unlink()
    r = cli("campaign", "report", copy)
    assert r.returncode == 0, r.stderr
    assert json.loads((copy / "summary.json").read_text()) == json.loads((local / "summary.json").read_text())
    assert (copy / "index.html").exists()


def _wait_rows(folder, n, proc, timeout=240):
    t0 = time.time()
    while time.time() - t0 < timeout:
        p = folder / "results.jsonl"
        if p.exists() and len(p.read_text().splitlines()) >= n:
            return
        assert proc.poll() is None, "the campaign ended before it was interrupted"
        time.sleep(0.05)
    raise AssertionError("the campaign wrote no results")


def _descendants(pid):
    kids = {}
    for d in pathlib.Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for c in kids.get(p, []):
            out.append(c)
            todo.append(c)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigint", "sigkill"])
def test_interrupted_campaign_finishes_only_what_is_missing(local, spec_file, tmp_path, how):
    out = tmp_path / "c"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as f:  # a file, not a pipe: orphaned workers of a killed campaign may hold it open
        proc = subprocess.Popen([sys.executable, "-m", "wbosc.cli", "campaign", "run", spec_file, "--out", out,
                                 "--jobs", "1", "--quiet"], stdout=subprocess.DEVNULL, stderr=f,
                                # Ctrl-C as at a terminal, also when the harness runs without job control
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        _wait_rows(out, 2, proc)
        helpers = _descendants(proc.pid)
        proc.send_signal(signal.SIGINT if how == "sigint" else signal.SIGKILL)
        proc.wait(timeout=60)
    t0 = time.time()  # its worker processes end with it, even when it was killed
    while any(pathlib.Path(f"/proc/{p}").exists() for p in helpers) and time.time() - t0 < 30:
        time.sleep(0.1)
    assert not any(pathlib.Path(f"/proc/{p}").exists() for p in helpers)
    if how == "sigint":
        assert proc.returncode == 130 and "Traceback" not in log.read_text()
    part = table(out)
    assert 2 <= len(part) < 8
    r = cli("campaign", "run", spec_file, "--out", out, "--jobs", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 8 and len({json.loads(x)["run"] for x in lines}) == 8  # no run twice
    assert stable(table(out)) == stable(table(local))
    assert stable(part) == {k: v for k, v in stable(table(local)).items() if k in stable(part)}  # kept as they were


@pytest.mark.slow
def test_a_killed_worker_takes_only_its_own_run(local, spec_file, tmp_path):
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "wbosc.cli", "campaign", "run", spec_file, "--out", out,
                             "--jobs", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_rows(out, 1, proc)
    # the campaign's workers are the grandchildren (forks of the forkserver child)
    kids = [p for p in _descendants(proc.pid) if p not in _children(proc.pid)]
    assert kids, "no worker processes found"
    os.kill(kids[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    rows = table(out)
    errors = [r for r in rows if r["status"] == "error"]
    assert len(rows) == 8 and len(errors) <= 1
    # an errored run makes the campaign incomplete: exit 3 and the retry on the last line
    assert proc.returncode == (3 if errors else 0), err
    if errors:
        assert err.strip().splitlines()[-1].endswith("run the same command again to retry the errors and the missing runs")
    assert all("worker process died" in r["error"] and "SIGKILL" in r["error"] for r in errors)
    ok = {k: v for k, v in stable(rows).items() if v["status"] != "error"}
    assert ok == {k: v for k, v in stable(table(local)).items() if k in ok}
    r = cli("campaign", "run", spec_file, "--out", out, "--quiet")  # retries the error, nothing else
    assert r.returncode == 0, r.stderr
    assert stable(table(out)) == stable(table(local))
    assert len((out / "results.jsonl").read_text().splitlines()) == 8


def _children(pid):
    return [p for p in _descendants(pid) if int((pathlib.Path("/proc") / str(p) / "stat").read_text()
                                                .rsplit(")", 1)[1].split()[1]) == pid]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def ray_cluster(tmp_path):
    """A Ray head on the loopback interface only, stopped after the test (shared/ray-loopback.md)."""
    ray_bin = pathlib.Path(sys.executable).parent / "ray"
    # token authentication (Ray >= 2.60) with this test's own token: nothing read from or written
    # to ~/.ray, so the test does not depend on what an earlier Ray session left there
    env = dict(os.environ, RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0", RAY_AUTH_MODE="token",
               RAY_AUTH_TOKEN=secrets.token_hex(32))
    port = _free_port()
    start = subprocess.run([ray_bin, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                            "--include-dashboard=false", "--num-cpus=2", "--disable-usage-stats"],
                           capture_output=True, text=True, env=env, timeout=180)
    try:
        assert start.returncode == 0, start.stderr
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([ray_bin, "stop", "--force"], capture_output=True, env=env, timeout=120)


@pytest.mark.slow
def test_the_same_campaign_on_a_ray_cluster_gives_identical_runs(local, spec_file, tmp_path, ray_cluster):
    address, env = ray_cluster
    out = tmp_path / "ray"
    r = cli("campaign", "run", spec_file, "--out", out, "--ray", address, "--quiet", env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert stable(table(out)) == stable(table(local))


BAD = [
    ("[campaign]\nexperiment = 'balance'\nruns = 2\nspeed = 3\n", "unknown key 'speed' in [campaign]"),
    ("[campaign]\nexperiment = 'levitate'\nruns = 2\n", "unknown experiment 'levitate'"),
    ("[campaign]\nexperiment = 'balance'\nruns = 0\n", "runs must be a positive integer"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'latency.nonsense'\ngrid = [1.0]\n",
     "unknown configuration key 'latency.nonsense'"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'push.impulse'\ndistribution = 'uniform'\n"
     "low = -1.0\nhigh = 2.0\n", "push.impulse must be >= 0"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'physics.friction'\ndistribution = 'uniform'\n"
     "low = 2.0\nhigh = 1.0\n", "low (2.0) is greater than high (1.0)"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'physics.friction'\ngrid = []\n",
     "grid must be a non-empty list"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'physics.friction'\ngrid = [1.0]\nstep = 2\n",
     "unknown field 'step'"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'latency.link_delay'\n"
     "distribution = 'uniform'\nlow = -0.1\nhigh = 0.0\n", "latency.link_delay must be >= 0"),
    ("[campaign]\nexperiment = 'balance'\nruns = 2\n[factors.x]\nkey = 'physics.friction'\n"
     "distribution = 'gamma'\nlow = 0.0\nhigh = 1.0\n", "unknown distribution 'gamma'"),
    ("[campaign]\nexperiment = 'wedge'\nruns = 2\n[factors.x]\nkey = 'push.impulse'\ngrid = [1.0]\n",
     "takes no pushes"),
    ("[campaign\nexperiment = 'balance'\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, words", BAD)
def test_bad_specs_exit_2_with_one_line_and_no_folder(tmp_path, text, words):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    for cmd in (["campaign", "show", spec], ["campaign", "run", spec, "--out", out]):
        r = cli(*cmd)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not out.exists()


def test_an_unanswered_ray_address_and_foreign_folders_are_refused(local, spec_file, tmp_path):
    out = tmp_path / "out"
    r = cli("campaign", "run", spec_file, "--out", out, "--ray", f"127.0.0.1:{_free_port()}")
    assert r.returncode == 2 and "no Ray cluster answers at 127.0.0.1:" in r.stderr and not out.exists()
    # a campaign folder of another spec is never mixed into
    other = tmp_path / "other.toml"
    other.write_text(SPEC.replace("seed = 7", "seed = 9"))
    before = {p.name: p.stat().st_mtime_ns for p in local.iterdir()}
    r = cli("campaign", "run", other, "--out", local)
    assert r.returncode == 2 and "holds a different campaign" in r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in local.iterdir()} == before
    # a user's folder is never written into
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    r = cli("campaign", "run", spec_file, "--out", mine)
    assert r.returncode == 2 and "refusing to write into it" in r.stderr
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_builtin_specs_are_valid_and_listed():
    r = cli("campaign", "list")
    assert r.returncode == 0
    for name in ("push-envelope", "terrain", "long-balance", "model-error", "wedge-torque-error", "terrain-stairs",
                 "terrain-slope", "terrain-rough", "terrain-slippery", "encoder-fault", "push-5", "push-left"):
        assert name in r.stdout
        s = spec_mod.load(name)
        assert s.runs >= 20 and s.dumps()
    wedge = spec_mod.load("wedge-torque-error")
    cfg = wedge.run_config(7)  # a scaled torque loop: every stance Kp and Ki x the factor
    v = wedge.values(7)
    assert cfg.variant == v["variant"] and cfg.world["torque_control"]["stance_kp"][1] == pytest.approx(43.0 * v["loop_gain"])


def test_a_folder_named_like_a_builtin_does_not_hide_it(tmp_path, monkeypatch):
    """`wbosc campaign run push-5` in a folder holding a campaign folder `push-5` (the natural
    --out) runs the built-in; a spec file of that name still wins."""
    from wbosc.campaign import spec as spec_mod

    monkeypatch.chdir(tmp_path)
    (tmp_path / "push-5").mkdir()
    assert spec_mod.locate("push-5") == spec_mod.builtin_specs()["push-5"]
    (tmp_path / "mine").mkdir()
    assert spec_mod.locate("mine") == pathlib.Path("mine")  # not a built-in: the path, refused later as a folder
    (tmp_path / "push-8").write_text("[campaign]\nexperiment = \"balance\"\nruns = 1\n")
    assert spec_mod.locate("push-8") == pathlib.Path("push-8")
