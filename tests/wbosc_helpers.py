"""Independent references for the WBOSC tests: constrained forward dynamics (paper eq. 30) in NumPy."""
import numpy as np

from wbosc import _core


def constrained_forward_dynamics(model, Js, Jsdqd, tau):
    """Solve [[A, Jsᵀ], [Js, 0]] [q̈; F_r] = [Uᵀτ − b − g; −J̇s q̇] (eq. 30) by least squares."""
    A, b, g = model.mass_matrix(), model.coriolis(), model.gravity()
    n, r = model.nv, Js.shape[0]
    K = np.zeros((n + r, n + r))
    K[:n, :n], K[:n, n:], K[n:, :n] = A, Js.T, Js
    rhs = np.concatenate([np.concatenate([np.zeros(6), tau]) - b - g, -Jsdqd])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return sol[:n], sol[n:]


def make_controller(model, feet, tasks, **opts):
    options = _core.WboscOptions()
    for k, v in opts.items():
        setattr(options, k, v)
    return _core.WboscController(model, [_core.ContactSpec(f) for f in feet], tasks, options)


def randomize_references(ctl, rng, gains=True):
    for name in ctl.task_names:
        t = ctl.task(name)
        m = t.dim
        t.desired_position = rng.normal(0, 0.05, m) + t.position if False else rng.normal(0, 0.05, m)
        t.desired_velocity = rng.normal(0, 0.1, m)
        t.desired_acceleration = rng.normal(0, 1.0, m)
        if gains:
            t.kp = rng.uniform(50, 300, m)
            t.kd = rng.uniform(5, 40, m)
            t.ki = rng.uniform(0, 20, m)


def task_acceleration(task, qdd, v):
    return task.jacobian @ qdd + task.jdot_qdot


def worst_task_error(model, ctl, rng, state, n: int, force_range=None, atol: float = 1e-7) -> float:
    """n random states (state(): (q, v)) with random references: the controller's torque applied to
    independently solved constrained dynamics gives the task commands (the worst deviation is
    returned), the predicted reaction forces, and, with `force_range` (dual support), the internal
    force reference (to `atol`)."""
    worst = 0.0
    for _ in range(n):
        q, v = state()
        model.update(q, v)
        randomize_references(ctl, rng)
        if force_range is not None:
            ctl.internal_force_reference = rng.uniform(*force_range, 1)
        assert ctl.compute(model) == _core.Status.OK
        assert all(rank == dim for dim, rank in ctl.level_ranks)
        d = ctl.inspect(model)
        qdd, Fr = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], ctl.torque)
        for name in ctl.task_names:
            t = ctl.task(name)
            worst = max(worst, np.abs(t.jacobian @ qdd + t.jdot_qdot - t.command).max())
        assert np.allclose(Fr, ctl.predicted_reaction_forces, atol=atol)
        if force_range is not None:
            assert abs(d["W_int"] @ Fr - ctl.internal_force_reference)[0] < atol
            assert d["Phi_rank"] == 5
    return worst
