"""`wbosc campaign compare`: two campaigns of one spec paired run by run (the exact McNemar test,
per-sector rates, the discordant runs named), and folders that are not paired refused (exit 2)."""
import json
import shutil
import subprocess
import sys

import pytest

from wbosc.campaign import compare

SPEC = """
[campaign]
name = "pair"
experiment = "balance"
variant = "realistic"
runs = 6
seed = 3
duration = 1.2

[factors.impulse]
key = "push.impulse"
grid = [30.0]

[factors.direction]
key = "push.direction_deg"
grid = [10.0, 70.0, 130.0, 190.0, 250.0, 310.0]

[factors.push_start]
key = "push.start"
grid = [0.5]
"""


def cli(*args):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *map(str, args)], capture_output=True, text=True)


def rewrite(folder, change):
    """Rewrite a campaign folder's results.jsonl through change(row) (a test's hand-made outcome)."""
    path = folder / "results.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    path.write_text("".join(json.dumps(change(r)) + "\n" for r in rows))


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    (root / "pair.toml").write_text(SPEC)
    r = cli("campaign", "run", root / "pair.toml", "--out", root / "a", "--jobs", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    return root


def test_exact_mcnemar_against_hand_computed_values():
    assert compare.mcnemar_exact(0, 6) == pytest.approx(2 / 64)
    assert compare.mcnemar_exact(1, 6) == pytest.approx(2 * (1 + 7) / 128)
    assert compare.mcnemar_exact(6, 1) == compare.mcnemar_exact(1, 6)
    assert compare.mcnemar_exact(3, 3) == 1.0 and compare.mcnemar_exact(0, 0) == 1.0


def test_paired_runs_discordant_pairs_and_sectors(folders):
    """Outcomes written by hand into copies of one real campaign folder: a fails run 1, b run 0;
    every other run succeeds in both."""
    a, b = folders / "a2", folders / "b"
    for folder, failed in ((a, 1), (b, 0)):
        shutil.copytree(folders / "a", folder)
        rewrite(folder, lambda r, f=failed: {**r, "status": "failure" if r["run"] == f else "success",
                                             "success": r["run"] != f})
    c = compare.compare(a, b)
    rows = {json.loads(line)["run"]: json.loads(line) for line in (a / "results.jsonl").read_text().splitlines()}
    assert c["pairs"] == 6 and c["left_out"] == 0
    assert c["success"][0]["successes"] == 5 and c["success"][1]["successes"] == 5
    assert c["only_a_succeeded"] == [0] and c["only_b_succeeded"] == [1]
    assert c["mcnemar_p"] == 1.0
    # the sectors partition the runs by direction; the smallest fall is the smallest felling impulse there
    assert [s["success"][0]["n"] for s in c["sectors"]] == [1] * 6  # one run in each 60° sector
    sector_of_1 = next(s for s in c["sectors"] if s["bin"][0] <= rows[1]["direction"] < s["bin"][1])
    assert sector_of_1["smallest_fall_a"] == 30.0 and sector_of_1["smallest_fall_b"] is None
    assert sector_of_1["only_b_succeeded"] == 1
    # the command prints the table and writes the JSON; it will not overwrite a file it did not write
    out = folders / "cmp.json"
    r = cli("campaign", "compare", a, b, "--json", out)
    assert r.returncode == 0, r.stderr
    assert "| success (95 % interval) |" in r.stdout and "runs 0" in r.stdout
    assert json.loads(out.read_text())["only_b_succeeded"] == [1]
    assert cli("campaign", "compare", a, b, "--json", out).returncode == 0  # its own file: replaced
    foreign = folders / "notes.json"
    foreign.write_text('{"mine": true}\n')
    r = cli("campaign", "compare", a, b, "--json", foreign)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert foreign.read_text() == '{"mine": true}\n'


def test_folders_that_are_not_paired_are_refused(folders):
    a, d = folders / "a", folders / "d"
    shutil.copytree(a, d)
    rewrite(d, lambda r: {**r, "direction": r["direction"] + 1.0} if r["run"] == 2 else r)
    r = cli("campaign", "compare", a, d)
    assert r.returncode == 2 and "not paired: run 2 has direction" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = cli("campaign", "compare", a, folders)
    assert r.returncode == 2 and "is not a campaign folder" in r.stderr
