"""Progress on long runs: simulated time, real-time factor and steps, on one stderr line."""
from __future__ import annotations

import sys
import time


def run_with_progress(sim, duration: float, quiet: bool = True, steps=None, chunk: float = 1.0) -> None:
    """Run `duration` seconds in chunks; print progress unless quiet (or not a terminal-like run)."""
    if quiet or duration <= 2 * chunk:
        sim.run(duration)
        return
    t0, done = time.perf_counter(), 0.0
    while done < duration - 1e-9 and not sim.fell:
        step = min(chunk, duration - done)
        sim.run(step)
        done += step
        wall = time.perf_counter() - t0
        extra = f"  steps {steps()}" if steps else ""
        bar = "#" * int(30 * done / duration)
        print(f"\r[{bar:<30s}] {done:6.1f}/{duration:.1f} s sim  {done / max(wall, 1e-9):5.1f}x real time{extra}",
              end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
