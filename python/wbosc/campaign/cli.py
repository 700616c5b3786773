"""``wbosc campaign list | show | run | report``."""
from __future__ import annotations

import argparse
import pathlib
import sys

from ..errors import EXIT_INCOMPLETE


def _cmd_list(args) -> int:
    import tomllib

    from .spec import builtin_specs

    for name, path in builtin_specs().items():
        c = tomllib.loads(path.read_text()).get("campaign", {})
        print(f"{name:20s} {c.get('experiment', '?'):8s} {c.get('runs', '?'):>6} runs  {c.get('description', '')}")
    return 0


def _overrides(args) -> dict:
    out = {}
    if getattr(args, "runs", None) is not None:
        out["runs"] = args.runs
    return out


def _cmd_show(args) -> int:
    from . import spec as spec_mod

    spec = spec_mod.load(args.spec, _overrides(args), args.set, args.param)
    print(spec.dumps(), end="")
    if args.run is not None:
        from ..config import dumps

        if not 0 <= args.run < spec.runs:
            from ..errors import InputError

            raise InputError(f"--run must be in [0, {spec.runs - 1}], got {args.run}")
        cfg = spec.run_config(args.run)
        print(f"\n# run {args.run}: {spec.values(args.run)}\n" +
              dumps(spec.experiment.run_config_dict(spec.experiment.resolve(cfg), cfg.world or None)), end="")
    return 0


def _cmd_run(args) -> int:
    from . import runner, spec as spec_mod

    spec = spec_mod.load(args.spec, _overrides(args), args.set, args.param)
    summary = runner.run(spec, pathlib.Path(args.out), jobs=args.jobs, ray=args.ray, keep=args.keep,
                         video=args.video, quiet=args.quiet)
    c = summary["counts"]
    if summary["rate"] is not None:
        lo, hi = summary["wilson95"]
        print(f"{spec.name}: success {100 * summary['rate']:.1f} % ({summary['successes']}/{summary['judged']}), "
              f"95 % interval {100 * lo:.1f}-{100 * hi:.1f} %; diverged {c['diverged']}, errors {c['error']}")
    print(f"campaign folder: {pathlib.Path(args.out).resolve()}")
    print(f"report: {(pathlib.Path(args.out) / 'index.html').resolve()}")
    incomplete = outcome_line(summary)
    if incomplete:
        print(f"wbosc: {incomplete}", file=sys.stderr)
        return EXIT_INCOMPLETE
    return 0


def outcome_line(summary: dict) -> str | None:
    """None when every planned run has a result (a success or a failure), else one line saying
    what is missing and how to retry (the exit status is then EXIT_INCOMPLETE)."""
    c = summary["counts"]
    missing = summary["runs_planned"] - summary["runs_recorded"]
    if not (c["error"] or c["diverged"] or missing > 0):
        return None
    parts = []
    if c["error"]:
        parts.append(f"{c['error']} ended in an error (errors.jsonl has the messages)")
    if c["diverged"]:
        parts.append(f"{c['diverged']} diverged (the physics blew up; rerunning repeats them)")
    if missing > 0:
        parts.append(f"{missing} did not run")
    retry = "run the same command again to retry the errors and the missing runs" if (c["error"] or missing > 0) \
        else "the diverged runs' configurations are in configs/"
    return (f"campaign incomplete: of {summary['runs_planned']} planned runs, " + ", ".join(parts) + f": {retry}")


def _cmd_report(args) -> int:
    from . import report

    print(report.regenerate(args.folder))
    return 0


def _cmd_compare(args) -> int:
    from . import compare

    print(compare.main(args.a, args.b, args.json), end="")
    return 0


def _add_overrides(p) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="add a world override to the spec's [base] (a different campaign: its own folder)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="add an experiment parameter to the spec's [params], e.g. adapt_timing=true")


RUN_EXIT_STATUS = f"""exit status:
  0    every planned run has a result (a success or a failure: a fall is a result)
  1    an output could not be written (out of disk space, read-only, permission denied): every
       finished run is kept; run the same command again once the folder can be written
  2    bad input (the spec, an override, a folder that is not this campaign's, a damaged results.jsonl)
  {EXIT_INCOMPLETE}    the campaign ran but is incomplete: a run ended in an error or diverged, or runs remain;
       the last line on stderr says which and how to retry (errors and missing runs are retried by
       running the same command again; a diverged run diverges again)
  130  interrupted: every finished run is kept"""


def add_parser(sub) -> None:
    pc = sub.add_parser("campaign", help="randomized robustness studies of many runs (docs/campaigns.md)")
    cs = pc.add_subparsers(dest="campaign_command", required=True)
    pl = cs.add_parser("list", help="the built-in campaign specs")
    pl.set_defaults(func=_cmd_list)
    ps = cs.add_parser("show", help="print a spec's effective form (and optionally one run's configuration)")
    ps.add_argument("spec", help="a built-in campaign name or a spec file (TOML)")
    ps.add_argument("--runs", type=int, default=None, help="override the number of runs")
    _add_overrides(ps)
    ps.add_argument("--run", type=int, default=None, metavar="I", help="also print run I's configuration")
    ps.set_defaults(func=_cmd_show)
    pr = cs.add_parser("run", help="run a campaign's missing runs into a folder (resumable)",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=RUN_EXIT_STATUS)
    pr.add_argument("spec", help="a built-in campaign name or a spec file (TOML)")
    pr.add_argument("--out", required=True, help="campaign folder (new, empty, or this campaign's own)")
    pr.add_argument("--jobs", type=int, default=None, help="local worker processes (default: all cores)")
    pr.add_argument("--ray", nargs="?", const="local", default=None, metavar="HOST:PORT",
                    help="run on Ray: alone, a local cluster started for the campaign; HOST:PORT joins a cluster")
    pr.add_argument("--runs", type=int, default=None, help="override the number of runs (raising it extends a campaign)")
    _add_overrides(pr)
    pr.add_argument("--keep", choices=["failures", "all"], default=None, help="keep run folders of these runs")
    pr.add_argument("--video", action="store_true", help="kept run folders get their video too")
    pr.add_argument("--quiet", action="store_true", help="no progress bar")
    pr.set_defaults(func=_cmd_run)
    pp = cs.add_parser("report", help="regenerate summary.json, results.csv, plots and index.html from the table")
    pp.add_argument("folder")
    pp.set_defaults(func=_cmd_report)
    pq = cs.add_parser("compare", help="two campaigns of one spec side by side, paired run by run (exact McNemar)")
    pq.add_argument("a", help="a campaign folder")
    pq.add_argument("b", help="a campaign folder of the same spec (other [params] or world overrides)")
    pq.add_argument("--json", default=None, metavar="FILE", help="also write the comparison as JSON")
    pq.set_defaults(func=_cmd_compare)
