"""Series elastic actuators + joint torque controllers: linear model, gain schedule, energy."""
import mujoco
import numpy as np
import pytest

from wbosc import _core
from wbosc.sim import world as W

from .world_helpers import SeaWorld


def step_response(joint, gains_kind="stance", friction=0.0, tau_ref=2.0, duration=0.25):
    # 2 N·m: small enough that Kp·e stays inside the 150 N·m motor limit (no saturation)
    w = SeaWorld(lock_links=True, friction=friction)
    j = w.index(joint)
    tc = w.cfg["torque_control"]
    ff = tc["feedforward"]
    stance = _core.JointTorqueGains(tc["stance_kp"][j], tc["stance_ki"][j], tc["kd_motor"][j], tc["integral_limit"], ff)
    swing = _core.JointTorqueGains(tc["swing_kp"][j], tc["swing_ki"][j], tc["swing_kd_motor"][j], tc["integral_limit"], ff)
    ctl = _core.JointTorqueController()
    ctl.set_gains(stance, swing)
    out = []
    for _ in range(int(duration / w.dt)):
        w.motor[j] = ctl.update(tau_ref, w.spring_torque(j), w.seas[j].velocity, gains_kind == "swing", w.dt)
        w.step()
        out.append(w.spring_torque(j))
    p = w.params[j]
    params = dict(k=p.stiffness, J=p.rotor_inertia, b=p.rotor_damping,
                  kp=(stance if gains_kind == "stance" else swing).kp,
                  kd=(stance if gains_kind == "stance" else swing).kd_motor, ff=ff)
    return np.arange(1, len(out) + 1) * w.dt, np.array(out), params


def identify(t, y, target):
    """ω_n and ζ of a second-order step response from its overshoot and peak time."""
    i = int(np.argmax(y))
    overshoot = (y[i] - target) / target
    ln = np.log(overshoot)
    zeta = -ln / np.sqrt(np.pi**2 + ln**2)
    wn = np.pi / (t[i] * np.sqrt(1 - zeta**2))
    return wn, zeta


def static_gain(p):
    return (p["ff"] + p["kp"]) / (1 + p["kp"])  # τ_s/τ_ref at rest without friction or integral


@pytest.mark.parametrize("joint, kind", [("l_abduction", "stance"), ("l_knee", "stance"), ("r_knee", "stance"),
                                         ("r_knee", "swing"), ("r_hip", "swing")])
def test_locked_output_step_matches_linear_model(joint, kind):
    t, y, p = step_response(joint, kind, duration=0.25 if kind == "stance" else 0.04)
    wn, zeta = identify(t, y, 2.0 * static_gain(p))
    wn_model = _core.JointTorqueController.natural_frequency(p["k"], p["J"], p["kp"])
    zeta_model = _core.JointTorqueController.damping_ratio(p["k"], p["J"], p["kp"], p["kd"], p["b"])
    assert abs(wn / wn_model - 1) < 0.10, (wn, wn_model)
    assert abs(zeta / zeta_model - 1) < 0.10, (zeta, zeta_model)
    if kind == "stance":
        assert abs(y[-1] - 2.0 * static_gain(p)) < 0.01  # the static error of the P loop, nothing else
    # the motor damping is scheduled with the gains: the design rule ζ = 0.7 holds in both
    assert abs(zeta_model - 0.7) < 0.02


def test_motor_damping_gives_the_design_damping_ratio_for_every_joint_and_schedule():
    from wbosc import config

    cfg = W.default_world_config()
    tc, sea = cfg["torque_control"], cfg["sea"]
    for j in range(6):
        for kp, kd in ((tc["stance_kp"][j], tc["kd_motor"][j]), (tc["swing_kp"][j], tc["swing_kd_motor"][j])):
            z = _core.JointTorqueController.damping_ratio(sea["spring_stiffness"][j], sea["rotor_inertia"][j], kp, kd,
                                                          sea["rotor_damping"][j])
            assert abs(z - 0.7) < 0.02, (j, kp, kd, z)


def linear_model_response(t_end, p, ki, tau_ref=2.0, substeps=40, dt=1 / 3000):
    """Locked-output SEA (linear, integrated finely) under the PI/motor-damping law sampled at
    the DSP rate with a zero-order hold, as the DSP runs it: the reference linear model."""
    h = dt / substeps
    theta = omega = integ = 0.0
    out = []
    for _ in range(int(round(t_end / dt))):
        tau_s = p["k"] * theta
        e = tau_ref - tau_s
        integ += e * dt
        tau_m = p["ff"] * tau_ref + p["kp"] * e + ki * integ - p["kd"] * omega
        for _ in range(substeps):
            omega += h * (tau_m - p["k"] * theta - p["b"] * omega) / p["J"]
            theta += h * omega
        out.append(p["k"] * theta)
    return np.array(out)


def test_gain_schedule_changes_response_as_predicted():
    """Stance vs swing gains of the right hip (Kp 43 → 58.57, Ki 0 → 5.86): each simulated step
    response follows its own linear model, and the two differ by more than that tolerance."""
    from wbosc import config

    tc = W.default_world_config()["torque_control"]
    j = 5 - 1  # r_hip in the model's joint order
    w_sim, w_model = {}, {}
    for kind, ki in (("stance", tc["stance_ki"][j]), ("swing", tc["swing_ki"][j])):
        t, y, p = step_response("r_hip", kind, duration=0.05)
        model = linear_model_response(t[-1], p, ki)[: len(y)]
        assert np.sqrt(np.mean((y - model) ** 2)) < 0.1, kind  # within 5 % of the 2 N·m step
        w_sim[kind] = identify(t, y, y[-1])[0]
        w_model[kind] = identify(t, model, model[-1])[0]
    ratio_sim = w_sim["swing"] / w_sim["stance"]
    ratio_model = w_model["swing"] / w_model["stance"]
    assert ratio_sim > 1.03  # the swing gains make the loop faster
    assert abs(ratio_sim / ratio_model - 1) < 0.05


def test_integral_gain_on_swing_removes_friction_error():
    """With rotor stiction, the stance (P only) loop keeps a static error of
    ((1 − f) τ_ref + friction)/(1 + Kp); the swing loop's integral works it off (why Sec. IV-A
    turns it on for swing legs). The friction is exact stiction: the rotor sticks until the
    integral has wound the motor torque through the friction band (a few seconds at Table I's
    right-knee Ki), then the error decays."""
    _, y_st, p = step_response("r_knee", "stance", friction=3.0, tau_ref=10.0, duration=3.0)
    t, y_sw, _ = step_response("r_knee", "swing", friction=3.0, tau_ref=10.0, duration=12.0)
    err_stance, err_swing = abs(10.0 - y_st[-1]), abs(10.0 - y_sw[-1])
    assert err_stance > 0.05
    assert err_stance <= (10.0 * (1 - p["ff"]) + 3.0) / (1 + p["kp"]) + 0.05
    stuck = abs(10.0 - y_sw[np.searchsorted(t, 2.0)])
    assert abs(stuck - abs(10.0 - y_sw[np.searchsorted(t, 0.5)])) < 1e-3  # held by stiction
    # the integral (time constant (1 + Kp)/Ki, 7 s for Table I's right knee) works it off
    assert err_swing < 0.5 * err_stance
    assert err_swing < 0.6 * stuck


def test_sea_does_not_gain_energy_with_zero_command():
    w = SeaWorld(lock_links=False, gravity=False, friction=0.0, damping=0.0)
    w.m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    for sea in w.seas:
        sea.set_state(0.05, 0.0)  # deflected springs, links at zero
    e0 = w.energy()
    energies = []
    for _ in range(3000):  # 1 s
        w.step()
        energies.append(w.energy())
    energies = np.array(energies)
    assert e0 > 1.0
    # bounded oscillation of the discrete energy, and no secular growth
    assert energies.max() <= e0 * 1.03
    first, last = energies[:600].mean(), energies[-600:].mean()
    assert last <= first * 1.005
    # the links moved: the energy went back and forth between springs, rotors and links
    assert max(abs(w.d.qpos[qa]) for qa in w.qadr) > 0.005


def test_rotor_friction_holds_below_the_threshold_and_damping_sets_the_final_speed():
    """The rotor's Coulomb friction is solved exactly: a net torque below the friction level
    leaves it at rest; above it the implicit step's fixed point is the exact terminal speed
    (τ − F)/b; the motor torque is clamped to the limit."""
    p = _core.SeaParameters(stiffness=400.0, rotor_inertia=0.09, rotor_damping=2.0, rotor_friction=3.0,
                            spring_damping=0.0, torque_limit=100.0)
    sea = _core.SeriesElasticActuator(p)
    for _ in range(3000):
        sea.step(2.9, 0.0, 1 / 3000)
    assert sea.velocity == 0.0 and sea.angle == 0.0
    for _ in range(3000):
        sea.step(2.9, -0.2, 1 / 3000)  # the spring's pull adds to the motor's: 3.1 N·m net
    assert sea.velocity == pytest.approx((3.1 - 3.0) / 2.0, rel=1e-3)
    fast = _core.SeriesElasticActuator(p)
    for _ in range(30000):
        fast.step(1e4, 0.0, 1 / 3000)
    assert fast.velocity == pytest.approx((100.0 - 3.0) / 2.0, rel=1e-6)


def free_link_coast(deflection_damping, joint="r_knee", speed=3.0, duration=0.1):
    """The link of `joint` moving at `speed` with the torque loop asked for zero torque (a swing
    joint in free motion, no gravity): returns the spring torques, the link's final speed and the
    largest motor torque the loop asked for (before the motor's limit)."""
    w = SeaWorld(lock_links=False, gravity=False)
    tc = w.cfg["torque_control"]
    ctls = []
    for j in range(6):
        g = [_core.JointTorqueGains(tc[kp][j], tc[ki][j], tc[kd][j], tc["integral_limit"], tc["feedforward"],
                                    deflection_damping)
             for kp, ki, kd in (("stance_kp", "stance_ki", "kd_motor"), ("swing_kp", "swing_ki", "swing_kd_motor"))]
        c = _core.JointTorqueController()
        c.set_gains(*g)
        ctls.append(c)
    j = w.index(joint)
    w.d.qvel[w.dadr[j]] = speed
    w.seas[j].set_state(w.d.qpos[w.qadr[j]], speed)
    taus, asked = [], 0.0
    for _ in range(int(duration / w.dt)):
        for k, c in enumerate(ctls):
            w.motor[k] = c.update(0.0, w.spring_torque(k), w.seas[k].velocity, True, w.dt, w.d.qvel[w.dadr[k]])
        asked = max(asked, abs(w.motor[j]))
        w.step()
        taus.append(w.spring_torque(j))
    return np.array(taus), w.d.qvel[w.dadr[j]], asked


def test_deflection_damping_leaves_a_moving_link_free():
    """Motor-velocity damping −Kd θ̇_m brakes a link that moves: the loop answers q̇ with a spring
    torque of up to −Kd q̇/(1 + Kp) (3.4 N·m at 3 rad/s on the right knee's swing gains), and the
    light lower leg stops within 0.1 s. Damping the deflection rate θ̇_m − q̇ instead leaves only the
    rotor's own friction and damping: the spring torque stays near the zero asked for and the leg
    coasts. And the motor: at 3 rad/s the damping term alone, Kd q̇ = 177 N·m, asks for more than the
    motor's 150 N·m limit (in a fast swing the loop saturates on it, docs/world.md), while damping
    the deflection rate asks for a small fraction of it."""
    tau_m, v_m, asked_m = free_link_coast(0.0)
    tau_d, v_d, asked_d = free_link_coast(1.0)
    tc = W.default_world_config()["torque_control"]
    bound = tc["swing_kd_motor"][5] * 3.0 / (1 + tc["swing_kp"][5])
    assert 1.0 < np.abs(tau_m).max() < bound
    assert v_m < 0.2 * 3.0
    assert np.abs(tau_d).max() < 0.1 * np.abs(tau_m).max()
    assert v_d > 0.7 * 3.0
    limit = W.default_world_config()["sea"]["motor_torque_limit"][5]
    assert asked_m > limit
    assert asked_d < 0.2 * limit
