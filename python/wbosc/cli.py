"""The ``wbosc`` command line. Bad input exits with code 2 and one line on stderr."""
from __future__ import annotations

import argparse
import os
import json
import pathlib
import sys

import numpy as np

from .errors import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OUTPUT, InputError, OutputError
from .version import describe as describe_version


def _cmd_info(args) -> int:
    from .info import model_summary
    from .models import load_model

    if args.robot is not None and args.model is not None:
        raise InputError("give either a model (URDF path or name) or --robot, not both")
    spec = args.robot if args.robot is not None else args.model
    print(model_summary(load_model(spec), strict=args.strict))
    return 0


RUN_KEYS = {"experiment", "robot", "seed", "duration", "variant", "state", "goal", "pushes", "world", "params"}


def load_toml(path, what: str = "config file") -> dict:
    import tomllib

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"{what} '{path}' does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{what} '{path}' is a folder, not a TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{what} '{path}' is not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{what} '{path}' cannot be read: {e}") from None


def _load_run_config(path: str) -> dict:
    cfg = load_toml(path)
    unknown = set(cfg) - RUN_KEYS
    if unknown:
        raise InputError(f"unknown config key '{sorted(unknown)[0]}' in '{path}' (known: {', '.join(sorted(RUN_KEYS))})")
    for key, kind in (("world", dict), ("params", dict), ("pushes", list)):
        if key in cfg and not isinstance(cfg[key], kind):
            raise InputError(f"config key '{key}' in '{path}' must be a {'table' if kind is dict else 'list'}")
    return cfg


def run_config_from_args(args):
    """The RunConfig of `wbosc run` from its flags and --config file (flags win)."""
    from . import config as config_mod
    from .experiments import RunConfig

    file_cfg = _load_run_config(args.config) if args.config else {}
    experiment = args.experiment or file_cfg.get("experiment")
    if experiment is None:
        raise InputError("name an experiment (or give --config with an 'experiment' key)")
    pick = lambda key: getattr(args, key) if getattr(args, key) is not None else file_cfg.get(key)  # noqa: E731
    world = file_cfg.get("world") or {}
    if args.set:
        world = config_mod.merge(world, config_mod.parse_set(args.set), open_keys=()) if world else config_mod.parse_set(args.set)
    params = file_cfg.get("params") or {}
    if args.param:
        params = {**params, **config_mod.parse_set(args.param)}
    pushes = [_parse_push(p) for p in args.push] if args.push else list(file_cfg.get("pushes", []))
    goal = pick("goal")
    if goal is not None and (not isinstance(goal, (list, tuple)) or len(goal) != 2):
        raise InputError(f"goal must be two numbers X Y, got {goal!r}")
    seed = pick("seed")
    return RunConfig(experiment=experiment, variant=pick("variant"), robot=pick("robot"), seed=0 if seed is None else seed,
                     duration=pick("duration"), state=pick("state"), goal=tuple(goal) if goal is not None else None,
                     pushes=pushes, world=world, params=params)


def _cmd_run(args) -> int:
    from . import experiments
    from .rundir import check_output_folder, path_lock, writing

    cfg = run_config_from_args(args)
    exp = experiments.get(cfg.experiment)
    cfg = exp.resolve(cfg)
    out = pathlib.Path(args.out) if args.out else pathlib.Path("runs") / exp.name
    check_output_folder(out)  # before the simulation: a refused folder costs the user nothing
    with writing(out), path_lock(out, "run"):
        check_output_folder(out)
        metrics = experiments.run(cfg, out, video=not args.no_video, quiet=args.quiet)
    if not args.quiet:
        print(json.dumps(_finite(metrics), indent=2))
    if metrics.get("diverged"):
        print(f"wbosc: the physics diverged at t = {metrics.get('diverged_time_s')} s: the run stopped there",
              file=sys.stderr)
    print(f"run folder: {out.resolve()}")
    if (out / "index.html").exists():
        print(f"report: {(out / 'index.html').resolve()}")
    return 0


def _finite(metrics):
    from .rundir import finite_json

    return finite_json(metrics)


def _cmd_report(args) -> int:
    from . import experiments
    from .report import regenerate
    from .rundir import folder_kind, path_lock, writing

    folder = pathlib.Path(args.folder)
    if folder_kind(folder) == "campaign":
        from .campaign import report as campaign_report

        print(campaign_report.regenerate(folder))
        return 0
    if folder.is_dir() and folder_kind(folder) != "run" and any(folder.iterdir()):
        raise InputError(f"'{folder}' is not a run folder wbosc wrote (no .wbosc marker): refusing to write into it")
    from .report import read_run

    _, metrics = read_run(folder)
    exp = experiments.get(metrics.get("experiment", "unknown"))
    with writing(folder), path_lock(folder, "report"):
        for p in regenerate(folder, exp.figures):
            print(p)
    print(folder.joinpath("index.html").resolve())
    return 0


def _cmd_config(args) -> int:
    from . import experiments
    from .config import dumps

    exp = experiments.get(args.experiment)
    cfg = exp.resolve(experiments.RunConfig(exp.name, variant=args.variant, robot=args.robot))
    print(dumps({"experiment": exp.name, "variant": cfg.variant, "robot": cfg.robot, "duration": cfg.duration,
                 "parameters": exp.parameters(cfg.variant, cfg.robot), "world": exp.world(cfg.variant, cfg.robot)}))
    return 0


def _cmd_robot(args) -> int:
    from . import robots

    if args.action == "list":
        for name in robots.shipped():
            d = robots.load_description_text(name)
            print(f"{name:8s} {d.get('summary', '')}")
        return 0
    from .robot_check import main as check

    if args.robot is None:
        raise InputError("wbosc robot check needs a robot: a shipped name or a description file")
    return check(args.robot)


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
    if args.json:
        bench.check_json_path(args.json)  # before the benchmarks: refuse a file wbosc did not write
    if args.campaign_runs < 0 or not args.campaign_duration > 0 or args.campaign_repeats < 1:
        raise InputError("--campaign-runs must be >= 0, --campaign-duration positive and --campaign-repeats >= 1")
    if args.walking_ticks < 0:
        raise InputError(f"--walking-ticks must be >= 0, got {args.walking_ticks}")
    if args.throughput_runs < 0:
        raise InputError(f"--throughput-runs must be >= 0, got {args.throughput_runs}")
    records = bench.run(samples=args.samples, loop_duration=args.loop_duration, tsid=args.tsid,
                        campaign_runs=args.campaign_runs, campaign_duration=args.campaign_duration,
                        campaign_ray=not args.no_ray, campaign_repeats=args.campaign_repeats,
                        walking_ticks=args.walking_ticks, throughput_runs=args.throughput_runs)
    print(bench.format_table(records))
    if args.json:
        bench.write_json(records, args.json)
        print(f"wrote {args.json}")
    return 0


PLAN_PAPER = {"height": 0.96, "period": 0.354, "t_prime": 0.185, "kappa": 0.4, "dual_time": 0.0}  # Table II


def plan_operating_point(robot) -> dict:
    """A robot's planner operating point from its description: the CoM height at the balance start
    pose, the step period (both transitions, lifting, landing, dual support), the dual time, and
    kappa and t' per axis (x, y)."""
    from . import robots
    from .experiments import balance

    info = robots.load(robot)
    q0 = balance.start_pose(info)
    model = info.robot_model(tracked_frames=[])
    model.update(q0, np.zeros(model.nv))
    foot_z = info.metadata["foot_sphere_radius"] + 0.002
    d = info.description
    tm, pl = d["timing"], d["planner"]
    return {"height": float(model.com_position()[2] - foot_z),
            "period": 2 * tm["transition"] + tm["lifting"] + tm["landing"] + tm["dual_support"],
            "dual_time": pl.get("dual_time", 0.0), "kappa": list(pl["kappa"]), "t_prime": list(pl["t_prime"])}


def _cmd_plan(args) -> int:
    from . import planning

    if args.robot is not None:
        op = plan_operating_point(args.robot)
        for k in ("height", "period", "dual_time"):
            if getattr(args, k) is None:
                setattr(args, k, op[k])
        for axis, i in (("x", 0), ("y", 1)):
            tp = args.t_prime if args.t_prime is not None else op["t_prime"][i]
            kp = args.kappa if args.kappa is not None else op["kappa"][i]
            lam = planning.eigenvalues(args.height, args.period, tp, kp, args.dual_time)
            print(f"{args.robot} {axis}: h={args.height:.4f} m, T={args.period:.4f} s, t'={tp} s, kappa={kp}, "
                  f"dual time {args.dual_time:.4f} s: eigenvalues "
                  + ", ".join(f"{v.real:+.4f}{v.imag:+.4f}j (|lambda| {abs(v):.4f})" for v in lam)
                  + ("" if np.max(np.abs(lam)) < 1 else "  UNSTABLE"))
        return 0
    for k, v in PLAN_PAPER.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    lam = planning.eigenvalues(args.height, args.period, args.t_prime, args.kappa, args.dual_time)
    print(f"step-to-step eigenvalues (h={args.height} m, T={args.period} s, t'={args.t_prime} s, kappa={args.kappa}, "
          f"dual time {args.dual_time} s):")
    for v in lam:
        print(f"  {v.real:+.4f}{v.imag:+.4f}j   |lambda| = {abs(v):.4f}")
    print("stable" if np.max(np.abs(lam)) < 1 else "UNSTABLE (|lambda| >= 1)")
    if args.target is not None:
        tp, k, lam2 = planning.propose(args.height, args.period, args.target, args.dual_time)
        print(f"proposal for |lambda| near {args.target}: t'={tp:.4f} s, kappa={k:.4f}, |lambda| = "
              + ", ".join(f"{abs(v):.3f}" for v in lam2))
    if args.plot:
        planning.plot_steps(args.height, args.period, args.t_prime, args.kappa, args.plot, dual_time=args.dual_time)
        print(f"phase portrait of predicted steps: {args.plot}")
    return 0


EXIT_STATUS = """exit status:
  0    done
  1    an output could not be written (out of disk space, read-only folder, permission denied):
       one line names the path and the cause; nothing half-written is left
  2    bad input (a malformed or damaged file, an unknown name, an impossible parameter or combination)
  3    wbosc campaign run only: the campaign is incomplete (a run errored or diverged, or runs remain)
  130  interrupted"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wbosc", description="Whole-body operational space control for point-foot "
                                "SEA bipeds (Kim et al., IEEE T-RO 2016) and a simulation of the robot Hume.",
                                epilog=EXIT_STATUS, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=describe_version(),
                   help="print the version and the git commit it was built from, and exit")
    sub = p.add_subparsers(dest="command", required=True)

    pi = sub.add_parser("info", help="print a model's DoFs, joints, frames, mass and CoM")
    pi.add_argument("model", nargs="?", default=None,
                    help="a shipped robot (hume, bolt), a robot description (.toml) or a URDF path (default: hume)")
    pi.add_argument("--robot", default=None, metavar="NAME|PATH", help="the same as the positional model")
    pi.add_argument("--strict", action="store_true",
                    help="refuse physically impossible inertias (default: load them, with one warning line)")
    pi.set_defaults(func=_cmd_info)

    pr = sub.add_parser("run", help="run an experiment and write its run folder")
    pr.add_argument("experiment", nargs="?", default=None,
                    help="experiment name (drop, stand, wedge, balance, walk, terrain)")
    pr.add_argument("--config", default=None, help="a run's config.toml (or your own): reproduces that run")
    pr.add_argument("--robot", default=None, metavar="NAME|PATH",
                    help="a shipped robot (hume, bolt) or a robot description file (docs/robots.md); default hume")
    pr.add_argument("--seed", type=int, default=None)
    pr.add_argument("--duration", type=float, default=None, help="simulated seconds")
    pr.add_argument("--out", default=None, help="run folder (default runs/EXPERIMENT)")
    pr.add_argument("--no-video", action="store_true", help="skip the video")
    pr.add_argument("--quiet", action="store_true", help="no progress or metrics; print only the run folder and its report page")
    pr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a world configuration key (config/world.toml), e.g. sensors.mocap.delay=0.01")
    pr.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="override one of the experiment's own parameters (see `wbosc config show EXPERIMENT`), "
                         "e.g. kappa=[0.3,0.3]")
    pr.add_argument("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"), help="walk: goal point (m)")
    pr.add_argument("--variant", default=None, help="sub-experiment (wedge: hold, ellipse, impedance, ff20, fb20, ff45; balance/walk/terrain: realistic, ideal)")
    pr.add_argument("--state", choices=["estimator", "truth"], default=None,
                    help="what the controller uses: the estimator (default; the ideal world's default is the true state) or, for comparison only, the true state")
    pr.add_argument("--push", action="append", default=[], metavar="START,DURATION,FX,FY,FZ",
                    help="a push on the torso (s, s, N in world axes); repeatable")
    pr.set_defaults(func=_cmd_run)

    pp = sub.add_parser("plan", help="step-to-step eigenvalues of the phase-space planner (Sec. V-B)")
    pp.add_argument("--robot", default=None, metavar="NAME|PATH",
                    help="the robot's operating point (CoM height at its start pose, step period, dual time, "
                         "kappa and t' per axis) from its description; the flags below override it")
    pp.add_argument("--height", type=float, default=None, help="CoM height h (m; default Table II's 0.96)")
    pp.add_argument("--period", type=float, default=None, help="step period T (s; default 0.354)")
    pp.add_argument("--t-prime", type=float, default=None, help="time to velocity reversal t' (s; default 0.185)")
    pp.add_argument("--kappa", type=float, default=None, help="goal bias kappa (default 0.4)")
    pp.add_argument("--dual-time", type=float, default=None,
                    help="double support after each switch in which the CoM coasts (s; the planner's dual_time; default 0)")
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
    pc.add_argument("--robot", default=None, metavar="NAME|PATH", help="a shipped robot or a robot description file")
    pc.set_defaults(func=_cmd_config)

    prc = sub.add_parser("robot", help="robot descriptions: 'wbosc robot check NAME|PATH', 'wbosc robot list'")
    prc.add_argument("action", choices=["check", "list"])
    prc.add_argument("robot", nargs="?", default=None, help="a shipped robot (hume, bolt) or a description file")
    prc.set_defaults(func=_cmd_robot)

    pb = sub.add_parser("bench", help="benchmark the model update, the controller tick, estimator, planner and loop")
    pb.add_argument("--json", default=None, help="also write the records to this JSON file")
    pb.add_argument("--samples", type=int, default=5000)
    pb.add_argument("--loop-duration", type=float, default=5.0, help="simulated seconds per closed-loop run")
    pb.add_argument("--campaign-runs", type=int, default=16, metavar="N",
                    help="campaign speed: N balance runs one after the other, in plain processes, through the "
                         "local pool, one worker and Ray (0: skip)")
    pb.add_argument("--campaign-duration", type=float, default=10.0, help="simulated seconds per campaign run")
    pb.add_argument("--campaign-repeats", type=int, default=3, metavar="K",
                    help="campaign speed: repeat the measurement K times back to back and report medians")
    pb.add_argument("--no-ray", action="store_true", help="skip the campaign through a local Ray cluster")
    pb.add_argument("--walking-ticks", type=int, default=100_000, metavar="N",
                    help="worst case of the walking robot tick: at least N closed-loop ticks on flat ground, "
                         "with pushes and on the platform (0: skip)")
    pb.add_argument("--throughput-runs", type=int, default=3, metavar="N",
                    help="runs per core-hour of the push-5 and terrain campaigns: N runs of each (0: skip)")
    pb.add_argument("--tsid", default=None, metavar="PROGRAM",
                    help="the TSID benchmark program (build/tsid-bench/tsid_bench, built by `make bench`): "
                         "adds tsid.tick.dual/single on the same model and state")
    pb.set_defaults(func=_cmd_bench)

    from .campaign.cli import add_parser as add_campaign_parser

    add_campaign_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    import signal

    args = build_parser().parse_args(argv)
    # SIGTERM ends a command like Ctrl-C does: through the clean-up that leaves no partial output
    signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("wbosc: interrupted: nothing half-written was left behind", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (e.g. `| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (InputError, FileNotFoundError) as e:
        print(f"wbosc: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INPUT
    except ValueError as e:  # from the C++ core: bad model file, unknown frame, non-finite state
        print(f"wbosc: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INPUT
    except OutputError as e:  # out of disk space, read-only, permission denied: nothing half-written
        print(f"wbosc: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_OUTPUT
    except OSError as e:  # any other file the command wrote or read
        where = f" '{e.filename}'" if e.filename else ""
        print(f"wbosc: error: cannot write or read{where}: {_one_line(e.strerror or e)}", file=sys.stderr)
        return EXIT_OUTPUT


def _terminate(signum, frame):
    raise KeyboardInterrupt


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


if __name__ == "__main__":
    sys.exit(main())
