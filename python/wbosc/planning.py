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
