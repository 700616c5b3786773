"""A short push campaign as a regression test: the realistic stepping robot recovers from 0.1 s
pushes of up to 3.3 N s in any direction at any time of the step. The 1000-run push-envelope
campaign measured 100 % recovery there (333 runs, 95 % interval 97.8-100 %, docs/experiments.md),
so at least 28 of 30 must recover: a true rate of 99 % fails this with P ≈ 0.004, a regression
to 85 % passes it with P ≈ 0.18. The runs are drawn by the campaign seed, not chosen."""
import json
import subprocess
import sys

SPEC = """
[campaign]
name = "push-regression"
experiment = "balance"
variant = "realistic"
runs = 30
seed = 11
duration = 5.5

[factors.impulse]
key = "push.impulse"
distribution = "uniform"
low = 0.0
high = 3.3

[factors.direction]
key = "push.direction_deg"
distribution = "uniform"
low = 0.0
high = 360.0

[factors.push_start]
key = "push.start"
distribution = "uniform"
low = 2.0
high = 2.354

[factors.push_duration]
key = "push.duration"
grid = [0.1]
"""


def test_pushes_below_3_3_newton_seconds_are_recovered(tmp_path):
    spec = tmp_path / "push.toml"
    spec.write_text(SPEC)
    out = tmp_path / "campaign"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "campaign", "run", str(spec), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 30 and all(row["status"] in ("success", "failure") for row in rows)
    recovered = sum(row["status"] == "success" for row in rows)
    failed = [(round(row["impulse"], 2), round(row["direction"]), round(row["push_start"], 3))
              for row in rows if row["status"] != "success"]
    assert recovered >= 28, failed
