"""Fuzzing the robot side (Hypothesis): the model update, the WBOSC controller and the state
estimator on random, broken and hostile input.

Properties:
  * RobotModel.update: OK with finite results (and a unit base quaternion), or an error status;
    an error on a bad entry keeps the previous results, an overflow (finite input, non-finite
    results) leaves the model not updated. Never a crash, never OK with NaN.
  * WboscController.compute: OK with finite torques within the torque limits, or an error status
    with the safe command (the last good torque for `hold_ticks` ticks, then zero). After any
    sequence, sane references on a sane state give OK again (no poisoned internal state).
  * StateEstimator: on any stream of gyro and mocap messages (out of order, duplicated, NaN,
    all LEDs occluded, huge time jumps) its orientations stay finite rotations and its base
    state finite.

Budgets are fixed (derandomized, no example database): CI runs the same cases every time.
COUNTS records how many examples each test ran (printed at the end of the module with -s).
"""
import collections

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

import wbosc
from wbosc import _core

S = _core.Status
COUNTS = collections.Counter()
# the strategies overflow on purpose (LEDs times 1e300): NumPy's warnings about it are noise
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


# Budgets (examples per test) and sequence lengths: the whole file runs in about 30 s on a busy
# 2-core machine.
N_MODEL, N_CONTROLLER, N_ORIENTATION, N_FULL = 500, 100, 200, 120
NTICKS = st.integers(1, 5)
NMESSAGES = st.integers(1, 20)
NTICKS_ESTIMATOR = st.integers(1, 10)


def fuzz_settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# values that break naive code: non-finite, overflowing when squared or summed, subnormal
SPECIAL = [np.nan, np.inf, -np.inf, 1e308, -1e308, 1e200, -1e155, 1e155, 1e-310, -0.0, 0.0]
BAD_FLOAT = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True, width=64))
SEED = st.integers(0, 2**32 - 1)
CORRUPTIONS = {p: st.lists(st.tuples(st.integers(0, 2**16), BAD_FLOAT), max_size=p) for p in range(1, 5)}
# The helpers below take Hypothesis's `draw` and use only the strategies above (built once:
# building strategies per draw made the file ten times slower).


def uniform(draw, shape, lo, hi):
    """Plausible values, uniform in [lo, hi]: Hypothesis draws only the seed (fast to generate;
    the broken values come from `corrupted` and the *kind* choices, which it shrinks). Seed 0
    gives all zeros (lo = -hi) or all lo."""
    seed = draw(SEED)
    if seed == 0:
        return np.full(shape, 0.0 if lo == -hi else lo)
    return np.random.default_rng(seed).uniform(lo, hi, shape)


def vec(draw, n, scale):
    return uniform(draw, n, -scale, scale)


def corrupted(draw, x, p=3):
    """x with up to p entries replaced by special or arbitrary floats."""
    x = np.array(x, dtype=float)
    for i, val in draw(CORRUPTIONS[p]):
        x.flat[i % x.size] = val
    return x


QUAT_KIND = st.sampled_from(["unit", "unit", "scaled", "zero", "tiny", "huge", "overflow", "nan"])
SCALE = st.floats(1e-5, 1e5)
INDEX4 = st.integers(0, 3)


def quaternion(draw):
    kind = draw(QUAT_KIND)
    u = vec(draw, 4, 1.0)
    if not np.linalg.norm(u) > 1e-3:
        u = np.array([0.0, 0.0, 0.0, 1.0])
    u = u / np.linalg.norm(u)
    if kind == "unit":
        return u
    if kind == "scaled":
        return u * draw(SCALE)
    if kind == "zero":
        return np.zeros(4)
    if kind == "tiny":
        return u * 1e-9
    if kind == "huge":
        return u * 1e150
    if kind == "overflow":
        return u * 1e300  # the norm overflows
    q = u.copy()
    q[draw(INDEX4)] = np.nan
    return q


def state(draw, model, corrupt=True):
    q = model.neutral_configuration()
    q[:3] = vec(draw, 3, 2.0)
    q[3:7] = quaternion(draw) if corrupt else pin.Quaternion(pin.exp3(vec(draw, 3, 0.3))).coeffs()
    lo, hi = model.joint_lower_limits, model.joint_upper_limits
    q[7:] = lo + (hi - lo) * uniform(draw, model.num_actuated, 0.0, 1.0)
    v = vec(draw, model.nv, 5.0 if corrupt else 1.0)
    if corrupt:
        x = corrupted(draw, np.concatenate([q, v]))
        q, v = x[: model.nq], x[model.nq:]
    return q, v


@pytest.fixture(scope="module")
def hume_setup():
    info = wbosc.hume()
    return info, info.robot_model()


def results(model):
    out = [model.mass_matrix(), model.mass_matrix_inverse(), model.coriolis(), model.gravity(),
           model.com_position(), model.com_velocity(), model.com_jacobian(), model.com_jdot_qdot(), model.base_rotation()]
    for f in model.tracked_frames:
        out += [model.frame_position(f), model.frame_rotation(f), model.frame_jacobian(f), model.frame_jdot_qdot(f)]
    return out


# ------------------------------------------------------------------ RobotModel.update

def test_fuzz_model_update(hume_setup):
    info, _ = hume_setup
    model = info.robot_model()  # its own: leaves the shared one alone

    @fuzz_settings(N_MODEL)
    @given(st.data())
    def run(data):
        COUNTS["model.update"] += 1
        assert model.try_update(*state(data.draw, model, corrupt=False)) == S.OK  # each example starts from a good state
        before = [r.copy() for r in results(model)]
        q, v = state(data.draw, model)
        s = model.try_update(q, v)
        note(f"status {s}, index {model.last_error_index}")
        if s == S.OK:
            assert all(np.isfinite(r).all() for r in results(model))
            assert abs(np.linalg.norm(model.q[3:7]) - 1.0) < 1e-12
            assert np.array_equal(model.v, v)
            return
        assert s in (S.NON_FINITE_INPUT, S.BAD_QUATERNION)
        if model.last_error_index >= 0 or s == S.BAD_QUATERNION:  # a bad entry: nothing computed
            assert all(np.array_equal(a, b) for a, b in zip(before, results(model)))
        else:  # finite input whose results overflow: no results until the next good update
            assert np.isfinite(q).all() and np.isfinite(v).all()
            assert not model_updated(model)

    run()


def model_updated(model):
    try:
        model.mass_matrix()
        return True
    except RuntimeError:
        return False


def is_rotation(R, tol=1e-9):
    return bool(np.isfinite(R).all() and np.abs(R.T @ R - np.eye(3)).max() < tol and abs(np.linalg.det(R) - 1) < 3 * tol)


def not_a_rotation(R):
    """Clearly not a rotation (the controller's own tolerance is 1e-6 on |RᵀR − I|)."""
    return not (np.isfinite(R).all() and np.abs(R.T @ R - np.eye(3)).max() <= 2e-6 and np.linalg.det(R) > 0)


# ------------------------------------------------------------------ WboscController.compute

LIMIT = np.array([50.0, 150.0, 150.0, 50.0, 150.0, 150.0])


def make(model, kind, hold):
    opt = _core.WboscOptions()
    opt.hold_ticks = hold
    opt.torque_limit = LIMIT
    if kind == "single":
        tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [1, 0]),
                 _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame="rfoot", priority=1)]
        return _core.WboscController(model, [_core.ContactSpec("lfoot")], tasks, opt)
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [2, 1, 0]),
             _core.TaskSpec("knee", "joint_position", [2, 5], priority=1)]
    ctl = _core.WboscController(model, [_core.ContactSpec("lfoot"), _core.ContactSpec("rfoot")], tasks, opt)
    ctl.internal_force_mode = "statics" if kind == "statics" else "user"
    return ctl


ROT_KIND = st.sampled_from(["rotation", "rotation", "scaled", "random", "zero", "reflection", "corrupt"])
ROT_SCALE = st.floats(0.5, 2.0)
FIELDS = ["desired_acceleration", "desired_position", "desired_velocity", "feedforward_force", "integral_limit",
          "kd", "ki", "kp"]
FIELD = st.sampled_from(FIELDS)
STATE_KIND = st.sampled_from(["none", "good", "corrupt"])
GAIN = st.one_of(st.floats(0, 2), st.sampled_from(SPECIAL))


def rotation(draw):
    kind = draw(ROT_KIND)
    R = pin.exp3(vec(draw, 3, 3.0))
    if kind == "scaled":
        return R * draw(ROT_SCALE)
    if kind == "random":
        return uniform(draw, (3, 3), -2.0, 2.0)
    if kind == "zero":
        return np.zeros((3, 3))
    if kind == "reflection":
        return -R
    if kind == "corrupt":
        return corrupted(draw, R, 2)
    return R


def references(draw, dim):
    """One task's reference fields: mostly plausible, sometimes one of them corrupted."""
    out = {
        "desired_position": vec(draw, dim, 0.5),
        "desired_velocity": vec(draw, dim, 1.0),
        "desired_acceleration": vec(draw, dim, 5.0),
        "kp": uniform(draw, dim, 0.0, 400.0),
        "kd": uniform(draw, dim, 0.0, 40.0),
        "ki": uniform(draw, dim, 0.0, 20.0),
        "feedforward_force": vec(draw, dim, 50.0),
    }
    if draw(st.booleans()):
        field = draw(FIELD)
        out[field] = corrupted(draw, out.get(field, np.full(dim, np.inf)), 2)
    return out


def tick_input(draw, model, ctl):
    kind = draw(STATE_KIND)
    tick = {"state": None if kind == "none" else state(draw, model, corrupt=kind == "corrupt")}
    tick["tasks"] = {n: references(draw, ctl.task(n).dim) for n in ctl.task_names if draw(st.booleans())}
    tick["rotation"] = rotation(draw) if draw(st.booleans()) else None
    if ctl.num_internal_forces:
        tick["internal"] = corrupted(draw, vec(draw, ctl.num_internal_forces, 30.0), 1) if draw(st.booleans()) else None
        tick["feedback"] = draw(st.booleans())
        tick["measured"] = corrupted(draw, vec(draw, 6, 100.0), 1)
        tick["gain"] = draw(GAIN)
    return tick


def apply(ctl, model, tick):
    if tick["state"] is not None:
        model.try_update(*tick["state"])
    for name, fields in tick["tasks"].items():
        t = ctl.task(name)
        for k, val in fields.items():
            setattr(t, k, val)
    if tick["rotation"] is not None:
        ctl.task("body").desired_rotation = tick["rotation"]
    if ctl.num_internal_forces:
        if tick["internal"] is not None and ctl.internal_force_mode == "user":
            ctl.internal_force_reference = tick["internal"]
        ctl.internal_force_feedback = tick["feedback"]
        ctl.measured_joint_torque = tick["measured"]
        ctl.internal_force_gain = tick["gain"]


def sane(ctl, model, info):
    """A good state and references holding it (the task positions of a failed tick are stale:
    one tick without position gains refreshes them)."""
    q = model.neutral_configuration()
    q[2] = 0.85
    q[7:] = info.metadata["crouched_pose"]
    model.update(q, np.zeros(model.nv))
    for kp in (0.0, 100.0):
        for name in ctl.task_names:
            t = ctl.task(name)
            z = np.zeros(t.dim)
            t.desired_position, t.desired_velocity, t.desired_acceleration = t.position, z, z
            t.kp, t.kd, t.ki = np.full(t.dim, kp), np.full(t.dim, 20.0), z
            t.feedforward_force, t.integral_limit = z, np.full(t.dim, np.inf)
        ctl.task("body").desired_rotation = np.eye(3)
        if ctl.num_internal_forces:
            if ctl.internal_force_mode == "user":
                ctl.internal_force_reference = np.zeros(ctl.num_internal_forces)
            ctl.internal_force_gain = 0.0
            ctl.measured_joint_torque = np.zeros(6)
        if kp == 0.0:
            ctl.compute(model)


@pytest.mark.parametrize("kind", ["dual", "statics", "single"])
def test_fuzz_controller(hume_setup, kind):
    info, _ = hume_setup
    model = info.robot_model()

    @fuzz_settings(N_CONTROLLER)
    @given(st.data(), st.integers(0, 3))
    def run(data, hold):
        COUNTS[f"controller.{kind}"] += 1
        ctl = make(model, kind, hold)
        sane(ctl, model, info)
        assert ctl.compute(model) == S.OK
        good, bad_ticks, R_des = ctl.torque, 0, np.eye(3)
        for _ in range(data.draw(NTICKS, label="ticks")):
            tick = tick_input(data.draw, model, ctl)
            note(f"tick {tick}")
            apply(ctl, model, tick)
            if tick["rotation"] is not None:
                R_des = tick["rotation"]
            s = ctl.compute(model)
            tau = ctl.torque
            note(f"status {s}")
            assert ctl.last_status == s
            assert np.isfinite(tau).all()
            if not_a_rotation(R_des):
                assert s != S.OK  # a desired "rotation" that is not one is refused, not tracked
            if s == S.OK:
                assert (np.abs(tau) <= LIMIT).all()
                good, bad_ticks = tau, 0
            else:
                assert s in (S.NON_FINITE_INPUT, S.INFEASIBLE, S.FACTORIZATION_FAILED, S.NOT_UPDATED)
                bad_ticks += 1
                expected = good if bad_ticks <= hold else np.zeros(6)
                assert np.array_equal(tau, expected), (bad_ticks, hold)
        # nothing poisoned: sane references on a sane state work again
        sane(ctl, model, info)
        assert ctl.compute(model) == S.OK
        assert all(np.isfinite(ctl.task(n).integral).all() for n in ctl.task_names)

    run()


# ------------------------------------------------------------------ StateEstimator

@pytest.fixture(scope="module")
def pattern():
    info = wbosc.hume()
    model = info.robot_model(tracked_frames=list(info.metadata["torso_leds"]))
    model.update(model.neutral_configuration(), np.zeros(model.nv))
    return np.array([model.frame_position(n) for n in info.metadata["torso_leds"]])



STAMP_KIND = st.sampled_from(["next", "next", "next", "same", "older", "jump", "special"])
STEP = st.floats(1e-4, 5e-3)
BACK = st.floats(1e-4, 2.0)
JUMP = st.sampled_from([10.0, 1e6, 1e12, 1e300])
SPECIAL_STAMP = st.sampled_from(SPECIAL)
LED_KIND = st.sampled_from(["clean", "clean", "corrupt", "huge", "occluded", "some"])
HUGE = st.sampled_from([1e150, 1e300])
GYRO_KIND = st.sampled_from(["plain", "plain", "corrupt", "huge"])
LAMBDA = st.sampled_from([0.0, 1.0, 100.0])


def stamp(draw, t):
    """The next stamp after t: in order mostly; sometimes repeated, older, a huge jump or not finite."""
    kind = draw(STAMP_KIND)
    if kind == "next":
        return t + draw(STEP)
    if kind == "same":
        return t
    if kind == "older":
        return t - draw(BACK)
    if kind == "jump":
        return t + draw(JUMP)
    return draw(SPECIAL_STAMP)


def leds(draw, pat):
    R = pin.exp3(vec(draw, 3, 3.0))
    y = (R @ pat.T).T + vec(draw, 3, 2.0) + uniform(draw, pat.shape, -1e-3, 1e-3)
    kind = draw(LED_KIND)
    vis = [True] * len(pat)
    if kind == "corrupt":
        y = corrupted(draw, y, 4)
    elif kind == "huge":
        y = y * draw(HUGE)
    elif kind == "occluded":
        vis = [False] * len(pat)
    elif kind == "some":
        vis = [bool(b) for b in uniform(draw, len(pat), 0.0, 1.0) > 0.5]
    return y, vis


def gyro(draw):
    w = vec(draw, 3, 5.0)
    kind = draw(GYRO_KIND)
    return corrupted(draw, w, 2) if kind == "corrupt" else w * 1e300 if kind == "huge" else w


def test_fuzz_estimator_orientation_streams(hume_setup, pattern):
    info, model = hume_setup

    @fuzz_settings(N_ORIENTATION)
    @given(st.data())
    def run(data):
        COUNTS["estimator.orientation"] += 1
        est = _core.StateEstimator(model, list(pattern), lambda_=data.draw(LAMBDA))
        t_gyro = t_mocap = 0.0
        for _ in range(data.draw(NMESSAGES, label="messages")):
            if data.draw(st.booleans()):
                t_gyro = stamp(data.draw, t_gyro)
                w = gyro(data.draw)
                note(f"gyro {t_gyro} {w}")
                est.add_gyro(t_gyro, w)
            else:
                t_mocap = stamp(data.draw, t_mocap)
                y, vis = leds(data.draw, pattern)
                note(f"mocap {t_mocap} {y} {vis}")
                est.add_mocap(t_mocap, y, vis)
            for R in (est.rotation, est.gyro_only_rotation, est.mocap_only_rotation):
                assert is_rotation(R), R
            assert np.isfinite(est.pattern_centre).all()
            t_gyro = t_gyro if np.isfinite(t_gyro) else 0.0
            t_mocap = t_mocap if np.isfinite(t_mocap) else 0.0

    run()


def test_fuzz_estimator_full_update(hume_setup, pattern):
    info = hume_setup[0]
    model = info.robot_model()
    feet = [model.tracked_frames.index(info.foot_frames[s]) for s in sorted(info.foot_frames)]

    @fuzz_settings(N_FULL)
    @given(st.data())
    def run(data):
        COUNTS["estimator.update"] += 1
        est = _core.StateEstimator(model, list(pattern), feet, lambda_=1.0)
        q0 = model.neutral_configuration()
        q0[2] = 0.85
        q0[7:] = info.metadata["crouched_pose"]
        model.update(q0, np.zeros(model.nv))
        t = 0.0
        for _ in range(data.draw(NTICKS_ESTIMATOR, label="ticks")):
            t = stamp(data.draw, t)
            y, vis = leds(data.draw, pattern)
            qj = corrupted(data.draw, q0[7:] + vec(data.draw, 6, 0.3), 1)
            vj = corrupted(data.draw, vec(data.draw, 6, 3.0), 1)
            contact = [data.draw(st.booleans()), data.draw(st.booleans())]
            stance = contact if data.draw(st.booleans()) else None
            args = (t, stamp(data.draw, t), gyro(data.draw), stamp(data.draw, t), data.draw(st.booleans()), y, vis,
                    qj, vj, contact, stance)
            note(f"tick {args}")
            q, v, status = _core.estimator_update(est, model, *args)
            assert np.isfinite(q).all() and np.isfinite(v).all(), (q, v, status)
            assert abs(np.linalg.norm(q[3:7]) - 1) < 1e-9
            model.try_update(q, v)  # as the robot software does; may refuse a huge state, never crash
            t = t if np.isfinite(t) else 0.0

    run()


def test_fuzz_counts():
    """Runs last in this module: every fuzz test ran its full budget."""
    print("\nfuzz cases run:", dict(COUNTS), "total", sum(COUNTS.values()))
    budgets = {"model.update": N_MODEL, "controller.dual": N_CONTROLLER, "controller.statics": N_CONTROLLER,
               "controller.single": N_CONTROLLER, "estimator.orientation": N_ORIENTATION, "estimator.update": N_FULL}
    if set(COUNTS) != set(budgets):
        pytest.skip("run the whole module to count the fuzz cases")
    for name, n in budgets.items():
        assert COUNTS[name] >= n, name
