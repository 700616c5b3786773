"""The ``wbosc`` command line. Bad input exits with code 2 and one line on stderr."""
from __future__ import annotations

import argparse
import os
import json
import pathlib
import sys

import numpy as np

from .errors import InputError


def _cmd_info(args) -> int:
    from .info import model_summary
    from .models import load_model

    print(model_summary(load_model(args.model)))
    return 0


RUN_KEYS = {"experiment", "seed", "duration", "variant", "state", "goal", "pushes", "world"}


def _load_run_config(path: str) -> dict:
    import tomllib

    try:
        with open(path, "rb") as f:
            cfg = tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"config file '{path}' does not exist") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"config file '{path}' is not valid TOML: {e}") from None
    unknown = set(cfg) - RUN_KEYS
    if unknown:
        raise InputError(f"unknown config key '{sorted(unknown)[0]}' in '{path}' (known: {', '.join(sorted(RUN_KEYS))})")
    return cfg


def _cmd_run(args) -> int:
    from .experiments import EXPERIMENTS

    file_cfg = _load_run_config(args.config) if args.config else {}
    if args.experiment is None:
        args.experiment = file_cfg.get("experiment")
        if args.experiment is None:
            raise InputError("name an experiment (or give --config with an 'experiment' key)")
    for key in ("seed", "duration", "variant", "state", "goal"):
        if getattr(args, key) is None and key in file_cfg:
            setattr(args, key, file_cfg[key])
    args.seed = 0 if args.seed is None else args.seed  # --state stays None: each experiment has its default
    if args.experiment not in EXPERIMENTS:
        raise InputError(f"unknown experiment '{args.experiment}' (known: {', '.join(sorted(EXPERIMENTS))})")
    from . import config as config_mod

    out = pathlib.Path(args.out) if args.out else pathlib.Path("runs") / args.experiment
    world = file_cfg.get("world")
    if args.set:
        world = config_mod.merge(world, config_mod.parse_set(args.set), open_keys=()) if world else config_mod.parse_set(args.set)
    pushes = [_parse_push(p) for p in args.push] if args.push else list(file_cfg.get("pushes", []))
    if args.duration is not None and not (isinstance(args.duration, (int, float)) and args.duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {args.duration}")
    metrics = EXPERIMENTS[args.experiment].run(out=out, seed=args.seed, duration=args.duration,
                                               video=not args.no_video, quiet=args.quiet, world=world,
                                               pushes=pushes, state=args.state, variant=args.variant,
                                               goal=args.goal)
    if not args.quiet:
        print(json.dumps(metrics, indent=2))
    print(f"run folder: {out.resolve()}")
    if (out / "index.html").exists():
        print(f"report: {(out / 'index.html').resolve()}")
    return 0


def _cmd_report(args) -> int:
    from .report import regenerate

    for p in regenerate(args.folder):
        print(p)
    print(pathlib.Path(args.folder, "index.html").resolve())
    return 0


def _cmd_config(args) -> int:
    from . import config as config_mod
    from .experiments import world_for
    from .report.tomlw import dumps

    world = world_for(args.experiment, args.variant)
    own = config_mod.load("experiments")
    section = {"walk": "balance", "wedge": "wedge"}.get(args.experiment, args.experiment)
    params = dict(own.get(section, {}))
    if args.experiment == "wedge":
        params = {**own["stand"], **params}
    if args.experiment == "terrain":
        params = {**own["balance"], "terrain": own["terrain"]}
    print(dumps({"experiment": args.experiment, "variant": args.variant, "parameters": params, "world": world}))
    return 0


def _parse_push(text: str) -> dict:
    try:
        start, duration, fx, fy, fz = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--push expects START,DURATION,FX,FY,FZ (s, s, N), got '{text}'") from None
    return {"start": start, "duration": duration, "force": [fx, fy, fz]}


def _cmd_bench(args) -> int:
    from . import bench

    if args.samples < 10:
        raise InputError(f"--samples must be at least 10, got {args.samples}")
    if not args.loop_duration > 0:
        raise InputError(f"--loop-duration must be positive, got {args.loop_duration}")
    if args.tsid is not None and not os.access(args.tsid, os.X_OK):
        raise InputError(f"--tsid: '{args.tsid}' is not an executable (build it with `make bench`)")
    records = bench.run(samples=args.samples, loop_duration=args.loop_duration, tsid=args.tsid)
    print(bench.format_table(records))
    if args.json:
        bench.write_json(records, args.json)
        print(f"wrote {args.json}")
    return 0


def _cmd_plan(args) -> int:
    from . import planning

    lam = planning.eigenvalues(args.height, args.period, args.t_prime, args.kappa)
    print(f"step-to-step eigenvalues (h={args.height} m, T={args.period} s, t'={args.t_prime} s, kappa={args.kappa}):")
    for v in lam:
        print(f"  {v.real:+.4f}{v.imag:+.4f}j   |lambda| = {abs(v):.4f}")
    print("stable" if np.max(np.abs(lam)) < 1 else "UNSTABLE (|lambda| >= 1)")
    if args.target is not None:
        tp, k, lam2 = planning.propose(args.height, args.period, args.target)
        print(f"proposal for |lambda| near {args.target}: t'={tp:.4f} s, kappa={k:.4f}, |lambda| = "
              + ", ".join(f"{abs(v):.3f}" for v in lam2))
    if args.plot:
        planning.plot_steps(args.height, args.period, args.t_prime, args.kappa, args.plot)
        print(f"phase portrait of predicted steps: {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wbosc", description="Whole-body operational space control for point-foot "
                                "SEA bipeds (Kim et al., IEEE T-RO 2016) and a simulation of the robot Hume.")
    sub = p.add_subparsers(dest="command", required=True)

    pi = sub.add_parser("info", help="print a model's DoFs, joints, frames, mass and CoM")
    pi.add_argument("model", nargs="?", default="hume", help="shipped model name (hume) or a URDF path")
    pi.set_defaults(func=_cmd_info)

    pr = sub.add_parser("run", help="run an experiment and write its run folder")
    pr.add_argument("experiment", nargs="?", default=None,
                    help="experiment name (drop, stand, wedge, balance, walk, terrain)")
    pr.add_argument("--config", default=None, help="a run's config.toml (or your own): reproduces that run")
    pr.add_argument("--seed", type=int, default=None)
    pr.add_argument("--duration", type=float, default=None, help="simulated seconds")
    pr.add_argument("--out", default=None, help="run folder (default runs/EXPERIMENT)")
    pr.add_argument("--no-video", action="store_true", help="skip the video")
    pr.add_argument("--quiet", action="store_true", help="no progress or metrics; print only the run folder and its report page")
    pr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a world configuration key (config/world.toml), e.g. sensors.mocap.delay=0.01")
    pr.add_argument("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"), help="walk: goal point (m)")
    pr.add_argument("--variant", default=None, help="sub-experiment (wedge: hold, ellipse, impedance, ff20, fb20, ff45; balance/walk/terrain: realistic, ideal)")
    pr.add_argument("--state", choices=["estimator", "truth"], default=None,
                    help="what the controller uses: the estimator (default; the ideal world's default is the true state) or, for comparison only, the true state")
    pr.add_argument("--push", action="append", default=[], metavar="START,DURATION,FX,FY,FZ",
                    help="a push on the torso (s, s, N in world axes); repeatable")
    pr.set_defaults(func=_cmd_run)

    pp = sub.add_parser("plan", help="step-to-step eigenvalues of the phase-space planner (Sec. V-B)")
    pp.add_argument("--height", type=float, default=0.96, help="CoM height h (m)")
    pp.add_argument("--period", type=float, default=0.354, help="step period T (s)")
    pp.add_argument("--t-prime", type=float, default=0.185, help="time to velocity reversal t' (s)")
    pp.add_argument("--kappa", type=float, default=0.4, help="goal bias kappa")
    pp.add_argument("--target", type=float, default=None, help="also propose t' and kappa for this |lambda|")
    pp.add_argument("--plot", default=None, metavar="PNG", help="plot the phase portrait of a few predicted steps")
    pp.set_defaults(func=_cmd_plan)

    prep = sub.add_parser("report", help="regenerate a run folder's plots and index.html from its log")
    prep.add_argument("folder")
    prep.set_defaults(func=_cmd_report)

    pc = sub.add_parser("config", help="configuration: 'wbosc config show EXPERIMENT'")
    pc.add_argument("action", choices=["show"])
    pc.add_argument("experiment")
    pc.add_argument("--variant", default=None)
    pc.set_defaults(func=_cmd_config)

    pb = sub.add_parser("bench", help="benchmark the model update, the controller tick, estimator, planner and loop")
    pb.add_argument("--json", default=None, help="also write the records to this JSON file")
    pb.add_argument("--samples", type=int, default=5000)
    pb.add_argument("--loop-duration", type=float, default=5.0, help="simulated seconds per closed-loop run")
    pb.add_argument("--tsid", default=None, metavar="PROGRAM",
                    help="the TSID benchmark program (build/tsid-bench/tsid_bench, built by `make bench`): "
                         "adds tsid.tick.dual/single on the same model and state")
    pb.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (InputError, FileNotFoundError) as e:
        print(f"wbosc: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # from the C++ core: bad model file, unknown frame, non-finite state
        print(f"wbosc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
