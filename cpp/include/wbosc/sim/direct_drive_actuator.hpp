// The electrical side of one direct-drive (or quasi-direct-drive) actuator (world side), for a
// robot without series springs (e.g. ODRI's Bolt): the motor's current loop, seen as the joint
// torque it produces, follows the torque reference with a first-order lag and saturates at the
// motor's torque limit:
//
//   T τ̇ = sat(τ_ref) − τ,     |τ| ≤ torque_limit       (τ: the joint torque applied to the link)
//
// advanced exactly over each physics step (τ⁺ = τ + (1 − e^(−dt/T)) (sat(τ_ref) − τ), then
// clamped again to the limit in force at that step: a torque_limit fault lowers it at once). With
// T = 0 the applied torque is the saturated reference itself. The reference is clamped before
// the lag, so the lag never winds up beyond the limit.
//
// The mechanics of the drive are not modelled here: the rotor's reflected inertia (N² J_rotor)
// and the joint's viscous and Coulomb friction belong to the MuJoCo model (its joints'
// armature, damping and frictionloss, written into the MJCF by the Python side), where they act
// on the link directly, as they do on a rigid transmission.
#pragma once

#include <algorithm>
#include <cmath>

namespace wbosc::sim {

struct DirectDriveParameters {
  double torque_limit = 0.0;   // N·m at the joint (the motor's current limit times its torque constant and gear ratio)
  double time_constant = 0.0;  // s: first-order lag of the current loop; 0: none (the reference at once)
};

class DirectDriveActuator {
 public:
  DirectDriveActuator() = default;
  explicit DirectDriveActuator(const DirectDriveParameters& p) : p_(p) {}

  const DirectDriveParameters& parameters() const { return p_; }
  double torque() const noexcept { return tau_; }  // N·m, applied to the link
  void setTorque(double tau) noexcept { tau_ = tau; }

  // The lag's weight of the new target over one step of dt (exact for a held target).
  double lagWeight(double dt) const noexcept {
    return p_.time_constant > 0.0 ? -std::expm1(-dt / p_.time_constant) : 1.0;
  }

  // Advances the current loop over one step of dt towards `tau_ref`, with `limit` (N·m, at most
  // the parameters' torque_limit) the limit in force; returns the torque applied over the step.
  double step(double tau_ref, double limit, double weight) noexcept {
    const double target = std::clamp(tau_ref, -limit, limit);
    tau_ = weight >= 1.0 ? target : std::clamp(tau_ + weight * (target - tau_), -limit, limit);
    return tau_;
  }

 private:
  DirectDriveParameters p_;
  double tau_ = 0.0;
};

}  // namespace wbosc::sim
