"""Benchmarks (``wbosc bench``, ``make bench``): medians and tails, never asserted in tests.

Each record: {"name", "median_us", "p95_us", "max_us", "build_type", "samples", "source"}, with
"source" telling whether the loop ran in C++ or through the Python binding.
"""
from __future__ import annotations

import json
import time

import numpy as np

from . import _core
from .models import hume


def _record(name: str, samples_us, source: str) -> dict:
    s = np.asarray(samples_us, dtype=float)
    return {
        "name": name,
        "median_us": float(np.median(s)),
        "p95_us": float(np.percentile(s, 95)),
        "max_us": float(s.max()),
        "build_type": _core.build_type,
        "samples": int(s.size),
        "source": source,
    }


def _hume_state(model, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = model.neutral_configuration()
    q[2] = 0.9
    q = model.with_joint_positions(q, np.asarray(hume().metadata["crouched_pose"], float))
    v = rng.normal(0.0, 0.5, model.nv)
    return q, v


def bench_model(samples: int) -> list[dict]:
    info = hume()
    model = info.robot_model()
    q, v = _hume_state(model)
    records = [_record(name, s, "c++") for name, s in sorted(_core.bench_model(model, q, v, samples).items())]
    records.append(_record("model.update.python", _python_samples(lambda: model.update(q, v), samples), "python"))
    return records


def _python_samples(fn, samples: int) -> list[float]:
    for _ in range(max(10, samples // 10)):
        fn()
    out = []
    for _ in range(samples):
        t0 = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - t0) * 1e-3)
    return out


TICK_ROUNDS = 10


def _tick_rounds(model, ctl, q, v, samples: int) -> tuple[dict, float]:
    """_core.bench_tick in TICK_ROUNDS rounds of samples / TICK_ROUNDS, each timing the tick, the
    controller and the floor side by side: the samples of all rounds, and the tick's ratio to the
    floor as the median of the rounds' ratios (as scaling.*: the machine's speed drifts between
    measurements seconds apart)."""
    res = {"tick": [], "controller": [], "floor": []}
    ratios = []
    for _ in range(TICK_ROUNDS):
        part = _core.bench_tick(model, ctl, q, v, max(1, samples // TICK_ROUNDS))
        for key in res:
            res[key] += list(part[key])
        ratios.append(float(np.median(part["tick"]) / np.median(part["floor"])))
    return res, float(np.median(ratios))


def bench_ticks(samples: int) -> list[dict]:
    """One full tick (model update + WBOSC) with the paper's task sets, and the dynamics floor."""
    from .controllers import dual_support_controller, single_support_controller

    info = hume()
    model = info.robot_model()
    q, v = _hume_state(model)
    model.update(q, v)
    dual = dual_support_controller(model)
    dual.internal_force_mode = "user"
    dual.internal_force_reference = np.array([50.0])
    dual.internal_force_feedback = True
    dual.internal_force_gain = 1.0
    single = single_support_controller(model, "left")
    records = []
    for name, ctl in (("dual", dual), ("single", single)):
        res, ratio = _tick_rounds(model, ctl, q, v, samples)
        tick = _record(f"wbosc.tick.{name}", res["tick"], "c++")
        tick["ratio_to_floor"] = ratio
        records.append(tick)
        records.append(_record(f"wbosc.controller.{name}", res["controller"], "c++"))
        if name == "dual":
            records.append(_record("dynamics.floor.dual", res["floor"], "c++"))

        def tick(ctl=ctl):
            model.update(q, v)
            ctl.compute(model)

        records.append(_record(f"wbosc.tick.{name}.python", _python_samples(tick, samples), "python"))
    records += bench_internal_force_methods(model, q, v, samples)
    records += bench_qp_controller(model, q, v, samples, {r["name"]: r for r in records})
    return records


def bench_qp_controller(model, q, v, samples: int, wbosc_records: dict) -> list[dict]:
    """The QP whole-body controller (qp_controller.hpp) beside WBOSC, same state and task sets and
    gains, with Hume's stance torque limits and the references at the tasks' present values (a
    feasible problem; the bench's default references ask for pulls no cone holds): qp.tick.SUPPORT
    .SOLVER (model update + controller) and qp.controller.SUPPORT.SOLVER, each with its ratio to
    WBOSC's tick of the same support in this run, the solver's iterations and the QP's size."""
    from .controllers import dual_support_controller, single_support_controller
    from .experiments import balance

    records = []
    limits = np.asarray(balance.defaults(hume())["torque_limit"], dtype=float)
    for solver in ("eiquadprog", "proxsuite"):
        for support in ("dual", "single"):
            o = _core.QpControllerOptions()
            o.solver = solver
            o.torque_limit = limits
            model.update(q, v)
            ctl = (dual_support_controller(model, options=o, kind="qp") if support == "dual"
                   else single_support_controller(model, "left", options=o, kind="qp"))
            ctl.compute(model)
            for name in ctl.task_names:
                t = ctl.task(name)
                t.desired_position = t.position
            res = _core.bench_tick(model, ctl, q, v, samples)
            ctl.compute(model)
            for part in ("tick", "controller"):
                rec = _record(f"qp.{part}.{support}.{solver}", res[part], "c++")
                ref = wbosc_records.get(f"wbosc.{part}.{support}")
                if ref:
                    rec["ratio_to_wbosc"] = rec["median_us"] / ref["median_us"]
                rec.update(qp_iterations=ctl.iterations, qp_status=ctl.qp_status, qp_variables=ctl.num_variables,
                           qp_equalities=ctl.num_equalities, qp_inequalities=ctl.num_inequalities)
                records.append(rec)
    return records


def bench_robots(samples: int) -> list[dict]:
    """robot.NAME.tick.dual / .single and robot.NAME.floor.dual for every shipped robot whose model
    is installed (Bolt needs example-robot-data): the same full tick as wbosc.tick.* (the model
    update and WBOSC with the paper's task sets on its description's feet) at its crouched pose, and
    its own dynamics floor, each with the tick's ratio to that floor (_tick_rounds)."""
    from . import robots
    from .controllers import dual_support_controller, single_support_controller
    from .errors import InputError

    records = []
    for name in robots.shipped():
        try:
            info = robots.load(name)
        except InputError:  # its model's package is not installed
            continue
        model = info.robot_model()
        rng = np.random.default_rng(0)
        q = model.neutral_configuration()
        from .experiments import balance

        q[2] = balance.experiment_config(info, "balance")["base_height"]
        q = model.with_joint_positions(q, np.asarray(info.metadata["crouched_pose"], float))
        v = rng.normal(0.0, 0.5, model.nv)
        model.update(q, v)
        floor = None
        for support, ctl in (("dual", dual_support_controller(model, info)),
                             ("single", single_support_controller(model, "left", info))):
            res, ratio = _tick_rounds(model, ctl, q, v, samples)
            rec = _record(f"robot.{name}.tick.{support}", res["tick"], "c++")
            if support == "dual":
                floor = _record(f"robot.{name}.floor.dual", res["floor"], "c++")
            rec["ratio_to_floor"] = ratio
            rec["rounds"] = TICK_ROUNDS
            records.append(rec)
        records.append(floor)
    return records


def bench_internal_force_methods(model, q, v, samples: int) -> list[dict]:
    """The dual-support controller with each internal-force method: the fixed reference, method 1
    (statics search) and method 2 (the contact-force QP, eiquadprog), same state, with the CoM
    reference at the CoM (the bench's default references ask for a downward pull of ~3000 N per
    foot, which no friction cone holds: the QP would only time its infeasible exit and the fallback).
    The QP record carries the solver's active-set iterations and status at that state."""
    from .controllers import dual_support_controller

    records = []
    for method in ("user", "statics", "qp"):
        model.update(q, v)
        ctl = dual_support_controller(model)
        ctl.compute(model)
        ctl.task("com").desired_position = ctl.task("com").position
        ctl.internal_force_mode = method
        res = _core.bench_tick(model, ctl, q, v, samples)
        rec = _record(f"wbosc.controller.dual.internal_force_{method}", res["controller"], "c++")
        if method == "qp":
            ctl.compute(model)
            rec.update(qp_solver="eiquadprog-fast", qp_iterations=ctl.contact_qp_iterations,
                       qp_status=ctl.contact_qp_status)
        records.append(rec)
    return records


def _scaling_cases() -> list[dict]:
    """The scaling record's configurations (bench_scaling): the WBOSC tick on models of 12-30 DoF
    (Hume, and models/legged/generate.py's triped and quadrupeds with 3-6 joints per leg) with two
    contacts and the dual-support task set (CoM z, yaw, pitch, roll: one level); the quadruped
    (18 DoF) on 1, 2 and 4 contacts with the same tasks; and the quadruped with 5 joints per leg
    (26 DoF, 20 actuated) on two diagonal feet with 1-6 priority levels: CoM x, y, z; body
    orientation; the two swing feet's positions; two joints of each swing leg."""
    from .models import LEGGED

    dual = [("com", "com", [2], "", 0), ("body", "orientation", [2, 1, 0], "", 0)]
    cases = [{"sweep": "dof", "model": "hume", "contacts": ["lfoot", "rfoot"], "tasks": dual}]
    cases += [{"sweep": "dof", "model": m, "contacts": ["foot_0", "foot_2"] if LEGGED[m][0] == 4 else ["foot_0", "foot_1"],
               "tasks": dual} for m in LEGGED]
    cases += [{"sweep": "contacts", "model": "quadruped", "contacts": [f"foot_{i}" for i in feet], "tasks": dual}
              for feet in ([0], [0, 2], [0, 1, 2, 3])]
    k = LEGGED["quadruped_k5"][1]
    levels = [("com", "com", [0, 1, 2], ""), ("body", "orientation", [0, 1, 2], ""),
              ("foot_1", "frame_position", [0, 1, 2], "foot_1"), ("foot_3", "frame_position", [0, 1, 2], "foot_3"),
              ("leg_1", "joint_position", [k + 1, 2 * k - 1], ""), ("leg_3", "joint_position", [3 * k + 1, 4 * k - 1], "")]
    cases += [{"sweep": "levels", "model": "quadruped_k5", "contacts": ["foot_0", "foot_2"],
               "tasks": [t + (i,) for i, t in enumerate(levels[:n])]} for n in range(1, 7)]
    return cases


def _scaling_setup(case: dict, seed: int = 0):
    """The model, a bent-knee state (q, v) and the controller of one scaling case."""
    from .models import hume, legged

    rng = np.random.default_rng(seed)
    if case["model"] == "hume":
        info = hume()
        frames = list(info.foot_frames.values())
    else:
        info = legged(case["model"])
        frames = list(info.foot_frames)
    model = info.robot_model(tracked_frames=frames)
    if case["model"] == "hume":
        q, v = _hume_state(model, seed)
    else:
        legs, joints = info.metadata["legs"], info.metadata["joints_per_leg"]
        knees = joints - 2
        pose = np.tile([0.0, 0.6] + [-1.2 / knees] * knees, legs) + rng.normal(0.0, 0.05, legs * joints)
        q = model.neutral_configuration()
        q[2] = 0.45
        q = model.with_joint_positions(q, pose)
        v = rng.normal(0.0, 0.5, model.nv)
    model.update(q, v)
    tasks = [_core.TaskSpec(n, t, axes, frame=f, priority=p) for n, t, axes, f, p in case["tasks"]]
    ctl = _core.WboscController(model, [_core.ContactSpec(f) for f in case["contacts"]], tasks, _core.WboscOptions())
    for name in ctl.task_names:
        t = ctl.task(name)
        t.kp, t.kd = np.full(t.dim, 100.0), np.full(t.dim, 20.0)
    return model, q, v, ctl


def bench_scaling(samples: int, rounds: int = 10) -> list[dict]:
    """How the WBOSC tick (model update + controller) grows with the DoF, the contacts and the
    priority levels (_scaling_cases), each as a ratio to the dynamics floor (Pinocchio's CRBA +
    nonlinear effects + joint Jacobians + Cholesky, as dynamics.floor.dual) of the same model in
    the same run. The cases are timed round-robin, `rounds` times samples/rounds ticks each, and a
    case's ratio is the median of its rounds' ratios: the machine's speed drifts by tens of per
    cent within seconds while other work runs, and a tick and its floor measured seconds apart
    gave ratios off by 2x. The pooled medians mix fast and slow moments; best_round_*_us (the
    smallest of a case's round medians) compare across cases. One record per case, and
    scaling.fit: the power of the DoF the tick, the controller and the floor grow with, and the
    cost of one more contact and one more level (fitted within each round, median over rounds)."""
    cases = _scaling_cases()
    setups = [_scaling_setup(case) for case in cases]
    per = max(20, samples // rounds)
    runs = [[] for _ in cases]
    for _ in range(rounds):
        for k, (model, q, v, ctl) in enumerate(setups):
            runs[k].append(_core.bench_tick(model, ctl, q, v, per))
    out = []
    for case, (model, q, v, ctl), res in zip(cases, setups, runs):
        med = {key: np.array([np.median(r[key]) for r in res]) for key in ("tick", "floor", "controller")}
        rec = _record(f"scaling.{case['sweep']}.{case['model']}.c{len(case['contacts'])}.l{ctl.num_levels}",
                      np.concatenate([r["tick"] for r in res]), "c++")
        rec.update(sweep=case["sweep"], model=case["model"], nv=model.nv, actuated=model.nv - 6,
                   contacts=len(case["contacts"]), levels=ctl.num_levels, task_dims=[d for d, _ in ctl.level_ranks],
                   level_ranks=[r for _, r in ctl.level_ranks], rounds=rounds,
                   floor_median_us=float(np.median(np.concatenate([r["floor"] for r in res]))),
                   controller_median_us=float(np.median(np.concatenate([r["controller"] for r in res]))),
                   ratio_to_floor=float(np.median(med["tick"] / med["floor"])),
                   controller_ratio_to_floor=float(np.median(med["controller"] / med["floor"])),
                   # the least disturbed round's medians: absolute times comparable across cases
                   best_round_tick_us=float(med["tick"].min()), best_round_controller_us=float(med["controller"].min()),
                   best_round_floor_us=float(med["floor"].min()))
        out.append(rec)
    # the fits within each round (all its cases timed within about a second), median over rounds
    def fit_rounds(sweep: str, key: str, what: str, log: bool) -> float:
        ks = [k for k, case in enumerate(cases) if case["sweep"] == sweep]
        x = np.array([out[k][key] for k in ks], float)
        slopes = []
        for r in range(rounds):
            y = np.array([np.median(runs[k][r][what]) for k in ks])
            slopes.append(np.polyfit(np.log(x), np.log(y), 1)[0] if log else np.polyfit(x, y, 1)[0])
        return float(np.median(slopes))

    def ratio_slope(sweep: str, key: str) -> float:
        rs = [r for r in out if r["sweep"] == sweep]
        return float(np.polyfit([r[key] for r in rs], [r["ratio_to_floor"] for r in rs], 1)[0])

    fit = {"name": "scaling.fit", "build_type": _core.build_type, "rounds": rounds,
           "tick_power_of_dof": fit_rounds("dof", "nv", "tick", True),
           "controller_power_of_dof": fit_rounds("dof", "nv", "controller", True),
           "floor_power_of_dof": fit_rounds("dof", "nv", "floor", True),
           "tick_us_per_contact": fit_rounds("contacts", "contacts", "tick", False),
           "ratio_per_contact": ratio_slope("contacts", "contacts"),
           "tick_us_per_level": fit_rounds("levels", "levels", "tick", False),
           "ratio_per_level": ratio_slope("levels", "levels")}
    return out + [fit]


def plot_scaling(records: list[dict], path) -> None:
    """The scaling records as one figure: tick, controller and floor (µs, best_round_*) and the
    tick's ratio to the floor against the DoF, the contacts and the priority levels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (sweep, key, label) in zip(axes, (("dof", "nv", "DoF (nv)"), ("contacts", "contacts", "point contacts (quadruped, 18 DoF)"),
                                               ("levels", "levels", "priority levels (quadruped k5, 26 DoF)"))):
        rs = sorted((r for r in records if r.get("sweep") == sweep), key=lambda r: r[key])
        x = [r[key] for r in rs]
        ax.plot(x, [r["best_round_tick_us"] for r in rs], "o-", label="tick (update + WBOSC)")
        ax.plot(x, [r["best_round_controller_us"] for r in rs], "s-", label="WBOSC controller")
        ax.plot(x, [r["best_round_floor_us"] for r in rs], "^-", label="dynamics floor")
        if sweep == "dof":
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.minorticks_off()
        ax.set_xticks(x, [str(v) for v in x])
        ax.set_xlabel(label)
        ax.set_ylabel("µs (median, least disturbed round)")
        ax.grid(alpha=0.3)
        ratio = ax.twinx()
        ratio.plot(x, [r["ratio_to_floor"] for r in rs], "k--", alpha=0.6, label="tick / floor")
        ratio.set_ylabel("tick / floor")
        ratio.set_ylim(0, max(r["ratio_to_floor"] for r in rs) * 1.15)
        if sweep == "dof":
            lines = ax.get_legend_handles_labels()[0] + ratio.get_legend_handles_labels()[0]
            ax.legend(lines, [h.get_label() for h in lines], fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# The world's default physics step is 1/3000 s, so that the 1.5 kHz servo tick is a whole number of
# steps and the 0.2 ms link delays resolve as the paper's EtherCAT cycle does (docs/benchmarks.md).
def bench_loop(duration: float = 5.0, repeats: int = 5) -> list[dict]:
    """Closed-loop real-time factor of `stand` (full pipeline) and of the same world stepping
    with no robot software, in the same run; medians over `repeats` runs. The physics-only
    reference replays each loop's motor torques (Simulation.run_physics_replay), so it retraces
    the same trajectory: the same contacts and the same solver work. Each loop run is paired with
    its replay, run right after it, and the ratio is the median of the paired ratios (on this
    shared machine the speed drifts by 10-20 % between runs a few seconds apart)."""
    from .experiments import stand

    # warm-up (discarded): run right after the tick benchmarks, the first loop was 10 % slower
    # than the next ones (fresh pages for its logs, caches), which made the ratio depend on order
    stand.simulate(seed=0, duration=1.0, physics_reference=True)
    full, physics, shares = [], [], []
    for r in range(repeats):
        log, timing, fell, cfg = stand.simulate(seed=r, duration=duration, physics_reference=True)
        full.append(timing["sim_time"] / timing["wall"])
        shares.append((timing["physics"] / timing["wall"], timing["robot"] / timing["wall"],
                       timing["logging"] / timing["wall"]))
        physics.append(timing["sim_time"] / timing["physics_only_wall"])
    share = np.median(np.array(shares), axis=0)
    paired = np.median(np.array(full) / np.array(physics))
    step = cfg["physics"]["timestep"]
    return [{"name": "loop.stand", "real_time_factor": float(np.median(full)),
             "build_type": _core.build_type, "share_physics": float(share[0]),
             "share_robot_software": float(share[1]), "share_logging": float(share[2]),
             "duration_s": duration, "repeats": repeats, "physics_timestep_s": step,
             "ratio_to_physics_only": float(paired)},
            {"name": "loop.physics_only", "real_time_factor": float(np.median(physics)),
             "build_type": _core.build_type, "duration_s": duration, "repeats": repeats,
             "physics_timestep_s": step}] + bench_loop_balance(duration, repeats)


def bench_loop_balance(duration: float = 5.0, repeats: int = 5) -> list[dict]:
    """The realistic balance loop (`wbosc run balance`: the walking behaviour standing and
    stepping in place, estimator, sensor noise and delays): its real-time factor and where its wall
    time goes by the world's own timing (physics, robot software, logging; the rest is sensors,
    message delivery and the DSPs), medians over `repeats` seeds. There is no torque replay for it,
    so no ratio to physics only; `share_physics` bounds that ratio from above (the replay runs the
    same physics without the robot software's cache misses in between)."""
    from .experiments import balance

    balance.simulate(preset="realistic", seed=0, duration=1.0)  # warm-up (discarded)
    rtf, shares = [], []
    for r in range(repeats):
        _, timing, _, _ = balance.simulate(preset="realistic", seed=r, duration=duration)
        rtf.append(timing["sim_time"] / timing["wall"])
        shares.append((timing["physics"] / timing["wall"], timing["robot"] / timing["wall"],
                       timing["logging"] / timing["wall"]))
    share = np.median(np.array(shares), axis=0)
    return [{"name": "loop.balance", "real_time_factor": float(np.median(rtf)), "build_type": _core.build_type,
             "share_physics": float(share[0]), "share_robot_software": float(share[1]),
             "share_logging": float(share[2]), "duration_s": duration, "repeats": repeats}]


def bench_estimator(samples: int) -> list[dict]:
    """Appendix C estimator: per gyro tick (propagation) and per mocap frame (fit + replay)."""
    info = hume()
    model = info.robot_model(tracked_frames=list(info.metadata["torso_leds"]))
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    pattern = [model.frame_position(n) for n in info.metadata["torso_leds"]]
    res = _core.bench_estimator(model, pattern, samples)
    return [_record(name, res[name], "c++") for name in ("estimator.tick", "estimator.mocap_update")]


def bench_planner(samples: int) -> list[dict]:
    """One plan (switch prediction + Newton + clamp) on flat ground, on the paper's platform
    surface (half-cosine pieces) and on the CoM surface the walking behaviour derives from the
    platform's height map (terrain/height_map.hpp: a bicubic B-spline)."""
    from .sim import terrain as terrain_mod, world as world_mod

    t = dict(world_mod.default_world_config()["terrain"], type="platform")
    x0, y0, res, grid = terrain_mod.height_map(t, perceived=False)
    terrain = _core.Terrain(_core.HeightMap(x0, y0, res, grid), _core.TerrainOptions())
    terrain.com_surface.offset = 0.9
    p = _core.PlannerParams()
    out = []
    for name, surface, state, stance in (
            ("planner.plan.flat", _core.FlatSurface(0.9), _core.PipState(0.0, 0.3, 0.0, -0.2), [-0.05, 0.14, 0.0]),
            ("planner.plan.curved", _core.PiecewiseSurface(0.9, 0.07, 0.45, 0.75, 1.05, 1.35),
             _core.PipState(0.6, 0.3, 0.0, -0.2), [0.55, 0.14, 0.0]),
            ("planner.plan.terrain", terrain.com_surface, _core.PipState(0.6, 0.3, 0.0, -0.2), [0.55, 0.14, 0.0])):
        planner = _core.PhaseSpacePlanner(_core.PrismaticInvertedPendulum(surface))
        out.append(_record(name, _core.bench_planner(planner, state, np.array(stance), 0.15, p, samples), "c++"))
    return out


SERVO_PERIOD_US = 1e6 / 1500.0  # the robot software's tick (config/world.toml servo rate)
_PREEMPTED_RATIO = 2.0          # a tick whose wall time is this many times its CPU time lost the core


def _walking_scenarios() -> list[tuple[str, dict]]:
    """The closed-loop runs of the worst-case record, each a (name, balance.simulate keywords):
    flat ground; 5 N s pushes (0.1 s, a new direction every 2 s from 3 s: the re-plans in the
    landing); the 7 cm platform crossing (the CoM surface of the perceived height map, curved
    over the platform's edges, and the second plan with the footstep's own ground); the same pushes
    with the QP controller in every phase (qp_push)."""
    from .experiments import balance

    golden = np.radians(137.5)
    pushes = [{"start": t, "duration": 0.1, "force": [50.0 * np.cos(k * golden), 50.0 * np.sin(k * golden), 0.0]}
              for k, t in enumerate(np.arange(3.0, 20.0, 2.0))]
    terrain = balance.terrain_params("platform")
    return [("flat", {"duration": 70.0}),
            ("push", {"duration": 20.0, "pushes": pushes}),
            ("terrain", {"duration": balance._terrain_duration(None), "params": terrain}),
            ("qp_push", {"duration": 20.0, "pushes": pushes, "params": {"controller": "qp"}})]


def _tick_outliers(rows, starts, threshold: float, replay=None) -> tuple[dict, list[dict]]:
    """The ticks above `threshold` µs by cause, each counted once, in this order: preempted (an
    involuntary context switch during the tick), lost the core without one (wall time at least
    _PREEMPTED_RATIO x the thread's CPU time: interrupts or the hypervisor), not repeated (the same
    tick of the deterministic replay, `replay` µs, stayed under the threshold: the machine, not
    the work), first tick of a run, first tick of a simulated second (run_with_progress hands back
    to Python every second: the tick after it starts with cold caches), page faults, a re-plan, a
    plan, none of these. And the ten worst ticks."""
    wall, cpu, minflt, nivcsw, plan = rows[:, 0], rows[:, 1], rows[:, 2] + rows[:, 8], rows[:, 3], rows[:, 4]
    first = np.zeros(len(rows), bool)
    first[starts] = True
    causes = {"preempted": nivcsw > 0, "core_lost": wall >= _PREEMPTED_RATIO * cpu,
              "not_repeated": (replay <= threshold) if replay is not None else np.zeros(len(rows), bool),
              "first_tick": first, "chunk_start": _chunk_start(rows[:, 7]), "page_faults": minflt > 0,
              "replan": plan == 2, "plan": plan == 1}
    counts = dict.fromkeys(list(causes) + ["unexplained"], 0)
    for i in np.flatnonzero(wall > threshold):
        counts[next((c for c, m in causes.items() if m[i]), "unexplained")] += 1
    worst = [{"wall_us": float(wall[i]), "cpu_us": float(cpu[i]), "time_s": float(rows[i, 7]), "phase": int(rows[i, 6]),
              "plan": int(plan[i]), "plan_iterations": int(rows[i, 5]), "page_faults": int(minflt[i]),
              "involuntary_switches": int(nivcsw[i]), "first_tick": bool(first[i]),
              **({"replay_wall_us": float(replay[i])} if replay is not None else {})}
             for i in np.argsort(wall)[::-1][:10]]
    return counts, worst


def _chunk_start(t):
    """Ticks at a whole simulated second (after 0): the first of each sim.run(1.0) chunk."""
    return (t > 0.5) & (np.abs(t - np.round(t)) < 1e-6)


def _percentiles(x) -> dict:
    x = np.asarray(x, float)
    if not x.size:
        return {"samples": 0}
    return {"samples": int(x.size), "median_us": float(np.median(x)), "p95_us": float(np.percentile(x, 95)),
            "p99_us": float(np.percentile(x, 99)), "p99_9_us": float(np.percentile(x, 99.9)), "max_us": float(x.max())}


def _timed_runs(kw: dict, ticks: int):
    """balance.simulate runs of one scenario, seeds 0, 1, ..., until `ticks` robot ticks:
    (TickTimer rows of all of them, the index of each run's first row, runs, falls)."""
    from .experiments import balance

    parts, starts, runs, falls, n = [], [], 0, 0, 0
    while n < ticks:
        timer = _core.TickTimer(ticks + 10)
        duration = min(kw["duration"], (ticks - n + 2) / 1500.0)
        _, _, fell, _ = balance.simulate("realistic", seed=runs, **dict(kw, duration=duration), tick_timer=timer)
        rows = timer.rows()
        starts.append(n)
        parts.append(rows)
        n += len(rows)
        runs += 1
        falls += bool(fell)
    return np.concatenate(parts), starts, runs, falls


def bench_walking_ticks(ticks: int = 100_000) -> list[dict]:
    """The worst case of the whole robot tick (estimator, fault checks, stepping state machine,
    planner when it runs, model update, WBOSC) of the walking behaviour in the closed loop, at
    least `ticks` ticks per scenario (_walking_scenarios; realistic world), each tick timed in C++
    (_core.TickTimer): median, p99, p99.9, max and max / servo period of the wall time; the same
    of the thread's CPU time; the planning ticks apart; the ticks above p99.9 by cause
    (_tick_outliers). Each scenario runs twice: the world and the robot are deterministic, so the
    replay does the same work tick for tick, and the smaller of a tick's two times ("own") is what
    the software costs with the machine's interruptions (another process, interrupts) filtered
    out: a tick slow in both runs is slow by its work."""
    out = []
    for name, kw in _walking_scenarios():
        rows, starts, runs, falls = _timed_runs(kw, ticks)
        replay = _timed_runs(kw, ticks)[0]
        same = replay.shape == rows.shape and np.array_equal(replay[:, [4, 5, 6, 7]], rows[:, [4, 5, 6, 7]])
        wall, cpu, plan = rows[:, 0], rows[:, 1], rows[:, 4]
        rec = {"name": f"walking.tick.{name}", "build_type": _core.build_type, "source": "c++", "runs": runs,
               "falls": falls, **_percentiles(wall)}
        rec["max_over_servo_period"] = rec["max_us"] / SERVO_PERIOD_US
        rec["cpu"] = _percentiles(cpu)
        rec["cpu"]["max_over_servo_period"] = rec["cpu"]["max_us"] / SERVO_PERIOD_US
        rec["replay_identical"] = bool(same)
        if same:
            own = np.minimum(wall, replay[:, 0])
            rec["own"] = {**_percentiles(own), "max_over_servo_period": float(own.max() / SERVO_PERIOD_US),
                          "plan_ticks_max_us": float(own[plan > 0].max(initial=0.0)),
                          "other_ticks_max_us": float(own[plan == 0].max(initial=0.0)),
                          "chunk_start_ticks_max_us": float(own[_chunk_start(rows[:, 7])].max(initial=0.0)),
                          "worst": [{"own_us": float(own[i]), "plan": int(plan[i]), "phase": int(rows[i, 6]),
                                     "time_s": float(rows[i, 7]), "plan_iterations": int(rows[i, 5]),
                                     "chunk_start": bool(_chunk_start(rows[i:i + 1, 7])[0])}
                                    for i in np.argsort(own)[::-1][:5]]}
        rec["plan_ticks"] = {**_percentiles(wall[plan == 1]), "cpu_max_us": float(cpu[plan == 1].max(initial=0.0)),
                             "max_iterations": int(rows[plan == 1, 5].max(initial=0))}
        rec["replan_ticks"] = {**_percentiles(wall[plan == 2]), "cpu_max_us": float(cpu[plan == 2].max(initial=0.0))}
        rec["other_ticks"] = _percentiles(wall[plan == 0])
        rec["outliers_above_p99_9"], rec["worst_ticks"] = _tick_outliers(rows, starts, rec["p99_9_us"],
                                                                          replay[:, 0] if same else None)
        rec["ticks_with_page_faults"] = int(((rows[:, 2] + rows[:, 8]) > 0).sum())
        rec["ticks_preempted"] = int((rows[:, 3] > 0).sum())
        out.append(rec)
    return out


def bench_tsid(program: str, samples: int) -> list[dict]:
    """TSID (C++, eiquadprog-fast) on the same URDF, state and task sets as bench_ticks, run by the
    separate program of cpp/bench (TSID is a benchmark-only dependency with its own Pinocchio)."""
    import subprocess

    info = hume()
    q, v = _hume_state(info.robot_model())
    args = [program, str(info.urdf), str(samples)] + [repr(float(x)) for x in np.concatenate([q, v])]
    res = subprocess.run(args, capture_output=True, text=True)
    if res.returncode != 0:
        from .errors import InputError

        detail = res.stderr.strip().splitlines()[-1:] or [""]
        raise InputError(f"--tsid: the TSID benchmark program failed (exit {res.returncode}): {detail[0][:200]}")
    data = json.loads(res.stdout)
    out = []
    for name in ("dual", "single"):
        rec = _record(f"tsid.tick.{name}", data[name], "c++")
        rec.update(solver="eiquadprog-fast", solved=bool(data[f"{name}_solved"]), library="libtsid 1.10.0")
        out.append(rec)
    return out


def _bare_share(spec_dict: dict, indices: list[int], barrier, results) -> None:
    """One of `jobs` plain processes (no pool, no result writing): warm up, wait for the others,
    then run its share of the campaign and report its wall and CPU time."""
    from .campaign.worker import run_one

    run_one(spec_dict, indices[0])  # imports, model files and caches, as a pool worker's warm-up
    barrier.wait()
    t0, c0 = time.perf_counter(), time.process_time()
    for i in indices:
        run_one(spec_dict, i)
    results.put((time.perf_counter() - t0, time.process_time() - c0))


def _plain(d: dict, runs: int, jobs: int) -> tuple[float, float]:
    """The campaign split over `jobs` plain processes: (wall, CPU). They start from the same
    forkserver as the pool's workers (a clean process that imported wbosc), not as forks of this
    one: runs in this process, after the other benchmarks, measured 10-25 % slower."""
    import multiprocessing

    from .campaign.executors import _PRELOAD

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    barrier, results = ctx.Barrier(jobs), ctx.Queue()
    procs = [ctx.Process(target=_bare_share, args=(d, list(range(j, runs, jobs)), barrier, results))
             for j in range(jobs)]
    for p in procs:
        p.start()
    shares = [results.get() for _ in procs]
    for p in procs:
        p.join()
    return max(w for w, _ in shares), sum(c for _, c in shares)


def bench_campaign(runs: int = 16, duration: float = 10.0, ray: bool = True, repeats: int = 3) -> list[dict]:
    """A campaign of `runs` realistic balance runs of `duration` s: one after the other in one
    process, split over `jobs` plain processes that share nothing but the machine, through the
    local pool (all cores) and through one worker; the four back to back, `repeats` times.

    parallel_efficiency = sequential / (jobs x pool wall). It factors into what the machine gives
    `jobs` CPU-bound processes at once (machine_scaling = sequential / (jobs x plain wall)) and what
    the pool costs on top (pool_vs_plain = plain wall / pool wall). pool_utilisation = the runs'
    CPU time / (jobs x pool wall) says whether the pool kept every core busy; cpu_inflation = the
    runs' CPU time in the pool / alone says how much slower each core ran with the others busy.
    Per-run overhead = (one-worker wall - sequential) / runs, also as a fraction of one run. Each
    ratio is taken within a repetition (the machine's speed drifts between them) and reported as
    the median over repetitions. With Ray installed, the same through a local Ray cluster (its
    start-up reported apart), once."""
    import os
    import pathlib
    import statistics
    import tempfile

    from .campaign import runner
    from .campaign.spec import Spec

    spec = Spec.from_dict({"campaign": {"name": "bench", "experiment": "balance", "variant": "realistic",
                                        "runs": runs, "duration": duration, "seed": 0}})
    d = spec.to_dict()
    jobs = os.cpu_count() or 1
    reps = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(max(1, repeats)):
            seq, seq_cpu = _plain(d, runs, 1)
            plain, plain_cpu = _plain(d, runs, jobs)
            pool = runner.run(spec, pathlib.Path(tmp) / f"pool{k}", jobs=jobs, quiet=True, report=False)
            pool_cpu = sum(r["cpu_time_s"] for r in runner.read_rows(pathlib.Path(tmp) / f"pool{k}"))
            one = runner.run(spec, pathlib.Path(tmp) / f"one{k}", jobs=1, quiet=True, report=False)
            over = (one["wall_s"] - one["start_s"] - seq) / runs
            reps.append({"sequential_wall_s": seq, "sequential_cpu_s": seq_cpu, "plain_wall_s": plain,
                         "plain_cpu_s": plain_cpu, "pool_wall_s": pool["wall_s"], "pool_start_s": pool["start_s"],
                         "pool_cpu_s": pool_cpu, "one_worker_wall_s": one["wall_s"],
                         "parallel_efficiency": seq / (jobs * pool["wall_s"]),
                         "parallel_efficiency_after_start": seq / (jobs * (pool["wall_s"] - pool["start_s"])),
                         "machine_scaling": seq / (jobs * plain),
                         "pool_vs_plain": plain / pool["wall_s"],
                         "pool_utilisation": pool_cpu / (jobs * pool["wall_s"]),
                         "cpu_inflation": pool_cpu / seq_cpu,
                         "overhead_per_run_s": over, "overhead_fraction_of_run": over / (seq / runs)})
        rec = {"name": "campaign.local", "build_type": _core.build_type, "runs": runs, "run_duration_s": duration,
               "jobs": jobs, "repeats": len(reps),
               **{key: statistics.median(r[key] for r in reps) for key in reps[0]}, "repetitions": reps}
        out = [rec]
        if ray:
            try:
                import ray as _ray  # noqa: F401
            except ImportError:
                return out
            seq = rec["sequential_wall_s"]
            r = runner.run(spec, pathlib.Path(tmp) / "ray", ray="local", jobs=jobs, quiet=True, report=False)
            out.append({"name": "campaign.ray", "build_type": _core.build_type, "runs": runs,
                        "run_duration_s": duration, "jobs": jobs, "sequential_wall_s": seq, "ray_wall_s": r["wall_s"],
                        "ray_start_s": r["start_s"], "parallel_efficiency": seq / (jobs * r["wall_s"]),
                        "parallel_efficiency_after_start": seq / (jobs * (r["wall_s"] - r["start_s"]))})
    return out


THROUGHPUT_CAMPAIGNS = ("push-5", "terrain")


def bench_campaign_throughput(runs: int = 3, duration: float | None = None) -> list[dict]:
    """Runs per core-hour of the built-in push-5 and terrain campaigns: their runs 1..`runs` as a
    campaign worker runs them (campaign.worker.run_one, in this process, after run 0 as a warm-up),
    each run's wall and CPU time, and its overhead = wall − the simulation's own wall (the time in
    Simulation.run, from the run's real_time_factor): configuration, world and robot set-up,
    metrics. Both parts of that difference come from the same run, so the machine's drift, which
    makes the difference of two campaigns' walls (campaign.local's overhead) swing by ±10 %, cancels.
    runs_per_core_hour = 3600 / the median CPU time of a run (what one busy core gives; the
    sequential case, no pool). `duration` (s) overrides the spec's (tests)."""
    import statistics

    from .campaign import spec as spec_mod
    from .campaign.worker import run_one

    out = []
    for name in THROUGHPUT_CAMPAIGNS:
        d = spec_mod.load(name).to_dict()
        if duration is not None:
            d["campaign"]["duration"] = float(duration)
        run_one(d, 0)  # imports, model files, caches
        rows = [run_one(d, i) for i in range(1, runs + 1)]
        bad = [r for r in rows if r.get("status") == "error"]
        if bad:
            from .errors import InputError

            raise InputError(f"campaign throughput: a {name} run failed: {bad[0]['error']}")
        wall = [r["wall_time_s"] for r in rows]
        cpu = [r["cpu_time_s"] for r in rows]
        sim = [r["duration_s"] / r["real_time_factor"] for r in rows]
        over = [w - x for w, x in zip(wall, sim)]
        out.append({"name": f"campaign.throughput.{name}", "build_type": _core.build_type, "runs": runs,
                    "run_duration_s": float(statistics.median(r["duration_s"] for r in rows)),
                    "wall_per_run_s": statistics.median(wall), "cpu_per_run_s": statistics.median(cpu),
                    "simulation_wall_per_run_s": statistics.median(sim),
                    "overhead_per_run_s": statistics.median(over), "overhead_min_s": min(over),
                    "overhead_max_s": max(over),
                    "overhead_fraction_of_run": statistics.median(o / w for o, w in zip(over, wall)),
                    "runs_per_core_hour": 3600.0 / statistics.median(cpu),
                    "runs_per_hour_wall": 3600.0 / statistics.median(wall)})
    return out


def run(samples: int = 5000, loop_duration: float = 5.0, tsid: str | None = None, campaign_runs: int = 0,
        campaign_duration: float = 10.0, campaign_ray: bool = True, campaign_repeats: int = 3,
        walking_ticks: int = 100_000, throughput_runs: int = 3) -> list[dict]:
    ticks = bench_ticks(samples) + (bench_tsid(tsid, samples) if tsid else [])
    by = {r["name"]: r for r in ticks}
    if tsid:
        for name in ("dual", "single"):
            by[f"wbosc.tick.{name}"]["speedup_vs_tsid"] = by[f"tsid.tick.{name}"]["median_us"] / by[f"wbosc.tick.{name}"]["median_us"]
    return (bench_model(samples) + ticks + bench_robots(samples) + bench_scaling(samples) + bench_estimator(samples) + bench_planner(min(samples, 2000))
            + (bench_walking_ticks(walking_ticks) if walking_ticks else []) + bench_loop(loop_duration)
            + (bench_campaign_throughput(throughput_runs) if throughput_runs else []) + (bench_campaign(campaign_runs, campaign_duration, campaign_ray, campaign_repeats)
                                         if campaign_runs else []))


def format_table(records: list[dict]) -> str:
    lines = [f"{'name':34s} {'median_us':>10s} {'p95_us':>10s} {'max_us':>10s}  build    source"]
    for r in records:
        if r["name"].startswith("campaign.") and "parallel_efficiency" in r:
            lines.append(f"{r['name']:34s} parallel efficiency {r['parallel_efficiency']:.3f} "
                         f"({r['parallel_efficiency_after_start']:.3f} after start-up), {r['runs']} runs x "
                         f"{r['run_duration_s']:g} s on {r['jobs']} jobs"
                         + (f", overhead {1e3 * r['overhead_per_run_s']:.1f} ms/run "
                            f"({100 * r['overhead_fraction_of_run']:.1f} % of a run)" if "overhead_per_run_s" in r else ""))
            if "machine_scaling" in r:
                lines.append(f"{'':34s} = machine scaling {r['machine_scaling']:.3f} (plain processes) x pool "
                             f"{r['pool_vs_plain']:.3f}; cores busy {100 * r['pool_utilisation']:.1f} %, "
                             f"CPU per run x{r['cpu_inflation']:.3f} with all cores busy")
            continue
        if r["name"].startswith("campaign.throughput."):
            lines.append(f"{r['name']:34s} {r['runs_per_core_hour']:.0f} runs per core-hour ({r['run_duration_s']:g} s runs, "
                         f"CPU {r['cpu_per_run_s']:.2f} s a run); overhead {1e3 * r['overhead_per_run_s']:.0f} ms a run "
                         f"({100 * r['overhead_fraction_of_run']:.1f} %; {1e3 * r['overhead_min_s']:.0f}-"
                         f"{1e3 * r['overhead_max_s']:.0f} ms)")
            continue
        if r["name"] == "scaling.fit":
            lines.append(f"{r['name']:34s} tick ~ nv^{r['tick_power_of_dof']:.2f} (floor ~ nv^{r['floor_power_of_dof']:.2f}, "
                         f"controller ~ nv^{r['controller_power_of_dof']:.2f}); +{r['tick_us_per_contact']:.2f} µs a contact, "
                         f"+{r['tick_us_per_level']:.2f} µs a level")
            continue
        if "real_time_factor" in r:
            extra = "".join(f"  {k}={v:.3f}" for k, v in r.items() if k.startswith(("share", "ratio")))
            lines.append(f"{r['name']:34s} real-time factor {r['real_time_factor']:7.1f}  {r['build_type']}{extra}")
            continue
        extra = "".join(f"  {k}={r[k]:.2f}" for k in ("ratio_to_floor", "speedup_vs_tsid") if k in r)
        if "p99_9_us" in r:
            extra += f"  p99.9 {r['p99_9_us']:.1f}  max/servo period {r['max_over_servo_period']:.3f}"
            if "own" in r:
                extra += (f"  (own, best of 2 runs: p99.9 {r['own']['p99_9_us']:.1f}, max {r['own']['max_us']:.1f}"
                          f" = {r['own']['max_over_servo_period']:.3f} of the period)")
        if r.get("solved") is False:
            extra += "  (QP not solved!)"
        lines.append(f"{r['name']:34s} {r['median_us']:10.3f} {r['p95_us']:10.3f} {r['max_us']:10.1f}  "
                     f"{r['build_type']:8s} {r['source']}{extra}")
    return "\n".join(lines)


def _is_bench_file(path) -> bool:
    """A file this program wrote: a JSON list of benchmark records."""
    try:
        data = json.loads(open(path).read())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, list) and all(isinstance(r, dict) and "name" in r and "build_type" in r for r in data)


def check_json_path(path) -> None:
    """--json may name a new file or a benchmark file wbosc wrote; anything else is refused."""
    import os

    from .errors import InputError

    if os.path.isdir(path):
        raise InputError(f"--json '{path}' is a folder: name a file")
    if os.path.lexists(path) and not _is_bench_file(path):
        raise InputError(f"--json '{path}' exists and is not a benchmark file wbosc wrote: refusing to overwrite it")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise InputError(f"--json '{path}': the folder '{parent}' does not exist")


def write_json(records: list[dict], path: str) -> None:
    from .rundir import atomic_write_text, finite_json, path_lock

    with path_lock(path, "benchmark file"):
        check_json_path(path)
        atomic_write_text(path, json.dumps(finite_json(records), indent=2, allow_nan=False) + "\n")
