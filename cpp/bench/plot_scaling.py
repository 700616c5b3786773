#!/usr/bin/env python3
"""Plot the scaling records of a `wbosc bench --json FILE` run (bench.plot_scaling): tick,
controller and dynamics floor against the DoF, the contacts and the priority levels.

    .venv/bin/python cpp/bench/plot_scaling.py runs/bench/bench.json docs/images/scaling.png
"""
import json
import sys

from wbosc import bench


def main(argv: list[str]) -> int:
    if len(argv) != 3 or not argv[2].endswith(".png"):
        print("usage: plot_scaling.py BENCH_JSON OUT.png", file=sys.stderr)
        return 2
    try:
        records = json.loads(open(argv[1]).read())
    except (OSError, ValueError) as e:
        print(f"plot_scaling.py: cannot read '{argv[1]}': {e}", file=sys.stderr)
        return 2
    if not any(r.get("name", "").startswith("scaling.") for r in records if isinstance(r, dict)):
        print(f"plot_scaling.py: '{argv[1]}' has no scaling records (wbosc bench writes them)", file=sys.stderr)
        return 2
    bench.plot_scaling(records, argv[2])
    print(f"wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
