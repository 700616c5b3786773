"""Output that never destroys what wbosc did not write: run folders, reports, benchmark files."""
import json
import math
import signal
import subprocess
import sys
import time

from wbosc.rundir import MARKER, metrics_json


def cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *map(str, args)], capture_output=True, text=True, **kw)


def snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(r, words):
    lines = r.stderr.strip().splitlines()
    return r.returncode == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr


def test_a_users_folder_is_refused_and_left_untouched(tmp_path):
    mine = tmp_path / "analysis"
    (mine / "sub").mkdir(parents=True)
    (mine / "notes.txt").write_text("three weeks of notes")
    (mine / "sub" / "data.csv").write_text("1,2,3\n")
    before = snapshot(mine)
    r = cli("run", "drop", "--duration", "0.05", "--out", mine)
    assert one_error_line(r, "refusing to write into it"), r.stderr
    assert snapshot(mine) == before
    for args in (["report", mine], ["campaign", "run", "terrain", "--runs", "1", "--out", mine]):
        r = cli(*args)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert snapshot(mine) == before


def test_out_naming_a_file_is_refused_and_the_file_untouched(tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("keep me")
    r = cli("run", "drop", "--duration", "0.05", "--out", f)
    assert one_error_line(r, "is not a folder"), r.stderr
    assert f.read_text() == "keep me"


def test_empty_and_own_folders_are_written_and_replaced(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    assert cli("run", "drop", "--duration", "0.05", "--seed", "1", "--out", out).returncode == 0
    assert (out / MARKER).exists() and (out / "metrics.json").exists()
    first = json.loads((out / "metrics.json").read_text())
    assert cli("run", "drop", "--duration", "0.1", "--seed", "2", "--out", out).returncode == 0
    second = json.loads((out / "metrics.json").read_text())
    assert first["seed"] == 1 and second["seed"] == 2 and second["duration_s"] == 0.1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary or lock left behind


def _start(args, tmp_path, name):
    err = open(tmp_path / f"{name}.err", "w")
    # Ctrl-C as at a terminal: a harness started in the background (no job control) hands its
    # children SIGINT ignored, and Python then never raises KeyboardInterrupt
    return subprocess.Popen([sys.executable, "-m", "wbosc.cli", *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=err, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)), \
        tmp_path / f"{name}.err"


def _wait_for_temporary(parent, out, proc, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if any(p.name == f".{out.name}.wbosc-lock" for p in parent.iterdir()):
            return
        assert proc.poll() is None
        time.sleep(0.02)
    raise AssertionError("the run never started")


def test_ctrl_c_exits_130_and_keeps_the_previous_folder(tmp_path):
    out = tmp_path / "stand"
    assert cli("run", "drop", "--duration", "0.05", "--out", out).returncode == 0
    before = snapshot(out)
    proc, err = _start(["run", "stand", "--duration", "30", "--no-video", "--quiet", "--out", out], tmp_path, "a")
    _wait_for_temporary(tmp_path, out, proc)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    assert "Traceback" not in err.read_text()
    assert snapshot(out) == before  # the previous run folder, intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.err", "stand"]  # no partial folder


def test_two_runs_into_one_folder_one_finishes_the_other_refuses(tmp_path):
    out = tmp_path / "run"
    proc, err = _start(["run", "stand", "--duration", "1.5", "--no-video", "--quiet", "--out", out], tmp_path, "a")
    _wait_for_temporary(tmp_path, out, proc)
    r = cli("run", "drop", "--duration", "0.05", "--out", out)
    assert one_error_line(r, "another wbosc process is writing"), r.stderr
    assert proc.wait(timeout=300) == 0, err.read_text()
    assert json.loads((out / "metrics.json").read_text())["experiment"] == "stand"


def test_report_writes_only_into_run_folders(tmp_path):
    out = tmp_path / "run"
    assert cli("run", "drop", "--duration", "0.05", "--out", out).returncode == 0
    (out / MARKER).unlink()  # a run folder of a wbosc before the marker: still recognisably ours
    assert cli("report", out).returncode == 0
    (out / "notes.txt").write_text("mine")  # a user's file in it: no longer only what wbosc writes
    before = snapshot(out)
    r = cli("report", out)
    assert one_error_line(r, "not a run folder wbosc wrote"), r.stderr
    assert snapshot(out) == before


def test_bench_json_never_overwrites_a_users_file(tmp_path):
    f = tmp_path / "b.json"
    f.write_text('{"my": "data"}')
    r = cli("bench", "--samples", "50", "--json", f)
    assert one_error_line(r, "is not a benchmark file wbosc wrote"), r.stderr
    assert f.read_text() == '{"my": "data"}'


def test_metrics_json_has_no_nan_or_infinity():
    text = metrics_json({"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}, "e": 1.5})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}, "e": 1.5}
    assert "NaN" not in text and "Infinity" not in text
