"""The Appendix C estimator: exact recovery, Bar-Itzhack, delay compensation, degraded input,
and in closed loop against the gyro-only and mocap-only baselines."""
import numpy as np
import pinocchio as pin
import pytest

from wbosc import _core, hume

ST = _core


@pytest.fixture(scope="module")
def pattern():
    info = hume()
    model = info.robot_model(tracked_frames=list(info.metadata["torso_leds"]))
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    return model, np.array([model.frame_position(n) for n in info.metadata["torso_leds"]])


def leds_at(R, p, pat):
    return (R @ pat.T).T + p


def rot(rng, scale=1.0):
    return pin.exp3(rng.normal(0, scale, 3))


def test_closest_quaternion_is_proper_and_matches_svd_polar(rng):
    for _ in range(200):
        R = rot(rng, 2.0)
        A = R + rng.normal(0, 0.15, (3, 3))  # a near-rotation (skewed, scaled)
        q = ST.StateEstimator.closest_quaternion(A)
        Rq = pin.Quaternion(q).toRotationMatrix()
        assert np.allclose(Rq @ Rq.T, np.eye(3), atol=1e-12) and np.linalg.det(Rq) == pytest.approx(1.0, abs=1e-12)
        U, _, Vt = np.linalg.svd(A)
        polar = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt  # closest proper rotation (Frobenius)
        assert np.allclose(Rq, polar, atol=1e-9)


def test_closest_quaternion_power_iteration_matches_the_eigen_solver(rng):
    """With a guess (the previous frame), the estimator finds K's top eigenvector by shifted power
    iteration and certifies it; it must agree with the eigen-solver to rounding, from near and far
    guesses, and a guess it cannot certify falls back to the eigen-solver."""
    worst = 0.0
    for _ in range(200):
        R = rot(rng, 2.0)
        A = R + rng.normal(0, 0.05, (3, 3))
        ref = ST.StateEstimator.closest_quaternion(A)
        for g in (ref + rng.normal(0, 1e-3, 4), rng.normal(0, 1, 4)):  # near (a frame apart), random
            q = ST.StateEstimator.closest_quaternion(A, g / np.linalg.norm(g))
            worst = max(worst, min(np.linalg.norm(q - ref), np.linalg.norm(q + ref)))
    assert worst < 1e-10
    # a guess orthogonal to the answer: power iteration cannot leave it; the certificate fails
    ref = ST.StateEstimator.closest_quaternion(np.eye(3))
    q = ST.StateEstimator.closest_quaternion(np.eye(3), np.array([1.0, 0.0, 0.0, 0.0]))
    assert min(np.linalg.norm(q - ref), np.linalg.norm(q + ref)) < 1e-12


def test_exact_recovery_with_any_three_or_more_leds(pattern, rng):
    """Noise-free LEDs and gyro: a full first frame (λ = 0: no prior needed) and then frames with
    any 3..7 visible LEDs while the body rotates at a constant rate recover the pose to 1e-9."""
    model, pat = pattern
    w = np.array([0.3, -0.5, 0.2])  # body rate, rad/s
    R0, p0 = rot(rng), np.array([0.1, -0.2, 0.9])
    est = ST.StateEstimator(model, list(pat), lambda_=0.0)
    est.add_gyro(0.0, w)
    assert est.add_mocap(0.0, leds_at(R0, p0, pat), [True] * 7) & ST.ESTIMATOR_MOCAP_USED
    assert np.allclose(est.rotation, R0, atol=1e-9)
    est.lambda_ = 1.0
    for k in range(1, 200):
        t = k * 1e-3
        est.add_gyro(t, w)
        R = R0 @ pin.exp3(w * t)
        if k % 2 == 0:
            n = rng.integers(3, 8)
            visible = np.zeros(7, bool)
            visible[rng.choice(7, n, replace=False)] = True
            st = est.add_mocap(t, leds_at(R, p0, pat), [bool(v) for v in visible])
            assert st & ST.ESTIMATOR_MOCAP_USED, (n, st)
        assert np.abs(est.rotation - R).max() < 1e-9


def test_delay_compensation_by_the_rotation_rate(pattern):
    """Mocap 5 ms late on a body turning at |ω|: the replayed estimate is nearer the present by
    about |ω|·5 ms than the raw (delayed) measurement."""
    model, pat = pattern
    w = np.array([0.0, 0.0, 2.0])
    delay = 0.005
    est = ST.StateEstimator(model, list(pat), lambda_=1.0)
    errors_est, errors_raw = [], []
    for k in range(0, 600):
        t = k / 1000.0
        est.add_gyro(t, w)
        if k % 2 == 0 and t >= delay:
            stamp = t - delay
            est.add_mocap(stamp, leds_at(pin.exp3(w * stamp), np.zeros(3), pat), [True] * 7)
            truth = pin.exp3(w * t)
            if k > 100:
                errors_est.append(np.linalg.norm(pin.log3(est.rotation.T @ truth)))
                errors_raw.append(np.linalg.norm(pin.log3(est.mocap_only_rotation.T @ truth)))
    gain = np.mean(errors_raw) - np.mean(errors_est)
    assert gain == pytest.approx(np.linalg.norm(w) * delay, rel=0.05)
    assert np.mean(errors_est) < 1e-6


def test_degraded_inputs_keep_the_estimate_finite_and_say_so(pattern, rng):
    model, pat = pattern
    est = ST.StateEstimator(model, list(pat), lambda_=1.0)
    R0, p0 = rot(rng, 0.3), np.array([0.0, 0.0, 1.0])
    w = np.array([0.1, 0.2, -0.1])
    t = 0.0
    est.add_gyro(t, w)
    assert est.add_mocap(t, leds_at(R0, p0, pat), [True] * 7) & ST.ESTIMATOR_MOCAP_USED
    truth = lambda t: R0 @ pin.exp3(w * t)  # noqa: E731
    # fewer than 3 LEDs: not observable, gyro propagation continues
    for k in range(1, 20):
        t = k * 1e-3
        est.add_gyro(t, w)
    vis = [True, True] + [False] * 5
    assert est.add_mocap(t, leds_at(truth(t), p0, pat), vis) == ST.ESTIMATOR_UNOBSERVABLE
    assert np.allclose(est.rotation, truth(t), atol=1e-9)
    # a 0.5 s dropout: gyro only, then the next frame is used
    for k in range(20, 520):
        t = k * 1e-3
        est.add_gyro(t, w)
    assert np.isfinite(est.rotation).all()
    assert est.add_mocap(t, leds_at(truth(t), p0, pat), [True] * 7) & ST.ESTIMATOR_MOCAP_USED
    assert np.linalg.norm(pin.log3(est.rotation.T @ truth(t))) < 1e-6
    # an outlier LED (10 cm off) is knocked out
    t += 1e-3
    est.add_gyro(t, w)
    leds = leds_at(truth(t), p0, pat)
    leds[3] += [0.1, 0.0, 0.0]
    st = est.add_mocap(t, leds, [True] * 7)
    assert st & ST.ESTIMATOR_OUTLIER_REMOVED and st & ST.ESTIMATOR_MOCAP_USED
    assert np.linalg.norm(pin.log3(est.rotation.T @ truth(t))) < 1e-6
    # out of order and older than the history
    assert est.add_mocap(t - 0.002, leds_at(truth(t - 0.002), p0, pat), [True] * 7) == ST.ESTIMATOR_REJECTED_OLD
    assert est.add_mocap(-5.0, leds_at(R0, p0, pat), [True] * 7) == ST.ESTIMATOR_REJECTED_OLD
    # NaN positions: treated as absent
    t += 1e-3
    est.add_gyro(t, w)
    leds = leds_at(truth(t), p0, pat)
    leds[:5] = np.nan
    assert est.add_mocap(t, leds, [True] * 7) == ST.ESTIMATOR_UNOBSERVABLE
    est.add_gyro(t + 1e-3, np.array([np.nan, 0, 0]))  # a NaN gyro sample is dropped
    assert np.isfinite(est.rotation).all() and np.isfinite(est.gyro_only_rotation).all()


def test_closed_loop_estimator_beats_gyro_only_and_mocap_only():
    from wbosc.experiments import stand

    log, timing, fell, _ = stand.simulate(seed=2, duration=4.0)
    m = stand.metrics_from_log(log, timing, fell, stand.stand_config()["support_time"])
    assert not fell
    est = m["orientation_estimate_error_rms_rad"]
    assert est < m["orientation_gyro_only_error_rms_rad"]
    assert est < m["orientation_mocap_only_error_rms_rad"]
    assert m["orientation_estimate_error_max_rad"] < 0.01
