// WholeBodyController: what a behaviour needs of a whole-body controller, whichever family it is.
//
// Two implementations share it, behind the same task and contact specifications (TaskSpec,
// ContactSpec) and the same per-tick contract (compute() on an updated RobotModel, no allocation,
// no exception, a Status and a safe command on failure, never a non-finite torque):
//   WboscController (wbosc_controller.hpp)  the paper's strictly prioritized projections, with
//                                           internal forces by eq. 41 and contact switching by the
//                                           transition-force ramp (eq. 1-2)
//   QpController (qp_controller.hpp)        one weighted QP over accelerations and contact forces
//                                           with friction cones, torque limits and contact
//                                           switching by bounding a contact's normal force
// A behaviour selects one by name (controllerNamed: "wbosc" or "qp") and talks to it only here.
//
// Internal forces (k ≥ 2 contacts), the same members for both families: F_int,ref is the user's
// (kUserReference), or written by the controller (kStatics, kQp; see each controller for how).
#pragma once

#include <Eigen/Core>

#include <string>

#include "wbosc/control/task.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/status.hpp"

namespace wbosc {

// kStatics: method 1 (Sec. IV-B); kQp: method 2 (the contact-force QP, eq. 11), method 1 as fallback
enum class InternalForceMode { kOff, kUserReference, kStatics, kQp };

// The behaviours' option names of the dual support's internal-force reference: "reference" (the
// user's F_int,ref), "statics" (method 1), "qp" (method 2). Another name: std::invalid_argument
// "<who>: unknown internal_force_method '<name>' (known: reference, statics, qp)".
InternalForceMode internalForceModeNamed(const std::string& name, const char* who);

enum class ControllerKind { kWbosc, kQp };
// "wbosc" or "qp"; another name: std::invalid_argument "<who>: unknown controller '<name>' (known: wbosc, qp)"
ControllerKind controllerNamed(const std::string& name, const char* who);

// The safe command of a controller whose tick failed: the last good torque for up to hold_ticks
// consecutive failed ticks, zero after. Sized at construction; real-time safe.
class SafeTorque {
 public:
  explicit SafeTorque(int n = 0) : good_(Eigen::VectorXd::Zero(n)) {}
  void good(const Eigen::VectorXd& tau) noexcept {
    good_ = tau;
    have_good_ = true;
    bad_ticks_ = 0;
  }
  void failed(Eigen::VectorXd& tau, int hold_ticks) noexcept {
    ++bad_ticks_;
    if (have_good_ && bad_ticks_ <= hold_ticks) tau = good_;
    else tau.setZero();
  }

 private:
  Eigen::VectorXd good_;
  bool have_good_ = false;
  int bad_ticks_ = 0;
};

class WholeBodyController {
 public:
  virtual ~WholeBodyController() = default;

  // ---- configuration
  virtual int numTasks() const = 0;
  virtual Task& task(int i) = 0;
  virtual const Task& task(int i) const = 0;
  int taskIndex(const std::string& name) const;  // throws std::invalid_argument if unknown
  virtual int numActuated() const = 0;
  virtual int numContacts() const = 0;
  virtual int numInternalForces() const = 0;
  virtual ControllerKind kind() const = 0;

  // ---- internal forces (size numInternalForces())
  InternalForceMode internal_force_mode = InternalForceMode::kUserReference;
  Eigen::VectorXd internal_force_reference;  // F_int,ref (N; user mode; statics and QP modes write it)
  double internal_force_gain = 0.0;          // K_F (dimensionless); 0 = feedforward only
  bool internal_force_feedback = false;
  Eigen::VectorXd measured_joint_torque;     // τ_sensor (spring torques, N m), for the feedback

  // ---- per tick
  virtual Status compute(const RobotModel& model) noexcept = 0;
  virtual void resetIntegrals() noexcept = 0;

  // Contact switching by force bounds (QpController): the normal force of contact `contact` is at
  // most `newtons` (N; 0: the foot carries no load; +infinity: the controller's own maximum, an
  // ordinary contact), until changed. A controller that switches contacts by a transition-force
  // ramp instead (WboscController) says false and ignores the call.
  virtual bool switchesByForceBounds() const noexcept { return false; }
  virtual void setNormalForceBound(int contact, double newtons) noexcept { (void)contact; (void)newtons; }

  // ---- results of the last compute()
  virtual const Eigen::VectorXd& torque() const = 0;                   // N m, per actuated joint
  virtual const Eigen::VectorXd& predictedReactionForces() const = 0;  // F_r (3k, N; robot on environment)
  virtual const Eigen::VectorXd& predictedInternalForces() const = 0;  // W_int F_r (N)
  virtual const Eigen::VectorXd& measuredInternalForces() const = 0;   // from τ_sensor (eq. 6, N)
  virtual const Eigen::VectorXd& frictionMargin() const = 0;           // μ f_n − |f_t| per contact (N)
  virtual unsigned contactViolations() const = 0;                      // bit i: contact i outside its cone
  virtual unsigned saturatedJoints() const = 0;                        // bit j: joint j at its limit
  virtual int rankDeficit() const = 0;  // task rows the controller could not control (sum over levels)
  virtual Status lastStatus() const = 0;
  // Reaction force of contact `contact` (3 rows of F_r: force on the environment): what a
  // single-contact controller applies at that foot while it is released (eq. 2).
  Eigen::Vector3d transitionForce(int contact) const { return predictedReactionForces().segment<3>(3 * contact); }
};

}  // namespace wbosc
