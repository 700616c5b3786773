"""The QP whole-body controller (qp_controller.hpp) against WBOSC and independent constrained
dynamics: exact tasks where no inequality is active, cones and torque limits enforced where they
are, contact release by the normal-force bound, the fallback, and errors by name."""
import numpy as np
import pinocchio as pin
import pytest

from wbosc import _core

from .wbosc_helpers import constrained_forward_dynamics

DUAL = ["lfoot", "rfoot"]


def dual_tasks(com_axes=(2,)):
    return [_core.TaskSpec("com", "com", list(com_axes)), _core.TaskSpec("body", "orientation", [2, 1, 0])]


def single_tasks():
    return [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [1, 0]),
            _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame="rfoot")]


@pytest.fixture(scope="module")
def model(hume_info):
    return hume_info.robot_model()


def crouched_state(model, info, rng):
    q = model.neutral_configuration()
    q[2] = 0.8
    q[7:] = np.asarray(info.metadata["crouched_pose"]) + rng.normal(0, 0.2, 6)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0, 0.2, 3))).coeffs()
    return q, rng.normal(0, 0.1, model.nv)


def set_references(ctl, model, seed):
    """References near the present task values (both controllers get the same ones)."""
    assert ctl.compute(model) == _core.Status.OK  # the tasks' present values
    r = np.random.default_rng(seed)
    for name in ctl.task_names:
        t = ctl.task(name)
        m = t.dim
        t.desired_position = t.position + r.normal(0, 0.01, m)
        t.desired_velocity = r.normal(0, 0.05, m)
        t.desired_acceleration = r.normal(0, 0.5, m)
        t.kp, t.kd, t.ki = r.uniform(50, 300, m), r.uniform(5, 40, m), np.zeros(m)
        t.reset_integral()


def paired_state(model, info, rng, controllers):
    """A random crouched state, and the same references near the tasks' values for each controller."""
    q, v = crouched_state(model, info, rng)
    model.update(q, v)
    seed = int(rng.integers(1 << 30))
    for c in controllers:
        set_references(c, model, seed)


def qp_options(**kw):
    o = _core.QpControllerOptions()
    # small regularizations: their bias on a task the QP can meet exactly is O(ε)
    o.acceleration_regularization, o.force_regularization, o.friction_weight = 1e-8, 1e-14, 1e-12
    o.min_normal_force, o.max_normal_force = 0.0, 1e6
    for k, v in kw.items():
        setattr(o, k, v)
    return o


def contacts(feet, friction=50.0):
    out = [_core.ContactSpec(f) for f in feet]
    for c in out:
        c.friction = friction
    return out


@pytest.mark.parametrize("case", ["single", "dual_square", "dual_paper"])
def test_same_torque_as_wbosc_where_no_inequality_is_active(model, hume_info, rng, case):
    """Where WBOSC's own solution pushes on the ground inside wide cones (no inequality of the QP
    is active), the QP's optimum is WBOSC's: the same task accelerations (against independent
    constrained dynamics) and, by Gauss's principle in its cost, the same torque, also in dual
    support where the paper's four tasks leave one direction of motion free."""
    feet, tasks = {"single": (["lfoot"], single_tasks), "dual_square": (DUAL, lambda: dual_tasks((0, 2))),
                   "dual_paper": (DUAL, dual_tasks)}[case]
    wb = _core.WboscController(model, contacts(feet), tasks())
    # the force and friction terms far below Gauss's (they too choose the free direction), and
    # Gauss's small: its O(ε) bias on the tasks then stays within the torque bound below at every
    # one of 18 000 random states per case (300 seeds of 60 states)
    qp = _core.QpController(model, contacts(feet), tasks(), qp_options(
        acceleration_regularization=1e-9, force_regularization=1e-17, friction_weight=1e-17))
    if len(feet) == 2:
        wb.internal_force_mode = qp.internal_force_mode = "user"
    compared = 0
    for _ in range(150):
        paired_state(model, hume_info, rng, (wb, qp))
        if len(feet) == 2:
            wb.internal_force_reference = qp.internal_force_reference = rng.uniform(-20, 20, 1)
        assert wb.compute(model) == _core.Status.OK
        assert qp.compute(model) == _core.Status.OK
        assert qp.qp_status == "optimal" and not qp.fallback
        f = -wb.predicted_reaction_forces.reshape(-1, 3)  # on the robot, per contact
        if f[:, 2].min() < 5.0:
            continue  # WBOSC pulls on the ground here: the QP's unilateral bound is active
        if (np.hypot(f[:, 0], f[:, 1]) > 0.5 * 50.0 * f[:, 2]).any():
            continue  # a random velocity's large tangential force: the QP's pyramid (μ = 50) may be active
        if wb.rank_deficit > 0:
            continue  # a singular task set: WBOSC's pseudo-inverse is not the problem the QP solves
        compared += 1
        d = wb.inspect(model)
        qdd, Fr = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], qp.torque)
        for name in qp.task_names:
            t = qp.task(name)
            assert np.abs(t.jacobian @ qdd + t.jdot_qdot - t.command).max() < 1e-4 * (1 + np.abs(t.command).max())
        np.testing.assert_allclose(qp.accelerations, qdd, atol=1e-6 * (1 + np.abs(qdd).max()))
        np.testing.assert_allclose(qp.predicted_reaction_forces, Fr, atol=1e-5 * (1 + np.abs(Fr).max()))
        scale = 1 + np.abs(wb.torque).max()
        assert np.abs(qp.torque - wb.torque).max() < 1e-3 * scale
        if len(feet) == 2:
            np.testing.assert_allclose(qp.predicted_internal_forces, wb.internal_force_reference, atol=1e-3)
    assert compared >= 10


def test_cones_and_torque_limits_hold_at_random_states(model, hume_info, rng):
    """Over random states and commands that ask for more than the contacts and motors give: the
    forces stay inside the friction pyramids (hence the cones' inscribed pyramid) and above the
    normal-force bound, and the torques within their limits, to solver tolerance."""
    limit = np.full(6, 40.0)
    o = _core.QpControllerOptions()
    o.torque_limit = limit
    mu = 0.3
    for feet, tasks in ((DUAL, dual_tasks), (["lfoot"], single_tasks)):
        qp = _core.QpController(model, contacts(feet, mu), tasks(), o)
        saturated = 0
        for _ in range(40):
            q, v = crouched_state(model, hume_info, rng)
            model.update(q, v)
            set_references(qp, model, int(rng.integers(1 << 30)))
            for name in qp.task_names:  # large commands
                qp.task(name).desired_acceleration = rng.normal(0, 20, qp.task(name).dim)
            assert qp.compute(model) == _core.Status.OK
            assert qp.torque.shape == (6,) and np.isfinite(qp.torque).all()
            assert np.abs(qp.torque).max() <= 40.0 + 1e-9
            saturated += qp.saturated_joints != 0
            if qp.fallback:
                continue
            f = -qp.predicted_reaction_forces.reshape(-1, 3)  # ground on robot
            fn, ft = f[:, 2], np.linalg.norm(f[:, :2], axis=1)
            assert (fn >= 1.0 - 1e-6).all()
            # the 4-facet pyramid inscribed in the cone: |f_x|, |f_y| <= μ cos(π/4) f_n
            assert (np.abs(f[:, :2]).max(axis=1) <= mu * np.cos(np.pi / 4) * fn + 1e-6 * (1 + fn)).all()
            assert (ft <= mu * fn + 1e-6 * (1 + fn)).all()
        assert saturated > 0  # the limits were reached, not only respected


def test_released_contact_carries_no_load(model, hume_info, rng):
    """Contact switching by the force bound: bounded at b N the contact's normal force is at most b;
    at 0 the foot carries nothing and the other foot carries the robot."""
    qp = _core.QpController(model, contacts(DUAL, 0.8), dual_tasks())
    q, v = crouched_state(model, hume_info, np.random.default_rng(5))
    model.update(q, v * 0)
    set_references(qp, model, 3)
    assert qp.compute(model) == _core.Status.OK
    load = -qp.predicted_reaction_forces[5]
    assert load > 20.0
    for b in (0.8 * load, 0.3 * load, 0.05 * load, 0.0):
        qp.set_normal_force_bound(1, b)
        assert qp.compute(model) == _core.Status.OK
        fn = -qp.predicted_reaction_forces[2::3]
        assert fn[1] <= max(b, 1e-3) + 1e-6
    assert abs(fn[1]) < 2e-3 and fn[0] > 50.0
    assert np.allclose(qp.predicted_reaction_forces[3:], 0, atol=2e-3)
    qp.set_normal_force_bound(1, float("inf"))  # an ordinary contact again
    assert qp.compute(model) == _core.Status.OK and -qp.predicted_reaction_forces[5] > 20.0
    with pytest.raises(ValueError, match=">= 0 N"):
        qp.set_normal_force_bound(1, -1.0)
    with pytest.raises(IndexError):
        qp.set_normal_force_bound(2, 0.5)


def test_infeasible_problem_gives_the_fallback_and_a_status(model, hume_info):
    o = _core.QpControllerOptions()
    o.min_normal_force, o.max_normal_force = 5000.0, 6000.0  # far above the robot's weight
    o.torque_limit = np.full(6, 0.5)
    qp = _core.QpController(model, contacts(DUAL), dual_tasks(), o)
    q, v = crouched_state(model, hume_info, np.random.default_rng(2))
    model.update(q, v)
    assert qp.compute(model) == _core.Status.OK
    assert qp.fallback and qp.qp_status == "infeasible"
    assert np.isfinite(qp.torque).all() and np.abs(qp.torque).max() <= 0.5


def test_non_finite_reference_returns_the_safe_command(model, hume_info):
    qp = _core.QpController(model, contacts(DUAL), dual_tasks())
    q, v = crouched_state(model, hume_info, np.random.default_rng(1))
    model.update(q, v)
    assert qp.compute(model) == _core.Status.OK
    good = qp.torque
    qp.task("com").desired_position = np.array([np.nan])
    assert qp.compute(model) == _core.Status.NON_FINITE_INPUT
    np.testing.assert_array_equal(qp.torque, good)  # held for hold_ticks ticks
    for _ in range(3):
        qp.compute(model)
    assert (qp.torque == 0).all()


def qp_cost(ctl):
    """½xᵀHx + gᵀx of the last tick's QP at the controller's solution x = (q̈, f), and the worst
    violation of its constraints (E x + e = 0, C x + c >= 0)."""
    d = ctl.problem()
    x = np.concatenate([ctl.accelerations, -ctl.predicted_reaction_forces])
    violation = max(np.abs(d["E"] @ x + d["e"]).max(), -min(0.0, (d["C"] @ x + d["c"]).min()))
    return 0.5 * x @ d["H"] @ x + d["g"] @ x, violation


def test_both_solvers_reach_the_same_optimum(model, hume_info):
    """ProxSuite (augmented Lagrangian, to its tolerance) and eiquadprog (active set, exact) on the
    same problems, torque limits and cones active at some of them: the same optimal cost, feasible
    solutions and the same accelerations. (Not the same torques to a tight tolerance: the
    internal-force direction's curvature is the friction-use weight, 1e-9, so a solution to
    ProxSuite's KKT tolerance may differ there by newtons.)"""
    rng = np.random.default_rng(7)
    o = _core.QpControllerOptions()
    o.torque_limit = np.full(6, 60.0)
    ref = _core.QpController(model, contacts(DUAL, 0.5), dual_tasks(), o)
    o.solver = "proxsuite"
    o.solver_tolerance = 1e-9
    o.max_iterations = 1000
    qp = _core.QpController(model, contacts(DUAL, 0.5), dual_tasks(), o)
    assert (ref.solver, qp.solver) == ("eiquadprog", "proxsuite")
    compared = 0
    for _ in range(10):
        paired_state(model, hume_info, rng, (ref, qp))
        assert ref.compute(model) == qp.compute(model) == _core.Status.OK
        if ref.fallback or qp.fallback:
            continue
        assert qp.iterations >= 1
        compared += 1
        (c_ref, v_ref), (c_qp, v_qp) = qp_cost(ref), qp_cost(qp)
        assert v_ref < 1e-6 and v_qp < 1e-6
        assert abs(c_qp - c_ref) <= 1e-6 * (1 + abs(c_ref))
        np.testing.assert_allclose(qp.accelerations, ref.accelerations, atol=1e-3 * (1 + np.abs(ref.accelerations).max()))
    assert compared >= 5


def test_bad_options_are_refused_by_name(model):
    for field, value, match in (("solver", "osqp", "unknown qp_solver 'osqp'"), ("friction_facets", 2, "friction_facets"),
                                ("level_weight_ratio", 0.0, "level_weight_ratio"),
                                ("acceleration_regularization", 0.0, "acceleration_regularization"),
                                ("max_normal_force", float("inf"), "normal-force bounds")):
        o = _core.QpControllerOptions()
        setattr(o, field, value)
        with pytest.raises(ValueError, match=match):
            _core.QpController(model, contacts(DUAL), dual_tasks(), o)
    o = _core.QpControllerOptions()
    o.torque_limit = np.full(5, 10.0)
    with pytest.raises(ValueError, match="torque_limit has 5 entries"):
        _core.QpController(model, contacts(DUAL), dual_tasks(), o)


def lift_transition_end_loads(log) -> np.ndarray:
    """The lifting foot's simulated normal force (N) on the last tick of each lift transition."""
    phase, swing_left, force = log["robot_phase"].ravel(), log["robot_swing_left"].ravel(), log["foot_force"]
    ends = [i - 1 for i in range(1, len(phase)) if phase[i - 1] == 2 and phase[i] == 3]
    return np.array([force[i, 2 if swing_left[i] else 5] for i in ends])


def test_qp_controller_steps_in_the_realistic_world(hume_info):
    """The QP controller in every phase of the realistic world (SEAs, latency, noise, estimator):
    20 steps without a fall, the tilt within the paper's bound, and the force-bound switching
    unloads the lifting foot over the lift transition as the transition-force ramp does (the
    simulated contact force, which lags the command through the SEA torque loops)."""
    from wbosc.experiments import balance

    log, timing, fell, steps = balance.simulate("realistic", duration=8.2, params={"controller": "qp"})
    m = balance.metrics_from_log(log, timing, fell, steps)
    assert not fell and steps >= 20
    assert m["max_orientation_error_rad"] <= 0.05
    weight = hume_info.robot_model(tracked_frames=[]).total_mass * 9.81
    loads = lift_transition_end_loads(log)
    assert len(loads) >= 20 and np.median(loads) < 0.3 * weight


@pytest.mark.parametrize("experiment,param,match", [
    ("balance", "controller=mpc", "unknown controller 'mpc' (known: wbosc, qp)"),
    ("stand", "controller=mpc", "unknown controller 'mpc' (known: wbosc, qp)"),
    ("balance", "qp_solver=osqp", "unknown qp_solver 'osqp'"),
])
def test_unknown_controller_or_solver_exits_2_in_one_line(tmp_path, experiment, param, match):
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "wbosc.cli", "run", experiment, "--duration", "0.5", "--no-video", "--param", param,
           "--out", str(tmp_path / "run")]
    if param.startswith("qp_solver"):
        cmd += ["--param", "controller=qp"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0]
    assert not (tmp_path / "run").exists()
