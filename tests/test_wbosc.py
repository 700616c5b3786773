"""WBOSC core: projections, exactness against independent constrained dynamics, priorities,
internal forces (feedforward and feedback), feasibility, transitions, errors as values."""
import numpy as np
import pytest

from wbosc import _core

from .conftest import random_state
from .wbosc_helpers import constrained_forward_dynamics, make_controller, randomize_references, worst_task_error

DUAL = ["lfoot", "rfoot"]
PAPER_DUAL_TASKS = lambda: [  # noqa: E731  (Sec. VI-A: CoM z, yaw, pitch, roll)
    _core.TaskSpec("com", "com", [2]),
    _core.TaskSpec("body", "orientation", [2, 1, 0]),
]
PAPER_SINGLE_TASKS = lambda swing: [  # noqa: E731  (CoM z, pitch, roll, swing foot x y z)
    _core.TaskSpec("com", "com", [2]),
    _core.TaskSpec("body", "orientation", [1, 0]),
    _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame=swing),
]


def standing_state(model, info, rng, noise=0.2):
    """Crouched, both feet roughly under the hips, random velocities: contacts well-posed."""
    q = model.neutral_configuration()
    q[2] = 0.8
    q[3:7] = [0, 0, 0, 1]
    q[7:] = np.asarray(info.metadata["crouched_pose"]) + rng.normal(0, noise, 6)
    rot = rng.normal(0, 0.2, 3)
    import pinocchio as pin

    q[3:7] = pin.Quaternion(pin.exp3(rot)).coeffs()
    v = rng.normal(0, 0.5, model.nv)
    return q, v


@pytest.fixture(scope="module")
def model(hume_info):
    return hume_info.robot_model()


def test_projection_identities_at_random_states(model, rng):
    for feet in (DUAL, ["lfoot"], ["rfoot"]):
        ctl = make_controller(model, feet, PAPER_DUAL_TASKS())
        for _ in range(25):
            q, v = random_state(model, rng)
            model.update(q, v)
            assert ctl.compute(model) == _core.Status.OK
            d = ctl.inspect(model)
            Js, Ns, Ainv = d["Js"], d["Ns"], model.mass_matrix_inverse()
            scale = 1 + np.abs(Ns).max()
            assert np.abs(Js @ Ns).max() < 1e-9 * scale
            assert np.abs(Ns @ Ns - Ns).max() < 1e-9 * scale
            assert np.abs(Ns @ Ainv @ Js.T).max() < 1e-9
            # eq. 33: ŪNs is a generalized inverse of U Ns consistent with the dynamics
            UNs = Ns[6:, :]
            assert np.allclose(UNs @ d["UNs_bar"] @ UNs, UNs, atol=1e-8)


def test_internal_torques_produce_no_motion_and_only_change_internal_forces(model, hume_info, rng):
    ctl = make_controller(model, DUAL, PAPER_DUAL_TASKS())
    for _ in range(25):
        q, v = standing_state(model, hume_info, rng)
        model.update(q, v)
        assert ctl.compute(model) == _core.Status.OK
        d = ctl.inspect(model)
        assert d["Phi_rank"] == 5  # dual support: one torque direction produces no motion
        tau_int = rng.normal(0, 20, 6)
        tau0 = rng.normal(0, 20, 6)
        qdd0, F0 = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], tau0)
        qdd1, F1 = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], tau0 + d["L_star"].T @ tau_int)
        assert np.allclose(qdd0, qdd1, atol=1e-8)
        dF = F1 - F0
        # the change is a pure internal force: zero net force and zero net moment
        p = [model.frame_position(f) for f in DUAL]
        assert np.allclose(dF[:3] + dF[3:], 0, atol=1e-8)
        assert np.allclose(np.cross(p[0], dF[:3]) + np.cross(p[1], dF[3:]), 0, atol=1e-8)


@pytest.mark.parametrize("support", ["dual", "left", "right"])
def test_task_accelerations_are_exact(model, hume_info, rng, support):
    """Apply the WBOSC torque to independently solved constrained dynamics: ẍ_task = u."""
    feet = DUAL if support == "dual" else [{"left": "lfoot", "right": "rfoot"}[support]]
    swing = {"left": "rfoot", "right": "lfoot"}.get(support)
    tasks = PAPER_DUAL_TASKS() if support == "dual" else PAPER_SINGLE_TASKS(swing)
    ctl = make_controller(model, feet, tasks)
    if support == "dual":
        ctl.internal_force_mode = "user"
    worst = worst_task_error(model, ctl, rng, lambda: standing_state(model, hume_info, rng), 30,
                             (-80, 120) if support == "dual" else None)
    assert worst < 1e-8


def test_lower_priority_does_not_disturb_higher(model, hume_info, rng):
    """Level 0 (CoM z, body) stays exact while an infeasible level 1 (both feet? no: a joint
    posture of all six joints) competes for the same torques."""
    tasks = PAPER_SINGLE_TASKS("rfoot")
    tasks.append(_core.TaskSpec("posture", "joint_position", [0, 1, 2, 3, 4, 5], priority=1))
    for t in tasks[:3]:
        t.priority = 0
    ctl = make_controller(model, ["lfoot"], tasks)
    for _ in range(20):
        q, v = standing_state(model, hume_info, rng)
        model.update(q, v)
        randomize_references(ctl, rng)
        assert ctl.compute(model) == _core.Status.OK
        (d0, r0), (d1, r1) = ctl.level_ranks
        assert (d0, r0) == (6, 6) and d1 == 6 and r1 == 0  # nothing left for the posture
        d = ctl.inspect(model)
        qdd, _ = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], ctl.torque)
        for name in ("com", "body", "swing"):
            t = ctl.task(name)
            assert np.allclose(t.jacobian @ qdd + t.jdot_qdot, t.command, atol=1e-8)


def test_three_levels_partial_rank_and_exact_top(model, hume_info, rng):
    tasks = [
        _core.TaskSpec("com", "com", [2], priority=0),
        _core.TaskSpec("body", "orientation", [0, 1], priority=1),
        _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame="rfoot", priority=2),
        _core.TaskSpec("posture", "joint_position", [0, 1, 2, 3, 4, 5], priority=3),
    ]
    ctl = make_controller(model, ["lfoot"], tasks)
    for _ in range(20):
        q, v = standing_state(model, hume_info, rng)
        model.update(q, v)
        randomize_references(ctl, rng)
        assert ctl.compute(model) == _core.Status.OK
        assert [r for _, r in ctl.level_ranks] == [1, 2, 3, 0]
        d = ctl.inspect(model)
        qdd, _ = constrained_forward_dynamics(model, d["Js"], d["Js_dot_qdot"], ctl.torque)
        for name in ("com", "body", "swing"):
            t = ctl.task(name)
            assert np.allclose(t.jacobian @ qdd + t.jdot_qdot, t.command, atol=1e-7), name


def test_overdetermined_level_does_not_blow_up(model, hume_info, rng):
    """Dual support with CoM x, y, z and full orientation: 6 rows, rank 5 (CoM x-rotation about
    the foot line is uncontrollable): finite torque, reported rank 5."""
    tasks = [_core.TaskSpec("com", "com", [0, 1, 2]), _core.TaskSpec("body", "orientation", [0, 1, 2])]
    ctl = make_controller(model, DUAL, tasks)
    for _ in range(10):
        q, v = standing_state(model, hume_info, rng)
        model.update(q, v)
        randomize_references(ctl, rng)
        assert ctl.compute(model) == _core.Status.OK
        assert ctl.level_ranks == [(6, 5)]
        assert np.isfinite(ctl.torque).all() and np.abs(ctl.torque).max() < 1e4


def test_task_quantities_are_consistent(model, hume_info, rng):
    """Λ*, μ*, p* (eq. 37) reproduce the tick's single-level command τ = J*ᵀ(Λ* u + μ* + p*)."""
    ctl = make_controller(model, ["lfoot"], [_core.TaskSpec("all", "com", [2]),
                                            _core.TaskSpec("all2", "orientation", [0, 1]),
                                            _core.TaskSpec("all3", "frame_position", [0, 1, 2], frame="rfoot")])
    # one level of three tasks: stack J*, Λ* for the stack
    q, v = standing_state(model, hume_info, rng)
    model.update(q, v)
    randomize_references(ctl, rng)
    assert ctl.compute(model) == _core.Status.OK
    d = ctl.inspect(model)
    J = np.vstack([ctl.task(n).jacobian for n in ctl.task_names])
    Jstar = J @ d["UNs_bar"]
    Lam = np.linalg.inv(Jstar @ d["Phi"] @ Jstar.T)
    u = np.concatenate([ctl.task(n).command for n in ctl.task_names])
    jd = np.concatenate([ctl.task(n).jdot_qdot for n in ctl.task_names])
    psi = d["Jbar_s"] @ d["Js_dot_qdot"]
    Ns, Ainv = d["Ns"], model.mass_matrix_inverse()
    mu = -Lam @ (jd - J @ (psi + Ns @ Ainv @ model.coriolis()))
    p = -Lam @ (-J @ (Ns @ Ainv @ model.gravity()))
    assert np.allclose(Jstar.T @ (Lam @ u + mu + p), ctl.torque, atol=1e-6)
    # the per-task inspection of a single task matches the same formulas
    t = d["tasks"]["all"]
    assert np.allclose(t["J_star"], Jstar[:1], atol=1e-10)


def test_internal_force_feedback_reduces_error_by_one_plus_gain(model, hume_info):
    """A constant torque error δ between command and the torque the springs apply: with feedback
    K_F the steady internal-force error is 1/(1+K_F) of the feedforward-only error."""
    q, v = standing_state(model, hume_info, np.random.default_rng(7), noise=0.05)
    v[:] = 0
    model.update(q, v)
    delta = 3.0 * np.array([3.0, -5.0, 4.0, -2.0, 6.0, -4.0])
    results = {}
    for gain in (0.0, 1.0, 4.0):
        ctl = make_controller(model, DUAL, PAPER_DUAL_TASKS())
        ctl.internal_force_mode = "user"
        ctl.internal_force_reference = np.array([100.0])
        ctl.internal_force_feedback = gain > 0
        ctl.internal_force_gain = gain
        measured = np.zeros(6)
        for _ in range(400):  # the state is held; the actuators follow with a first-order lag
            ctl.measured_joint_torque = measured
            assert ctl.compute(model) == _core.Status.OK
            measured = measured + 0.1 * (ctl.torque + delta - measured)  # what the springs apply
        ctl.measured_joint_torque = measured
        ctl.compute(model)
        results[gain] = 100.0 - ctl.measured_internal_forces[0]
    assert abs(results[0.0]) > 1.0  # the torque error does disturb the internal force
    for gain in (1.0, 4.0):
        assert results[gain] == pytest.approx(results[0.0] / (1 + gain), rel=1e-6)


def test_statics_reference_keeps_contacts_in_friction_cones_on_wedges(model, hume_info, rng):
    """Feet on two panels tilted ±45° (normals pointing in toward the robot's midline): without
    an internal force the forces leave the cones; method 1 puts both inside and reports it."""
    q, v = standing_state(model, hume_info, rng, noise=0.0)
    q[3:7] = [0, 0, 0, 1]
    v[:] = 0
    model.update(q, v)
    s = np.sqrt(0.5)
    # left foot (+y) on a panel whose normal leans toward −y, right foot the mirror
    contacts = [_core.ContactSpec("lfoot", np.array([0, -s, s]), 0.5), _core.ContactSpec("rfoot", np.array([0, s, s]), 0.5)]
    ctl = _core.WboscController(model, contacts, PAPER_DUAL_TASKS(), _core.WboscOptions())
    ctl.internal_force_mode = "user"
    ctl.internal_force_reference = np.array([0.0])
    assert ctl.compute(model) == _core.Status.OK
    assert ctl.contact_violations != 0
    ctl.internal_force_mode = "statics"
    assert ctl.compute(model) == _core.Status.OK
    assert ctl.contact_violations == 0 and ctl.friction_margin.min() > 0
    f_int = ctl.internal_force_reference[0]
    assert f_int > 0  # pushing the feet apart, into the panels
    assert ctl.predicted_internal_forces[0] == pytest.approx(f_int, abs=1e-6)
    # forces are (nearly) along the normals: the most centred choice
    Fr = ctl.predicted_reaction_forces
    for c, n in enumerate(([0, -s, s], [0, s, s])):
        f = -Fr[3 * c:3 * c + 3]
        assert np.degrees(np.arccos(f @ n / np.linalg.norm(f))) < 10


def test_transition_force_ramp_is_continuous_and_matches_dual(model, hume_info, rng):
    """Eq. 1-2: the single-contact controller plus w·f_dual→single moves the torque smoothly from
    τ_single (w = 0) toward τ_dual (w = 1), without a jump at either end."""
    q, v = standing_state(model, hume_info, rng, noise=0.05)
    v[:] = 0
    model.update(q, v)
    dual = make_controller(model, DUAL, PAPER_DUAL_TASKS())
    dual.internal_force_mode = "off"
    assert dual.compute(model) == _core.Status.OK
    f = dual.transition_force(1)  # right foot
    single = make_controller(model, ["lfoot"], PAPER_SINGLE_TASKS("rfoot"))
    swing = single.task("swing")
    swing.desired_position = swing.position if swing.dim else None
    single.compute(model)
    swing.desired_position = single.task("swing").position
    torques = []
    for w in np.linspace(0, 1, 37):  # 0.024 s at 1.5 kHz
        swing.feedforward_force = w * f
        assert single.compute(model) == _core.Status.OK
        torques.append(single.torque)
    torques = np.array(torques)
    steps = np.abs(np.diff(torques, axis=0)).max(axis=0)
    span = np.abs(torques[-1] - torques[0])
    assert np.all(steps <= span / 36 + 1e-9)  # linear in w: equal small steps
    # at w = 1 the single-contact torque is much closer to τ_dual than at w = 0
    d0 = np.linalg.norm(torques[0] - dual.torque)
    d1 = np.linalg.norm(torques[-1] - dual.torque)
    assert d1 < 0.5 * d0


def test_non_finite_input_returns_error_and_safe_command(model, hume_info, rng):
    ctl = make_controller(model, DUAL, PAPER_DUAL_TASKS(), hold_ticks=2)
    q, v = standing_state(model, hume_info, rng)
    model.update(q, v)
    assert ctl.compute(model) == _core.Status.OK
    good = ctl.torque
    t = ctl.task("com")
    t.desired_position = np.array([np.nan])
    for k in range(4):
        assert ctl.compute(model) == _core.Status.NON_FINITE_INPUT
        assert np.isfinite(ctl.torque).all()
        assert np.array_equal(ctl.torque, good if k < 2 else np.zeros(6))
    t.desired_position = np.array([0.8])
    assert ctl.compute(model) == _core.Status.OK


def test_torque_limits_applied_and_reported(model, hume_info, rng):
    ctl = make_controller(model, ["lfoot"], PAPER_SINGLE_TASKS("rfoot"))
    q, v = standing_state(model, hume_info, rng)
    model.update(q, v)
    randomize_references(ctl, rng)
    ctl.compute(model)
    free = ctl.torque
    ctl.torque_limit = np.full(6, 0.5 * np.abs(free).max())
    ctl.compute(model)
    assert np.abs(ctl.torque).max() <= 0.5 * np.abs(free).max() + 1e-12
    assert ctl.saturated_joints != 0


def test_bad_configuration_errors(model):
    with pytest.raises(ValueError, match="unknown task type 'cop'"):
        _core.TaskSpec("x", "cop", [0])
    with pytest.raises(ValueError, match="not tracked"):
        make_controller(model, ["thigh_l"], PAPER_DUAL_TASKS())
    with pytest.raises(ValueError, match="index 3 out of range"):
        make_controller(model, DUAL, [_core.TaskSpec("c", "com", [3])])
    with pytest.raises(ValueError, match="repeated"):
        make_controller(model, DUAL, [_core.TaskSpec("c", "com", [2]), _core.TaskSpec("c", "com", [1])])
    ctl = make_controller(model, DUAL, PAPER_DUAL_TASKS())
    with pytest.raises(ValueError, match="must have 1 entries"):
        ctl.task("com").kp = np.ones(3)
    with pytest.raises(ValueError, match="unknown task 'foo'"):
        ctl.task("foo")
    single = make_controller(model, ["lfoot"], PAPER_DUAL_TASKS())
    with pytest.raises(ValueError, match="at least two contacts"):
        single.internal_force_mode = "user"


def test_task_jdot_qdot_matches_finite_differences(model, hume_info, rng):
    """Each task's J̇q̇ equals d/dt (J(q(t)) v) along the flow q(t) = q ⊕ v t."""
    tasks = [_core.TaskSpec("com", "com", [0, 1, 2]), _core.TaskSpec("body", "orientation", [0, 1, 2]),
             _core.TaskSpec("foot", "frame_position", [0, 1, 2], frame="rfoot"),
             _core.TaskSpec("imu", "orientation", [0, 1, 2], frame="imu"),
             _core.TaskSpec("knees", "joint_position", [2, 5])]
    import pinocchio as pin

    pm = pin.buildModelFromUrdf(str(hume_info.urdf), pin.JointModelFreeFlyer())
    ctl = make_controller(model, ["lfoot"], tasks)
    h = 1e-6

    def jv(q, v):
        model.update(q, v)
        ctl.compute(model)
        return {n: ctl.task(n).jacobian @ v for n in ctl.task_names}

    for _ in range(10):
        q, v = random_state(model, rng)
        model.update(q, v)
        ctl.compute(model)
        ref = {n: ctl.task(n).jdot_qdot for n in ctl.task_names}
        plus, minus = jv(pin.integrate(pm, q, v * h), v), jv(pin.integrate(pm, q, -v * h), v)
        for n in ctl.task_names:
            assert np.allclose(ref[n], (plus[n] - minus[n]) / (2 * h), atol=1e-5), n


def test_phi_pinv_uses_the_internal_force_null_space_and_matches_numpy(model, hume_info, rng):
    """Φ⁺ in dual support: one Cholesky with the known null space (the internal forces' torques),
    equal to the eigen-decomposition's thresholded pseudo-inverse; single support: plain Cholesky."""
    for feet, method, rank in ((DUAL, "known_null_space", 5), (["lfoot"], "cholesky", 6)):
        ctl = make_controller(model, feet, PAPER_DUAL_TASKS())
        for _ in range(20):
            q, v = standing_state(model, hume_info, rng)
            model.update(q, v)
            assert ctl.compute(model) == _core.Status.OK
            d = ctl.inspect(model)
            assert d["Phi_pinv_method"] == method and d["Phi_rank"] == rank
            phi = d["Phi"]
            ref = np.linalg.pinv(phi, rcond=1e-8, hermitian=True)
            assert np.abs(d["Phi_pinv"] - ref).max() < 1e-9 * np.abs(ref).max()


def test_pseudo_inverse_with_a_wrong_null_space_hint_falls_back(rng):
    a = rng.normal(size=(6, 5))
    m = a @ a.T  # rank 5
    null = np.linalg.svd(a.T)[2][-1]  # the true null vector
    ref = np.linalg.pinv(m, rcond=1e-8, hermitian=True)
    p, rank, method = _core.symmetric_pseudo_inverse(m, null[:, None] * 3.0)
    assert (rank, method) == (5, "known_null_space") and np.allclose(p, ref, atol=1e-9)
    # a wrong hint (not in the null space) must not change the answer
    p, rank, method = _core.symmetric_pseudo_inverse(m, rng.normal(size=(6, 1)))
    assert (rank, method) == (5, "eigen") and np.allclose(p, ref, atol=1e-9)
    # a hint that misses part of the null space (rank 4 matrix, one vector given)
    b = a[:, :4]
    m4 = b @ b.T
    nulls = np.linalg.svd(b.T)[2][-2:]
    p, rank, method = _core.symmetric_pseudo_inverse(m4, nulls[:1].T)
    assert (rank, method) == (4, "eigen")
    assert np.allclose(p, np.linalg.pinv(m4, rcond=1e-8, hermitian=True), atol=1e-9)
    # dependent hint columns are fine
    p, rank, method = _core.symmetric_pseudo_inverse(m4, np.hstack([nulls.T, nulls.T @ [[1.0], [2.0]]]))
    assert (rank, method) == (4, "known_null_space")
    assert np.allclose(p, np.linalg.pinv(m4, rcond=1e-8, hermitian=True), atol=1e-9)
