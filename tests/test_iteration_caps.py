"""Every iterative part of the robot tick has a hard cap with a defined result when it is reached
(docs/benchmarks.md, the worst tick): the planner's RK4 integration, its Newton loop, the timing
bisection and the hybrid rule's swing extensions, and the estimator's power iteration. Each cap
is hit here on a hand-built input; the result is finite and flagged."""
import numpy as np
import pytest

from wbosc import _core as c

from .test_planner import _timing_case

CURVED = (0.9, 0.07, 0.45, 0.75, 1.05, 1.35)  # the paper's platform surface (bench: planner.plan.curved)


def _curved_case():
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(c.PiecewiseSurface(*CURVED)))
    return planner, c.PipState(0.6, 0.3, 0.0, -0.2), np.array([0.55, 0.14, 0.0])


def _finite(r):
    s = r.switch_state
    return np.isfinite(r.footstep).all() and np.isfinite([s.x, s.dx, s.y, s.dy]).all()


def test_an_integration_past_its_step_cap_takes_longer_steps_and_says_so():
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(0.9), 1e-3)
    cap = c.PrismaticInvertedPendulum.max_integration_steps
    s0, foot = c.PipState(0.0, 0.1, 0.0, -0.05), np.array([0.02, 0.0, 0.0])
    short, capped = pip.integrate_checked(s0, foot, 0.5)
    assert not capped and short.x == pip.integrate(s0, foot, 0.5).x
    # 1.5x the cap's worth of 1 ms steps: the cap's number of 1.5 ms steps, close to the exact flow
    duration = 1.5e-3 * cap
    s, capped = pip.integrate_checked(s0, foot, duration)
    assert capped and np.isfinite([s.x, s.dx, s.y, s.dy]).all()
    exact = c.PrismaticInvertedPendulum(c.FlatSurface(0.9), 1.5e-3).integrate(s0, foot, duration)
    assert (s.x, s.dx, s.y, s.dy) == (exact.x, exact.dx, exact.y, exact.dy)
    # no state at an infinite time: the state stays, flagged
    s, capped = pip.integrate_checked(s0, foot, np.inf)
    assert capped and (s.x, s.dx, s.y, s.dy) == (s0.x, s0.dx, s0.y, s0.dy)
    # a step that is not a number: the cap's number of steps, not an endless loop
    s, capped = c.PrismaticInvertedPendulum(c.FlatSurface(0.9), float("nan")).integrate_checked(s0, foot, 0.3)
    assert capped


def test_a_plan_for_an_infinite_switch_time_is_finite_and_flagged():
    planner, now, stance = _curved_case()
    r = planner.plan(now, stance, np.inf, -1, 0.0, c.PlannerParams())
    assert "integration" in r.limit_names and _finite(r)
    ok = planner.plan(now, stance, 0.15, -1, 0.0, c.PlannerParams())
    assert ok.converged and ok.limits == 0 and ok.limit_names == []


def test_newton_at_its_cap_falls_back_to_the_linear_pendulum_step():
    planner, now, stance = _curved_case()
    p = c.PlannerParams()
    p.tolerance = 0.0  # never met: Newton runs to its cap
    p.max_iterations = 10 ** 9  # more than the hard cap allows
    r = planner.plan(now, stance, 0.15, -1, 0.0, p)
    assert not r.converged and r.iterations <= c.PlanResult.max_newton_iterations
    assert "newton" in r.limit_names and _finite(r)
    # the defined result: the linear pendulum's step, the same as with no Newton step at all
    p.max_iterations = 0
    lip = planner.plan(now, stance, 0.15, -1, 0.0, p)
    assert "newton" in lip.limit_names and np.array_equal(r.footstep, lip.footstep)
    # and it differs from the converged plan (the surface is curved)
    ok = planner.plan(now, stance, 0.15, -1, 0.0, c.PlannerParams())
    assert ok.converged and np.abs(np.array(ok.footstep) - np.array(r.footstep)).max() > 1e-4


def test_the_newton_cap_is_reached_exactly_on_a_map_it_cannot_solve():
    """A stance foot at the CoM's height: the pendulum's height is clamped to 1 mm, the dynamics
    are ~1000x stiffer than the planner's linear-pendulum Jacobian assumes, and the velocity at t′
    overflows; Newton runs its max_iterations without converging and the fallback step is used."""
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(c.FlatSurface(0.9)))
    p = c.PlannerParams()
    for cap in (1, 4, 7):
        p.max_iterations = cap
        r = planner.plan(c.PipState(0.0, 0.3, 0.0, -0.2), np.array([-0.05, 0.14, 0.9]), 0.15, -1, 0.9, p)
        assert r.iterations == cap and not r.converged and "newton" in r.limit_names
        assert np.isfinite(r.footstep).all() and r.clamped  # the reach box bounds the fallback
    # unbounded max_iterations: the hard cap (here the singular Jacobian ends it first)
    p.max_iterations = 10 ** 9
    r = planner.plan(c.PipState(0.0, 0.3, 0.0, -0.2), np.array([-0.05, 0.14, 0.9]), 0.15, -1, 0.9, p)
    assert r.iterations <= c.PlanResult.max_newton_iterations and "newton" in r.limit_names
    assert np.isfinite(r.footstep).all()


def test_the_timing_bisection_stops_at_its_cap():
    pip, p, now, stance, _ = _timing_case(adapt=True)  # a push the nominal switch time cannot catch
    planner = c.PhaseSpacePlanner(pip)
    p.timing_iterations = c.PlanResult.max_timing_iterations
    at_cap = planner.plan(now, stance, 0.3, -1, 0.0, p)
    assert "timing" not in at_cap.limit_names and at_cap.timing_shift < 0 and not at_cap.clamped
    p.timing_iterations = 10 ** 9  # an endless bisection without the cap
    r = planner.plan(now, stance, 0.3, -1, 0.0, p)
    assert "timing" in r.limit_names and _finite(r)
    assert r.timing_shift == at_cap.timing_shift and np.array_equal(r.footstep, at_cap.footstep)


@pytest.mark.parametrize("step", [0.01, 0.0, -0.01, float("nan")])
def test_the_hybrid_rule_stops_at_its_cap(step):
    """A switch velocity no extension reaches: at most max_extension_steps extensions of a positive
    step (max_extension 1e9 s would be 1e11 of them), none of a step that is not positive (which
    looped forever before the cap); the last solve is the result, flagged."""
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(c.FlatSurface(0.9)))
    p = c.PlannerParams()
    p.min_switch_velocity = 1e3
    p.max_extension = 1e9
    p.extension_step = step
    r = planner.plan(c.PipState(0.0, 0.0, 0.03, -0.02), np.array([0.0, 0.14, 0.0]), 0.1, -1, 0.0, p)
    assert "extension" in r.limit_names and _finite(r) and np.isfinite(r.next_switch_velocity).all()
    if step > 0:
        assert r.extension == pytest.approx(c.PlanResult.max_extension_steps * step)
    else:
        assert r.extension == 0.0
    # within max_extension the rule ends where the parameters say, unflagged when fast enough
    p.min_switch_velocity, p.max_extension, p.extension_step = 0.3, 0.1, 0.01
    ok = planner.plan(c.PipState(0.0, 0.0, 0.03, -0.02), np.array([0.0, 0.14, 0.0]), 0.1, -1, 0.0, p)
    assert 0.0 < ok.extension <= 0.1 + 1e-9
    assert ("extension" in ok.limit_names) == (np.linalg.norm(ok.next_switch_velocity) < 0.3)


def test_the_estimators_power_iteration_falls_back_when_it_cannot_certify():
    closest = c.StateEstimator.closest_quaternion_with_method
    R = c.StateEstimator.closest_quaternion(np.eye(3))  # (x, y, z, w)
    q, method = closest(2.0 * np.eye(3), np.array([0.1, 0.0, 0.0, 1.0]))
    assert method == "power_iteration" and np.allclose(q, R)
    # a guess orthogonal to the answer (180 degrees about x for the identity): the shifted power
    # iteration stays orthogonal to it for all its products, the certificate fails, the
    # eigen-solver answers
    q, method = closest(np.eye(3), np.array([1.0, 0.0, 0.0, 0.0]))
    assert method == "eigen_solver" and np.isfinite(q).all() and abs(np.linalg.norm(q) - 1) < 1e-12
    assert abs(abs(q[3]) - 1.0) < 1e-12  # the identity rotation (either sign)
    # no answer at all (not a number): the identity, flagged
    q, method = closest(np.full((3, 3), np.nan), np.array([0.0, 0.0, 0.0, 1.0]))
    assert method == "identity" and np.array_equal(q, [0.0, 0.0, 0.0, 1.0])
