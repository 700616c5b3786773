"""Planner design helpers (Sec. V-B): step-to-step eigenvalues and a parameter proposal.

The law analysed is x_p = x + ẋ coth(ω t′)/ω + κ (x − x_d) (the sign of κ that reproduces Table
II's eigenvalues, docs/equations.md), for a linear pendulum of height h and step period T.
"""
from __future__ import annotations

import numpy as np

from . import _core
from .errors import InputError


def eigenvalues(height: float, period: float, t_prime: float, kappa: float) -> np.ndarray:
    check(height, period, t_prime, kappa)
    return np.asarray(_core.step_to_step(height, period, t_prime, kappa)[1])


def check(height, period, t_prime, kappa=0.0):
    for name, v in (("--height", height), ("--period", period), ("--t-prime", t_prime)):
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a positive number, got {v}")
    if not np.isfinite(kappa) or not -1.0 <= kappa <= 2.0:
        raise InputError(f"--kappa must be in [-1, 2] (the range the stability tool accepts), got {kappa}")


def propose(height: float, period: float, target: float = 0.8):
    """t′ and κ whose eigenvalue magnitudes are closest to `target` (grid, then refinement)."""
    check(height, period, 1.0)
    if not 0 < target < 1:
        raise InputError(f"--target must be in (0, 1), got {target}")

    def cost(tp, k):
        lam = np.abs(_core.step_to_step(height, period, tp, k)[1])
        return float(np.sum((lam - target) ** 2))

    # t′ within the step (the paper reverses the velocity about mid-stance), κ in [0, 1]
    best = min(((cost(tp, k), tp, k) for tp in np.linspace(0.1, 0.9 * period, 60) for k in np.linspace(0.0, 1.0, 51)))
    _, tp, k = best
    for scale in (0.01, 0.002):
        best = min(((cost(t2, k2), t2, k2) for t2 in tp + scale * np.arange(-5, 6) if t2 > 0
                    for k2 in k + 2 * scale * np.arange(-5, 6)))
        _, tp, k = best
    return float(tp), float(k), eigenvalues(height, period, tp, k)


def plot_steps(height, period, t_prime, kappa, path, steps: int = 6, x0=(0.05, 0.2)):
    """Phase portrait of a few steps of the PIP on flat ground under the planner's law, from a
    disturbed start (x0 = (x, ẋ) at a switch), with the footsteps marked."""
    check(height, period, t_prime, kappa)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pip = _core.PrismaticInvertedPendulum(_core.FlatSurface(height))
    w = np.sqrt(9.81 / height)
    x, dx = x0
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k in range(steps):
        xp = x + dx / (w * np.tanh(w * t_prime)) + kappa * x
        s = _core.PipState(x, dx, 0.0, 0.0)
        xs, vs = [x], [dx]
        for _ in range(40):
            s = pip.integrate(s, np.array([xp, 0.0, 0.0]), period / 40)
            xs.append(s.x)
            vs.append(s.dx)
        ax.plot(xs, vs, lw=1, label=f"step {k + 1}")
        ax.plot(xp, 0.0, "kx")
        x, dx = s.x, s.dx
    lam = eigenvalues(height, period, t_prime, kappa)
    ax.set_xlabel("CoM x [m] (x: footsteps)")
    ax.set_ylabel("CoM velocity [m/s]")
    ax.set_title(f"h={height} T={period} t'={t_prime} kappa={kappa}: |lambda|=" + ", ".join(f"{abs(v):.2f}" for v in lam))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
