import json
import subprocess
import sys

import pytest


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "wbosc.cli", *args], capture_output=True, text=True)


def test_help():
    r = run_cli("--help")
    assert r.returncode == 0 and "info" in r.stdout and "bench" in r.stdout and "run" in r.stdout


def test_info_hume():
    r = run_cli("info")
    assert r.returncode == 0
    assert "nq=13 nv=12" in r.stdout and "23.3522 kg" in r.stdout and "lfoot" in r.stdout


def test_bench_json(tmp_path):
    path = tmp_path / "b.json"
    r = run_cli("bench", "--samples", "50", "--loop-duration", "0.2", "--campaign-runs", "2", "--campaign-repeats",
                "1", "--campaign-duration", "0.5", "--no-ray", "--walking-ticks", "0", "--throughput-runs", "0",
                "--json", str(path))
    assert r.returncode == 0, r.stderr
    records = json.loads(path.read_text())
    campaign = [rec for rec in records if rec["name"].startswith("campaign.")]
    assert [rec["name"] for rec in campaign] == ["campaign.local"]
    c = campaign[0]
    assert 0 < c["parallel_efficiency"] and c["jobs"] >= 1 and c["repeats"] == 1
    # the efficiency factors exactly into the machine's own scaling and the pool's cost
    assert c["machine_scaling"] * c["pool_vs_plain"] == pytest.approx(c["parallel_efficiency"])
    assert 0 < c["pool_utilisation"] <= 1.05 and c["cpu_inflation"] > 0
    records = [rec for rec in records if not rec["name"].startswith("campaign.")]
    names = {rec["name"] for rec in records}
    assert {"model.update", "model.update.python", "model.update.mass_matrix"} <= names
    loops = {rec["name"]: rec for rec in records if "real_time_factor" in rec}
    assert set(loops) == {"loop.stand", "loop.physics_only", "loop.balance"}
    assert all(rec["real_time_factor"] > 0 for rec in loops.values())
    # the balance loop's wall time by the world's own timing: physics and robot software, both there
    bal = loops["loop.balance"]
    assert 0 < bal["share_physics"] < 1 and 0 < bal["share_robot_software"] < 1
    assert bal["share_physics"] + bal["share_robot_software"] + bal["share_logging"] <= 1.0
    assert {"wbosc.tick.dual", "wbosc.tick.single", "dynamics.floor.dual"} <= names
    # the internal-force methods side by side; method 2's QP solves at its state (no fallback timed)
    assert {f"wbosc.controller.dual.internal_force_{m}" for m in ("user", "statics", "qp")} <= names
    qp = next(rec for rec in records if rec["name"] == "wbosc.controller.dual.internal_force_qp")
    assert qp["qp_status"] == "optimal" and qp["qp_iterations"] >= 0
    # the QP controller beside WBOSC, both solvers, with its iterations and size
    qpc = {rec["name"]: rec for rec in records if rec["name"].startswith("qp.")}
    assert set(qpc) == {f"qp.{p}.{s}.{solver}" for p in ("tick", "controller") for s in ("dual", "single")
                        for solver in ("eiquadprog", "proxsuite")}
    assert all(r["qp_status"] == "optimal" and r["ratio_to_wbosc"] > 0 for r in qpc.values())
    assert qpc["qp.tick.dual.eiquadprog"]["qp_variables"] == 18 and qpc["qp.tick.dual.eiquadprog"]["qp_equalities"] == 12
    # the scaling record: the DoF, contact and level sweeps, each against its own model's floor
    scaling = [rec for rec in records if rec["name"].startswith("scaling.") and rec["name"] != "scaling.fit"]
    assert sorted(r["nv"] for r in scaling if r["sweep"] == "dof") == [12, 15, 18, 22, 26, 30]
    assert [r["contacts"] for r in scaling if r["sweep"] == "contacts"] == [1, 2, 4]
    assert [r["levels"] for r in scaling if r["sweep"] == "levels"] == [1, 2, 3, 4, 5, 6]
    assert all(r["ratio_to_floor"] > 1 and r["level_ranks"] == r["task_dims"] for r in scaling)
    fit = next(rec for rec in records if rec["name"] == "scaling.fit")
    assert {"tick_power_of_dof", "floor_power_of_dof", "tick_us_per_contact", "tick_us_per_level"} <= set(fit)
    for rec in records:
        if "real_time_factor" in rec or rec["name"] == "scaling.fit":
            continue
        assert set(rec) >= {"name", "median_us", "p95_us", "max_us", "build_type"}
        assert 0 < rec["median_us"] <= rec["p95_us"] <= rec["max_us"]
    r = run_cli("bench", "--walking-ticks", "-1")
    assert r.returncode == 2 and "--walking-ticks must be >= 0" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("bench", "--throughput-runs", "-1")
    assert r.returncode == 2 and "--throughput-runs must be >= 0" in r.stderr and "Traceback" not in r.stderr


def test_walking_tick_worst_case_record():
    from wbosc import bench

    records = bench.bench_walking_ticks(900)
    # the worst case of the walking tick: every scenario, its tails, and a replay that did the
    # same work tick for tick (the closed loop is deterministic)
    walking = {rec["name"]: rec for rec in records if rec["name"].startswith("walking.tick.")}
    assert set(walking) == {"walking.tick.flat", "walking.tick.push", "walking.tick.terrain", "walking.tick.qp_push"}
    for rec in walking.values():
        assert rec["samples"] >= 900 and rec["replay_identical"]
        assert rec["median_us"] <= rec["p99_us"] <= rec["p99_9_us"] <= rec["max_us"]
        assert rec["max_over_servo_period"] == pytest.approx(rec["max_us"] * 1500e-6)
        assert rec["own"]["max_us"] <= rec["max_us"] and sum(rec["outliers_above_p99_9"].values()) >= 1
    assert "walking.tick.terrain" in bench.format_table(records)


def test_campaign_throughput_record():
    """Runs per core-hour of push-5 and terrain: one short run of each, its overhead the run's wall
    minus its own simulation's wall."""
    from wbosc import bench

    recs = {r["name"]: r for r in bench.bench_campaign_throughput(1, duration=0.4)}
    assert set(recs) == {"campaign.throughput.push-5", "campaign.throughput.terrain"}
    for r in recs.values():
        assert r["run_duration_s"] == pytest.approx(0.4, abs=1e-6)
        assert r["runs_per_core_hour"] == pytest.approx(3600 / r["cpu_per_run_s"])
        assert 0 < r["simulation_wall_per_run_s"] < r["wall_per_run_s"]
        assert r["overhead_per_run_s"] == pytest.approx(r["wall_per_run_s"] - r["simulation_wall_per_run_s"])
    assert "campaign.throughput.terrain" in bench.format_table(list(recs.values()))


def test_bench_rejects_a_missing_tsid_program(tmp_path):
    r = run_cli("bench", "--samples", "50", "--tsid", str(tmp_path / "nope"), "--json", str(tmp_path / "b.json"))
    assert r.returncode == 2 and "--tsid" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "b.json").exists()


def test_bench_reports_a_failing_tsid_program_in_one_line(tmp_path):
    prog = tmp_path / "fake_tsid"
    prog.write_text("#!/bin/sh\necho 'libtsid.so: cannot open shared object file' >&2\nexit 127\n")
    prog.chmod(0o755)
    r = run_cli("bench", "--samples", "50", "--loop-duration", "0.2", "--tsid", str(prog), "--json", str(tmp_path / "b.json"))
    assert r.returncode == 2 and "TSID benchmark program failed (exit 127)" in r.stderr and "libtsid.so" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "b.json").exists()
