// The joint-level SEA torque controller that runs on each joint's DSP (paper Sec. III-B, IV-A):
// PI on the spring torque with motor-velocity feedback (passivity-based, Vallery et al.),
//   τ_motor = f τ_ref + Kp (τ_ref − τ_s) + Ki ∫(τ_ref − τ_s) dt − Kd θ̇_motor,
// or, with `deflection_damping` = w, −Kd (θ̇_motor − w q̇): w = 1 damps the spring's deflection
// rate instead of the motor's velocity (the DSP differentiates both encoders): the same loop with
// the link held, but the damping no longer resists the link's own motion. With motor-velocity damping a link moving at
// q̇ adds −Kd q̇ to the motor torque (Kd ≈ 60 N·m·s/rad: the 150 N·m limit at 2.5 rad/s, speeds a
// swinging leg reaches), which the loop must cancel through a torque error (docs/world.md).
// with a feedforward weight f (1 in Vallery's form; the world's default is set in config/world.toml).
// Static accuracy without friction: τ_s = (f + Kp)/(1 + Kp) τ_ref.
// with the gain schedule of Sec. IV-A: the integral gain is on for swing-leg joints and off for
// stance-leg joints. It sees only its own joint.
//
// Locked output, rotor inertia J, spring k, rotor damping b: the torque loop is the second-order
//   τ̈_s + ((b + Kd)/J) τ̇_s + (k (1 + Kp)/J) τ_s = (k (1 + Kp)/J) τ_ref   (Ki = 0),
// (right-hand side ((f + Kp)/(1 + Kp)) of that for f ≠ 1), so ω_n = √(k(1+Kp)/J) and
// ζ = (b + Kd) / (2 J ω_n).
#pragma once

#include <algorithm>
#include <cmath>

namespace wbosc {

struct JointTorqueGains {
  double kp = 0.0;             // dimensionless
  double feedforward = 1.0;    // weight of τ_ref passed straight to the motor (1: passivity form)
  double ki = 0.0;             // 1/s
  double kd_motor = 0.0;       // N·m·s/rad
  double integral_limit = 20;  // N·m·s
  double deflection_damping = 0.0;  // w in [0, 1]: damp θ̇_motor − w q̇ (1: the deflection rate)
};

class JointTorqueController {
 public:
  void setGains(const JointTorqueGains& stance, const JointTorqueGains& swing) {
    stance_ = stance;
    swing_ = swing;
  }
  void reset() { integral_ = 0.0; }

  // One DSP period. `swing` selects the swing-leg gains; with a zero integral gain (the stance
  // hip and knee of Table I) the integral is cleared, so a swing-phase integral never carries
  // over into stance.
  // `link_velocity`: the joint's velocity from its link encoder (weighted by deflection_damping).
  double update(double tau_ref, double tau_sensor, double motor_velocity, bool swing, double dt,
                double link_velocity = 0.0) noexcept {
    const JointTorqueGains& g = swing ? swing_ : stance_;
    const double damped = motor_velocity - g.deflection_damping * link_velocity;
    const double e = tau_ref - tau_sensor;
    if (g.ki != 0.0) {
      integral_ = std::clamp(integral_ + e * dt, -g.integral_limit, g.integral_limit);
    } else {
      integral_ = 0.0;
    }
    return g.feedforward * tau_ref + g.kp * e + g.ki * integral_ - g.kd_motor * damped;
  }

  static double naturalFrequency(double stiffness, double rotor_inertia, double kp) {
    return std::sqrt(stiffness * (1.0 + kp) / rotor_inertia);
  }
  static double dampingRatio(double stiffness, double rotor_inertia, double kp, double kd, double rotor_damping) {
    return (rotor_damping + kd) / (2.0 * rotor_inertia * naturalFrequency(stiffness, rotor_inertia, kp));
  }

 private:
  JointTorqueGains stance_, swing_;
  double integral_ = 0.0;
};

}  // namespace wbosc
