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
