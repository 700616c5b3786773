"""Progress on long runs (tqdm on stderr): simulated time, real-time factor and steps."""
from __future__ import annotations

import time


def run_with_progress(sim, duration: float, quiet: bool = True, steps=None, chunk: float = 1.0) -> None:
    """Run `duration` seconds in chunks, with a progress bar unless quiet (or the run is short).
    Chunks also when quiet: the C++ loop holds the interpreter, so Ctrl-C takes effect between chunks."""
    if quiet or duration <= 2 * chunk:
        done = 0.0
        while done < duration - 1e-9 and not (sim.fell or sim.diverged):
            step = min(chunk, duration - done)
            sim.run(step)
            done += step
        return
    from tqdm import tqdm

    t0, done = time.perf_counter(), 0.0
    with tqdm(total=round(duration, 3), unit="s", unit_scale=False, desc="simulated", leave=True,
              bar_format="{desc} {n:.1f}/{total:.1f} s |{bar:30}| {elapsed}<{remaining} {postfix}") as bar:
        while done < duration - 1e-9 and not (sim.fell or sim.diverged):
            step = min(chunk, duration - done)
            sim.run(step)
            done += step
            post = {"real time": f"{done / max(time.perf_counter() - t0, 1e-9):.1f}x"}
            if steps:
                post["steps"] = steps()
            bar.set_postfix(post, refresh=False)
            bar.update(step)
