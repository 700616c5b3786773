"""One campaign run, as executed by a worker process (local pool or Ray): no output but its row,
and its run folder when the campaign keeps it."""
from __future__ import annotations

import math
import pathlib
import time

VOLATILE = ("real_time_factor", "time_share_physics", "time_share_robot", "time_share_logging", "wall_time_s",
            "cpu_time_s")
_SPECS: dict = {}


def _spec(spec_dict: dict):
    from .spec import Spec

    key = repr(spec_dict)
    if key not in _SPECS:
        _SPECS.clear()
        _SPECS[key] = Spec.from_dict(spec_dict)
    return _SPECS[key]


def _cell(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_cell(x) for x in v]
    return v


def status_of(metrics: dict, success: bool) -> str:
    if metrics.get("diverged"):
        return "diverged"
    return "success" if success else "failure"


def run_one(spec_dict: dict, index: int, folder: str | None = None, keep: str | None = None,
            video: bool = False) -> dict:
    """Run `index` of the campaign: its results row (never raises for a failed run)."""
    from .. import experiments
    from ..errors import InputError
    from ..rundir import finite_json

    t0, c0 = time.perf_counter(), time.process_time()
    spec = _spec(spec_dict)
    values = spec.values(index)
    cfg = spec.run_config(index, values)
    row = {"run": index, "seed": cfg.seed, **{k: _cell(v) for k, v in values.items()}}
    try:
        cfg, outcome = experiments.execute(cfg, quiet=True)
        metrics = finite_json(outcome.metrics)
        success = spec.success_of(metrics)
        status = status_of(metrics, success)
        if folder and (keep == "all" or (keep == "failures" and status != "success")):
            experiments.write(pathlib.Path(folder) / "runs" / f"run-{index:06d}", cfg, outcome, video=video)
        for k, v in metrics.items():
            if k in ("success", "seed"):
                continue
            row[f"metric.{k}" if k in row else k] = v
        row.update(status=status, success=success, error=None)
    except InputError as e:
        row.update(status="error", success=None, error=f"invalid run: {e}")
    except Exception as e:  # a bug or a crash inside the run: recorded, never a robot fall
        row.update(status="error", success=None, error=f"{type(e).__name__}: {' '.join(str(e).split())}"[:500])
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0  # the worker's CPU time: wall minus waiting for a core
    return row


def warm() -> int:
    """Parse the model files once in a new worker (what every run's first call would pay)."""
    import os

    from .. import robots

    info = robots.load(None)
    info.led_pattern()
    return os.getpid()


def init_worker(campaign_pid: int | None = None) -> None:
    """Workers leave Ctrl-C to the campaign process, which stops them and records nothing
    half-done; and a worker ends when the campaign process is gone (even killed with SIGKILL),
    instead of waiting forever on a queue nobody writes to."""
    import os
    import select
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if campaign_pid is None:
        return
    try:
        pidfd = os.pidfd_open(campaign_pid)
    except (AttributeError, OSError):
        return

    def watch():
        select.select([pidfd], [], [])  # readable once the campaign process has exited
        os._exit(1)

    threading.Thread(target=watch, name="campaign-watch", daemon=True).start()
