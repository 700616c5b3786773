"""Planner design helpers (Sec. V-B): step-to-step eigenvalues and a parameter proposal.

The law analysed is x_p = x + ẋ coth(ω t′)/ω + κ (x − x_d) (the sign of κ that reproduces Table
II's eigenvalues, docs/equations.md), for a linear pendulum of height h and step period T. With a
double-support time t_c (`dual_time`, the planner's coast) the CoM moves at constant velocity for
t_c after each switch before the new foot becomes the pivot, and the law reverses the velocity
t′ − t_c after the coast: x_p = x + ẋ t_c + ẋ coth(ω (t′ − t_c))/ω + κ (x − x_d).
"""
from __future__ import annotations

import numpy as np

from . import _core
from .errors import InputError


def eigenvalues(height: float, period: float, t_prime: float, kappa: float, dual_time: float = 0.0) -> np.ndarray:
    check(height, period, t_prime, kappa, dual_time)
    return np.asarray(_core.step_to_step(height, period, t_prime, kappa, dual_time=dual_time)[1])


def check(height, period, t_prime, kappa=0.0, dual_time=0.0):
    for name, v in (("--height", height), ("--period", period), ("--t-prime", t_prime)):
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a positive number, got {v}")
    if not np.isfinite(kappa) or not -1.0 <= kappa <= 2.0:
        raise InputError(f"--kappa must be in [-1, 2] (the range the stability tool accepts), got {kappa}")
    if not np.isfinite(dual_time) or dual_time < 0:
        raise InputError(f"--dual-time must be a number of seconds >= 0, got {dual_time}")
    if dual_time >= min(t_prime, period):
        raise InputError(f"--dual-time ({dual_time} s) must be shorter than --t-prime ({t_prime} s) and "
                         f"--period ({period} s): the velocity reverses on the new foot, after the coast")


def propose(height: float, period: float, target: float = 0.8, dual_time: float = 0.0):
    """t′ and κ whose eigenvalue magnitudes are closest to `target` (grid, then refinement)."""
    check(height, period, period, 0.0, dual_time)
    if not 0 < target < 1:
        raise InputError(f"--target must be in (0, 1), got {target}")

    def cost(tp, k):
        lam = np.abs(_core.step_to_step(height, period, tp, k, dual_time=dual_time)[1])
        return float(np.sum((lam - target) ** 2))

    # t′ within the step after the coast (the paper reverses the velocity about mid-stance), κ in [0, 1]
    lo = max(0.1, dual_time + 0.02)
    best = min(((cost(tp, k), tp, k) for tp in np.linspace(lo, 0.9 * period, 60) for k in np.linspace(0.0, 1.0, 51)))
    _, tp, k = best
    for scale in (0.01, 0.002):
        best = min(((cost(t2, k2), t2, k2) for t2 in tp + scale * np.arange(-5, 6) if t2 > dual_time + 0.01
                    for k2 in k + 2 * scale * np.arange(-5, 6)))
        _, tp, k = best
    return float(tp), float(k), eigenvalues(height, period, tp, k, dual_time)


def plot_steps(height, period, t_prime, kappa, path, steps: int = 6, x0=(0.05, 0.2), dual_time: float = 0.0):
    """Phase portrait of a few steps of the PIP on flat ground under the planner's law, from a
    disturbed start (x0 = (x, ẋ) at a switch), with the footsteps marked (the coast of
    `dual_time` after each switch drawn as a straight line at constant velocity)."""
    check(height, period, t_prime, kappa, dual_time)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pip = _core.PrismaticInvertedPendulum(_core.FlatSurface(height))
    w = np.sqrt(9.81 / height)
    x, dx = x0
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k in range(steps):
        xp = x + dx * dual_time + dx / (w * np.tanh(w * (t_prime - dual_time))) + kappa * x
        s = _core.PipState(x + dx * dual_time, dx, 0.0, 0.0)
        xs, vs = [x, s.x], [dx, dx]
        for _ in range(40):
            s = pip.integrate(s, np.array([xp, 0.0, 0.0]), (period - dual_time) / 40)
            xs.append(s.x)
            vs.append(s.dx)
        ax.plot(xs, vs, lw=1, label=f"step {k + 1}")
        ax.plot(xp, 0.0, "kx")
        x, dx = s.x, s.dx
    lam = eigenvalues(height, period, t_prime, kappa, dual_time)
    ax.set_xlabel("CoM x [m] (x: footsteps)")
    ax.set_ylabel("CoM velocity [m/s]")
    ax.set_title(f"h={height} T={period} t'={t_prime} kappa={kappa} t_c={dual_time}: |lambda|=" + ", ".join(f"{abs(v):.2f}" for v in lam))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
