// The mechanics of one series elastic actuator (world side): the motor's rotor, seen at the joint
// (reflected inertia J, viscous damping b, Coulomb friction/stiction F, torque limit), coupled to
// the link through the spring (stiffness k, damping b_s):
//
//   J θ̈ = τ_m − τ_s − b θ̇ − F sign(θ̇),     τ_s = k (θ − q) + b_s (θ̇ − q̇)   (torque on the link)
//
// Why not a MuJoCo body: a rotor DOF behind a tendon spring made MuJoCo's step 45 % more
// expensive (12.5 against 8.6 µs for Hume) for no physics. MuJoCo's armature adds J to the mass
// matrix's diagonal only, so a rotor body there was coupled to the robot solely through the spring
// (its placeholder body had 1e-6 kg); MuJoCo evaluates the tendon spring explicitly at the start
// of the step; its `frictionloss` is a soft constraint. Here the world evaluates τ_s at the start
// of the step, applies +τ_s to the link (MuJoCo's qfrc_applied) and −τ_s to the rotor, and both
// sides advance by semi-implicit Euler: the same scheme as before, with the viscous damping
// implicit and the Coulomb friction solved exactly (stuck when the friction can hold the rotor).
// docs/world.md has the derivation and the measurements.
#pragma once

#include <algorithm>
#include <cmath>

namespace wbosc::sim {

struct SeaParameters {
  double stiffness = 0.0;       // N·m/rad
  double rotor_inertia = 0.0;   // kg·m², reflected to the joint
  double rotor_damping = 0.0;   // N·m·s/rad, motor side
  double rotor_friction = 0.0;  // N·m, Coulomb friction and stiction, motor side
  double spring_damping = 0.0;  // N·m·s/rad, across the spring
  double torque_limit = 0.0;    // N·m, the motor's (at the joint)
};

class SeriesElasticActuator {
 public:
  SeriesElasticActuator() = default;
  explicit SeriesElasticActuator(const SeaParameters& p) : p_(p) {}

  const SeaParameters& parameters() const { return p_; }
  void setState(double angle, double velocity) {
    theta_ = angle;
    omega_ = velocity;
  }
  double angle() const { return theta_; }      // rotor angle at the joint (rad)
  double velocity() const { return omega_; }   // rad/s
  double deflection(double q_link) const { return theta_ - q_link; }

  // The spring's torque on the link (and, negated, on the rotor).
  double springTorque(double q_link, double dq_link) const noexcept {
    return p_.stiffness * (theta_ - q_link) + p_.spring_damping * (omega_ - dq_link);
  }

  double clampTorque(double tau_m) const noexcept {
    return std::clamp(tau_m, -p_.torque_limit, p_.torque_limit);
  }

  // Advances the rotor over dt under the motor torque (clamped to the limit) against the spring
  // torque τ_s the link receives over the same step. Implicit in the viscous damping and the
  // friction: (J + dt b) θ̇⁺ = p − dt f with p = J θ̇ + dt (τ_m − τ_s) and |f| ≤ F; the rotor
  // sticks (θ̇⁺ = 0) when |p| ≤ dt F, else f = F sign(p). Then θ⁺ = θ + dt θ̇⁺.
  void step(double tau_m, double tau_spring, double dt) noexcept {
    const double p = p_.rotor_inertia * omega_ + dt * (clampTorque(tau_m) - tau_spring);
    const double hold = dt * p_.rotor_friction;
    if (std::abs(p) <= hold) {
      omega_ = 0.0;
    } else {
      omega_ = (p - std::copysign(hold, p)) / (p_.rotor_inertia + dt * p_.rotor_damping);
    }
    theta_ += dt * omega_;
  }

  // Rotor kinetic energy and spring potential energy (for energy checks).
  double energy(double q_link) const {
    const double e = theta_ - q_link;
    return 0.5 * p_.rotor_inertia * omega_ * omega_ + 0.5 * p_.stiffness * e * e;
  }

 private:
  SeaParameters p_;
  double theta_ = 0.0, omega_ = 0.0;
};

}  // namespace wbosc::sim
