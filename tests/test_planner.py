"""The PIP model, the velocity-reversal planner and the stability analysis (Sec. V, App. B)."""
import numpy as np
import pytest

from wbosc import _core as c
from wbosc import planning
from wbosc.errors import InputError

G = 9.81


def lipm_step(state, h, tpx, tpy):
    w = np.sqrt(G / h)
    return (state.x + state.dx / (w * np.tanh(w * tpx)), state.y + state.dy / (w * np.tanh(w * tpy)))


def test_pip_on_flat_ground_is_the_linear_pendulum(rng):
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(0.9))
    for _ in range(20):
        s = c.PipState(*rng.normal(0, 0.2, 4))
        foot = np.array([rng.normal(0, 0.1), rng.normal(0, 0.1), 0.0])
        T = 0.3
        out = pip.integrate(s, foot, T)
        w = np.sqrt(G / 0.9)
        x = foot[0] + (s.x - foot[0]) * np.cosh(w * T) + s.dx / w * np.sinh(w * T)  # eq. 13
        assert out.x == pytest.approx(x, abs=1e-9)


def test_pip_on_a_slope_matches_eq_51():
    """On z = h0 + a x, z̈ from eq. 51 keeps the CoM on the surface: z(t) = h(x(t)) along the
    integrated path means ż = a ẋ and the x-dynamics satisfy ẍ = (g + a ẍ)/z (x − x_p)."""
    a = 0.2
    pip = c.PrismaticInvertedPendulum(c.SlopedSurface(0.9, a, 0.0))
    s = c.PipState(0.1, 0.3, 0.0, 0.0)
    acc = pip.acceleration(s, np.array([0.0, 0.0, 0.0]))[0]
    z = 0.9 + a * s.x
    zdd = a * acc
    assert acc == pytest.approx((G + zdd) / z * (s.x - 0.0), rel=1e-12)


def test_flat_newton_footstep_equals_the_analytic_law(rng):
    planner_pip = c.PrismaticInvertedPendulum(c.FlatSurface(0.9))
    planner = c.PhaseSpacePlanner(planner_pip)
    p = c.PlannerParams()
    p.kappa_x = p.kappa_y = 0.0
    p.max_step_x = p.max_step_y = 10.0
    p.min_step_y = p.min_foot_separation = -10.0
    p.max_foot_separation = 10.0
    for _ in range(100):
        now = c.PipState(rng.normal(0, 0.05), rng.normal(0, 0.3), rng.normal(0, 0.05), rng.normal(0, 0.3))
        stance = np.array([rng.normal(0, 0.1), rng.normal(0, 0.15), 0.0])
        r = planner.plan(now, stance, rng.uniform(0.05, 0.3), -1, 0.0, p)
        assert r.converged and r.iterations <= 3
        sw = r.switch_state
        assert r.footstep == pytest.approx(lipm_step(sw, 0.9, p.t_prime_x, p.t_prime_y), abs=1e-6)


def test_double_support_coast_shifts_the_flat_footstep_as_the_analytic_law(rng):
    """dual_time: the CoM coasts for t_c after the switch, then the new foot is the pivot until
    t′: on flat ground x_p = (x + ẋ t_c) + ẋ coth(ω (t′ − t_c))/ω, and the velocity reverses at t′."""
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(0.9))
    planner = c.PhaseSpacePlanner(pip)
    p = c.PlannerParams()
    p.kappa_x = p.kappa_y = 0.0
    p.max_step_x = p.max_step_y = 10.0
    p.min_step_y = p.min_foot_separation = -10.0
    p.max_foot_separation = 10.0
    p.dual_time = 0.064
    for _ in range(50):
        now = c.PipState(rng.normal(0, 0.05), rng.normal(0, 0.3), rng.normal(0, 0.05), rng.normal(0, 0.3))
        r = planner.plan(now, np.array([0.0, 0.1, 0.0]), rng.uniform(0.05, 0.3), -1, 0.0, p)
        sw = r.switch_state
        coasted = c.PipState(sw.x + sw.dx * p.dual_time, sw.dx, sw.y + sw.dy * p.dual_time, sw.dy)
        expect = lipm_step(coasted, 0.9, p.t_prime_x - p.dual_time, p.t_prime_y - p.dual_time)
        assert r.converged and r.footstep == pytest.approx(expect, abs=1e-6)
        after = pip.integrate(coasted, np.array([r.footstep[0], r.footstep[1], 0.0]), p.t_prime_x - p.dual_time)
        assert abs(after.dx) < 1e-6
        # the predicted path (for plots) coasts too: straight at the switch velocity until t_c
        p.want_path = True
        path = np.array(planner.plan(now, np.array([0.0, 0.1, 0.0]), 0.1, -1, 0.0, p).path)
        p.want_path = False
        post = path[path[:, 3] == 1.0]
        t = post[:, 0] - post[0, 0]
        k = t <= p.dual_time
        sw2 = planner.plan(now, np.array([0.0, 0.1, 0.0]), 0.1, -1, 0.0, p).switch_state
        assert k.sum() > 3 and np.allclose(post[k, 1], sw2.x + sw2.dx * t[k], atol=1e-12)
        # and the coast moves the step: without it the footstep differs by about ẋ t_c and more
        p0 = c.PlannerParams(); p0.kappa_x = p0.kappa_y = 0.0
        p0.max_step_x = p0.max_step_y = 10.0; p0.min_step_y = p0.min_foot_separation = -10.0
        p0.max_foot_separation = 10.0
        r0 = planner.plan(now, np.array([0.0, 0.1, 0.0]), 0.1, -1, 0.0, p0)
        if abs(sw.dx) > 0.1:
            assert abs(planner.plan(now, np.array([0.0, 0.1, 0.0]), 0.1, -1, 0.0, p).footstep[0] - r0.footstep[0]) > 1e-3


def test_newton_converges_in_bounded_iterations_on_the_curved_surface(rng):
    surf = c.PiecewiseSurface(0.9, 0.07, 0.45, 0.75, 1.05, 1.35)
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(surf))
    p = c.PlannerParams()
    p.max_step_x = 10.0
    for _ in range(50):
        now = c.PipState(rng.uniform(0.3, 1.5), rng.uniform(0.0, 0.5), rng.normal(0, 0.05), rng.normal(0, 0.3))
        r = planner.plan(now, np.array([now.x - 0.05, 0.14, 0.0]), 0.2, -1, 0.0, p)
        assert r.converged and r.iterations <= 8
        # the step really reverses the velocity t' after the switch (before the goal bias)
        bias = np.clip([p.kappa_x * (r.switch_state.x - p.goal_x), p.kappa_y * (r.switch_state.y - p.goal_y)],
                       -p.max_goal_bias, p.max_goal_bias)
        foot = np.array(r.footstep) - bias
        if not r.clamped:
            # integrated as the planner does (to the first reversal time, then on to the second)
            pip = c.PrismaticInvertedPendulum(surf)
            t1, t2 = sorted((p.t_prime_x, p.t_prime_y))
            a = pip.integrate(r.switch_state, np.array([foot[0], foot[1], 0.0]), t1)
            b = pip.integrate(a, np.array([foot[0], foot[1], 0.0]), t2 - t1)
            vx, vy = (a.dx, b.dy) if p.t_prime_x <= p.t_prime_y else (b.dx, a.dy)
            assert abs(vx) < 1e-5 and abs(vy) < 1e-5  # Newton's tolerance is 1e-6 m/s


def test_reachability_clamp_and_swing_extension_engage():
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(c.FlatSurface(0.9)))
    p = c.PlannerParams()
    r = planner.plan(c.PipState(0.0, 2.0, 0.0, 0.0), np.array([0.0, 0.14, 0.0]), 0.1, -1, 0.0, p)
    assert r.clamped and r.footstep[0] == pytest.approx(r.switch_state.x + p.max_step_x)
    slow = c.PipState(0.0, 0.0, 0.03, -0.02)
    p.min_switch_velocity = 0.0
    r0 = planner.plan(slow, np.array([0.0, 0.14, 0.0]), 0.1, -1, 0.0, p)
    p.min_switch_velocity = 0.3
    r1 = planner.plan(slow, np.array([0.0, 0.14, 0.0]), 0.1, -1, 0.0, p)
    assert r0.extension == 0.0 and r1.extension > 0.0
    assert np.linalg.norm(r1.next_switch_velocity) >= 0.3 or r1.extension >= p.max_extension - 1e-9


def test_a_falling_state_gets_a_bounded_footstep():
    """Once the CoM falls toward the stance foot's height the pendulum diverges (a fall began in
    push-envelope run 77 and the plan asked for a step 8.8e7 m away): the footstep stays within
    the feet's distance of the stance foot, whatever the switch state."""
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(c.FlatSurface(0.9)))
    p = c.PlannerParams()
    cases = [  # the CoM 1.9 m past the stance foot at the switch; the CoM 5 mm above the stance
        # foot's height, where the pendulum diverges (the switch state 10^5 m away)
        (np.array([0.0, 0.14, 0.0]), c.PipState(0.6, 2.0, -0.5, -1.5), 1.0),
        (np.array([0.0, 0.14, 0.895]), c.PipState(-0.3, -1.0, 0.1, 0.4), 1e4),
        (np.array([0.0, 0.14, 0.895]), c.PipState(0.05, 0.2, 0.1, 0.0), 1e4)]
    for stance, now, far in cases:
        r = planner.plan(now, stance, 0.35, -1, 0.0, p)
        assert abs(r.switch_state.x) > far
        step = np.asarray(r.footstep) - stance[:2]
        assert np.all(np.isfinite(step)) and r.clamped
        assert abs(step[0]) <= p.max_foot_separation + 1e-12
        assert p.min_foot_separation - 1e-12 <= -step[1] <= p.max_foot_separation + 1e-12


def test_stability_tool_reproduces_table_ii():
    lam = np.sort(planning.eigenvalues(0.96, 0.354, 0.185, 0.4).real)
    assert lam == pytest.approx([-0.88, 0.70], abs=0.02)
    # the printed sign of eq. 19 gives an eigenvalue above 1 for the same parameters
    printed = np.abs(planning.eigenvalues(0.96, 0.354, 0.185, -0.4))
    assert printed.max() > 1.0


def test_stability_tool_rejects_bad_parameters():
    with pytest.raises(InputError, match="--kappa"):
        planning.eigenvalues(0.9, 0.35, 0.2, 5.0)
    with pytest.raises(InputError, match="--height"):
        planning.eigenvalues(-1, 0.35, 0.2, 0.4)


def test_closed_loop_step_to_step_map_matches_prediction():
    """The linear step-to-step map on the PIP itself (the planner's own model) has the
    eigenvalues the stability tool predicts: apply the law step after step from a small
    disturbance and fit A' by least squares."""
    h, T, tp, k = 0.9, 0.359, 0.22, 0.2
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(h))
    w = np.sqrt(G / h)
    X = np.array([0.02, 0.05])
    hist = [X.copy()]
    for _ in range(8):
        xp = X[0] + X[1] / (w * np.tanh(w * tp)) + k * X[0]
        s = pip.integrate(c.PipState(X[0], X[1], 0.0, 0.0), np.array([xp, 0.0, 0.0]), T)
        X = np.array([s.x - 0.0, s.dx])
        hist.append(X.copy())
    H = np.array(hist)
    A = np.linalg.lstsq(H[:-1], H[1:], rcond=None)[0].T
    measured = np.sort_complex(np.linalg.eigvals(A))
    predicted = np.sort_complex(planning.eigenvalues(h, T, tp, k))
    assert np.allclose(measured, predicted, atol=1e-3)


def test_step_to_step_map_with_the_double_support_coast_matches_the_planner():
    """The stability tool's map with the coast (dual_time) against the planner itself: step after
    step, the planner picks the footstep at the switch, the CoM coasts t_c, then swings on the new
    foot for T − t_c; the fitted A' has the predicted eigenvalues, and t_c = 0 gives eqs. 20-26."""
    h, T = 0.91, 0.359
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(h), 1e-3)
    planner = c.PhaseSpacePlanner(pip)
    for tp, k, tc in ((0.26, 0.2, 0.064), (0.28, 0.15, 0.064), (0.22, 0.2, 0.0)):
        p = c.PlannerParams()
        p.t_prime_x = p.t_prime_y = tp
        p.kappa_x = p.kappa_y = k
        p.dual_time = tc
        p.max_goal_bias = p.max_step_x = p.max_step_y = p.max_foot_separation = 10.0
        p.min_step_y = p.min_foot_separation = -10.0
        X = np.array([0.02, 0.05])
        hist = [X.copy()]
        for _ in range(8):
            r = planner.plan(c.PipState(X[0], X[1], 0.0, 0.0), np.array([X[0] - 0.05, 0.0, 0.0]), 0.0, -1, 0.0, p)
            s = c.PipState(X[0] + X[1] * tc, X[1], 0.0, 0.0)
            s = pip.integrate(s, np.array([r.footstep[0], 0.0, 0.0]), T - tc)
            X = np.array([s.x, s.dx])
            hist.append(X.copy())
        H = np.array(hist)
        A = np.linalg.lstsq(H[:-1], H[1:], rcond=None)[0].T
        A_tool, lam = c.step_to_step(h, T, tp, k, dual_time=tc)
        assert A == pytest.approx(np.asarray(A_tool), abs=2e-3)
        assert np.sort_complex(np.linalg.eigvals(A)) == pytest.approx(np.sort_complex(np.asarray(lam)), abs=2e-3)
    # the coast moves the eigenvalues: at Table II's t′ region the second one nears the unit circle
    assert np.abs(planning.eigenvalues(h, T, 0.22, 0.2, 0.064)).max() > 0.84
    assert np.abs(planning.eigenvalues(h, T, 0.22, 0.2)).max() == pytest.approx(0.80, abs=0.01)
    with pytest.raises(InputError, match="--dual-time"):
        planning.eigenvalues(h, T, 0.05, 0.2, 0.064)


def test_cli_plan(tmp_path):
    import subprocess
    import sys

    png = tmp_path / "steps.png"
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "plan", "--height", "0.96", "--period", "0.354",
                        "--t-prime", "0.185", "--kappa", "0.4", "--target", "0.8", "--plot", str(png)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "0.6985" in r.stdout and "-0.8880" in r.stdout and "proposal" in r.stdout
    assert png.exists() and png.stat().st_size > 5000
    r = subprocess.run([sys.executable, "-m", "wbosc.cli", "plan", "--kappa", "9"], capture_output=True, text=True)
    assert r.returncode == 2 and "--kappa" in r.stderr


def _timing_case(adapt, v0=0.55, nominal=0.3):
    """Flat ground, h = 0.9 m, stance foot under the CoM, a push that left the CoM moving forward
    at v0: with the nominal switch 0.3 s away the reversal step is 0.47 m ahead, beyond the 0.35 m
    reach."""
    pip = c.PrismaticInvertedPendulum(c.FlatSurface(0.9), 1e-3)
    p = c.PlannerParams()
    p.kappa_x = p.kappa_y = 0.0
    p.adapt_timing = adapt
    p.min_time_to_switch = 0.05
    p.max_timing_delay = 0.1
    now = c.PipState(0.0, v0, -0.02, -0.05)
    stance = np.array([0.0, 0.07, 0.0])
    return pip, p, now, stance, c.PhaseSpacePlanner(pip).plan(now, stance, nominal, -1, 0.0, p)


def test_adaptive_timing_recovers_a_push_the_fixed_timing_cannot():
    """Linear pendulum, analytic: ẋ(τ) = v0 cosh(ωτ), and the reversal step lies ẋ coth(ω t′)/ω
    ahead, so the latest switch whose step is within reach D is τ* = acosh(D ω tanh(ω t′)/v0)/ω.
    The planner picks τ*, steps exactly D ahead, and the velocity then reverses at t′."""
    pip, p, now, stance, fixed = _timing_case(adapt=False)
    w = np.sqrt(G / 0.9)
    assert fixed.clamped and fixed.timing_shift == 0.0 and fixed.reach_violation > 0.1
    # with the clamped step the velocity does not reverse: the robot runs away
    after = pip.integrate(fixed.switch_state, np.array([*fixed.footstep, 0.0]), p.t_prime_x)
    assert after.dx > 0.1
    _, _, _, _, adapted = _timing_case(adapt=True)
    tau = np.arccosh(p.max_step_x * w * np.tanh(w * p.t_prime_x) / 0.55) / w
    assert 0.3 + adapted.timing_shift == pytest.approx(tau, abs=1e-4)  # 0.160 s instead of 0.3 s
    assert not adapted.clamped and adapted.reach_violation == 0.0
    sw = adapted.switch_state
    assert sw.dx == pytest.approx(0.55 * np.cosh(w * tau), rel=1e-4)
    assert adapted.footstep[0] - sw.x == pytest.approx(p.max_step_x, abs=1e-4)
    after = pip.integrate(sw, np.array([*adapted.footstep, 0.0]), p.t_prime_x)
    assert abs(after.dx) < 2e-4  # the push is recovered: the velocity reverses t′ after the switch


def test_adaptive_timing_keeps_the_nominal_timing_when_the_step_is_reachable():
    _, _, _, _, fixed = _timing_case(adapt=False, v0=0.2)
    _, _, _, _, adapted = _timing_case(adapt=True, v0=0.2)
    assert not fixed.clamped and adapted.timing_shift == 0.0
    assert np.array_equal(fixed.footstep, adapted.footstep)
    # beyond the window's reach (a push too large even for the earliest switch) it picks the least violation
    _, p, _, _, hopeless = _timing_case(adapt=True, v0=2.0)
    _, _, _, _, nominal = _timing_case(adapt=False, v0=2.0)
    assert hopeless.clamped and hopeless.reach_violation < nominal.reach_violation
    assert 0.3 + hopeless.timing_shift == pytest.approx(p.min_time_to_switch)


def _same_plan(a, b):
    return (tuple(a.footstep) == tuple(b.footstep) and a.iterations == b.iterations and a.limits == b.limits
            and (a.switch_state.x, a.switch_state.dx, a.switch_state.y, a.switch_state.dy)
            == (b.switch_state.x, b.switch_state.dx, b.switch_state.y, b.switch_state.dy))


def test_a_replan_reuses_the_first_plans_switch_integration(rng):
    """The re-plan with another next-pivot height (the walking behaviour's second plan on terrain)
    takes the first plan's integration to the switch: the same result bit for bit, and only when
    it is for the same state, stance and time."""
    surf = c.PiecewiseSurface(0.9, 0.07, 0.45, 0.75, 1.05, 1.35)
    planner = c.PhaseSpacePlanner(c.PrismaticInvertedPendulum(surf))
    p = c.PlannerParams()
    for _ in range(20):
        now = c.PipState(rng.uniform(0.3, 1.5), rng.uniform(0.0, 0.5), rng.normal(0, 0.05), rng.normal(0, 0.3))
        stance = np.array([now.x - 0.05, 0.14, 0.0])
        first = planner.plan(now, stance, 0.2, -1, 0.0, p)
        known = first.nominal_switch
        assert known.valid and known.time_to_switch == 0.2 and known.state.x == first.switch_state.x
        fresh = planner.plan(now, stance, 0.2, -1, 0.07, p)
        reused = planner.plan(now, stance, 0.2, -1, 0.07, p, known)
        assert _same_plan(reused, fresh)
        # the prediction is really taken: a (deliberately) wrong state for the same keys changes the plan
        wrong = first.nominal_switch
        wrong.state = c.PipState(known.state.x + 0.05, known.state.dx, known.state.y, known.state.dy)
        assert not _same_plan(planner.plan(now, stance, 0.2, -1, 0.07, p, wrong), fresh)
        # and ignored for another state, stance or time (then the plan integrates itself)
        for other_now, other_stance, other_t in ((c.PipState(now.x + 1e-9, now.dx, now.y, now.dy), stance, 0.2),
                                                 (now, stance + np.array([0.0, 1e-9, 0.0]), 0.2), (now, stance, 0.21)):
            a = planner.plan(other_now, other_stance, other_t, -1, 0.07, p, wrong)
            b = planner.plan(other_now, other_stance, other_t, -1, 0.07, p)
            assert _same_plan(a, b)
        invalid = c.SwitchPrediction()
        assert _same_plan(planner.plan(now, stance, 0.2, -1, 0.07, p, invalid), fresh)
