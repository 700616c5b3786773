// WboscController: contact-consistent, strictly prioritized whole-body operational space control
// with internal force control (paper Sec. III-C, IV-B, Appendix A).
//
// One controller per contact set (e.g. dual support, left single support, right single
// support); several controllers share one RobotModel updated once per tick.
//
// Per tick (compute()), with the constrained dynamics q̈ = Ψ Uᵀ τ − c (ContactSet):
//   each task i: ẍ_i = G_i τ + a_i,  G_i = J_i Ψ Uᵀ = J*_i Φ,  a_i = J̇_i q̇ − J_i c
//   level l (tasks of equal priority stacked), P_0 = I:
//     G_{l|p} = G_l P_{l−1}                      (J*_{l|p} = G_{l|p} Φ⁺)
//     Λ*_{l|p} = (G_{l|p} Φ⁺ G_{l|p}ᵀ)⁺          (rank reported)
//     F_l = Λ*_{l|p} (u_l − a_l − G_l τ_{<l}) + f_l      (= Λ* u + μ* + p* + f, eqs. 1, 37)
//     τ_l = J*_{l|p}ᵀ F_l ;  P_l = P_{l−1} − Φ⁺ G_{l|p}ᵀ Λ*_{l|p} G_{l|p}
//   internal forces (k ≥ 2 contacts): with W = W_int, X = J̄*_{i|l} = L* U J̄s Wᵀ,
//     J*_{i|l}ᵀ = X (Xᵀ X)⁺            (transpose of the left pseudo-inverse of X)
//     τ_int = J*_{i|l}ᵀ (F_ref − F_int,{t} + μ_i* + p_i* + K_F (F_ref − F_int,act))   (eqs. 3-5, 44)
//     F_int,{t} = W J̄sᵀ Uᵀ τ_task,  μ_i* + p_i* = W (J̄sᵀ (b + g) − Λs J̇s q̇)
//     F_int,act = W [J̄sᵀ (Uᵀ τ_sensor − b − g) + Λs J̇s q̇]                          (eq. 6)
//   τ = τ_task + L*ᵀ τ_int  (eq. 41), then clamped to the torque limits.
// docs/equations.md lists the corrections of printed equations (eqs. 5, 6 and 43).
//
// Real-time contract: sizes fixed at construction; compute() allocates nothing, throws nothing,
// and on bad input or a failed factorisation returns an error status with the safe command: the
// last good command for up to `hold_ticks` ticks, zero torque after that. Error statuses:
//   kNotUpdated          the model has no valid state (never updated, or its last update failed)
//   kNonFiniteInput      NaN/infinity in a reference, gain, integral, internal force reference,
//                        gain K_F or (with feedback) the measured joint torques
//   kInfeasible          a reference that is not one (a desired_rotation that is not a rotation,
//                        a negative integral limit), or references so large that the torque
//                        overflows (not finite before the limits are applied)
//   kFactorizationFailed a pseudo-inverse of the contact or task inertias failed
// A failed tick leaves no trace: the task integrals and (statics and QP modes) the internal force
// reference are restored to their values before it.
//
// Internal-force reference (InternalForceMode): kUserReference takes internal_force_reference as
// given; kStatics writes it by the paper's method 1 (staticsInternalForces, contact_force_qp.hpp);
// kQp by method 2, the contact-force QP (ContactForceQp): F_int,ref = W_int F_r,ref (eq. 11), and
// where the QP fails (infeasible, iteration limit, non-finite) method 1's reference at the same
// state, with internalForceFallback() true and contactForceQpStatus() saying why.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "wbosc/control/contact_force_qp.hpp"
#include "wbosc/control/contact_set.hpp"
#include "wbosc/control/pseudo_inverse.hpp"
#include "wbosc/control/task.hpp"
#include "wbosc/control/whole_body_controller.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/status.hpp"

namespace wbosc {

struct WboscOptions {
  double dt = 1.0 / 1500.0;          // servo period, for the integral terms
  double task_tolerance = 1e-9;      // pseudo-inverse threshold of the level inertias (relative)
  Eigen::VectorXd torque_limit;      // per actuated joint (N·m); empty = none
  int hold_ticks = 3;                // safe command: hold the last good torque this many ticks
  ContactForceQpOptions contact_qp;  // method 2 (InternalForceMode::kQp): pyramids and normal-force bounds
};

struct LevelReport {
  int dim = 0;   // rows in the level
  int rank = 0;  // rank used by its pseudo-inverse
};

class WboscController : public WholeBodyController {
 public:
  WboscController(const RobotModel& model, std::vector<ContactSpec> contacts, std::vector<TaskSpec> tasks,
                  WboscOptions options = {});

  // ---- configuration
  int numTasks() const override { return static_cast<int>(tasks_.size()); }
  int numLevels() const { return static_cast<int>(levels_.size()); }
  int numActuated() const override { return na_; }
  int numContacts() const override { return contacts_.numContacts(); }
  int numInternalForces() const override { return n_int_; }
  ControllerKind kind() const override { return ControllerKind::kWbosc; }
  Task& task(int i) override { return tasks_[static_cast<std::size_t>(i)]; }
  const Task& task(int i) const override { return tasks_[static_cast<std::size_t>(i)]; }
  ContactSet& contacts() { return contacts_; }
  const ContactSet& contacts() const { return contacts_; }
  WboscOptions& options() { return options_; }

  // ---- internal forces: WholeBodyController's members (internal_force_mode, _reference, _gain,
  // _feedback, measured_joint_torque)

  // ---- per tick
  Status compute(const RobotModel& model) noexcept override;
  void resetIntegrals() noexcept override;

  // ---- results of the last compute()
  const Eigen::VectorXd& torque() const override { return tau_; }
  const Eigen::VectorXd& taskTorque() const { return tau_task_; }
  const Eigen::VectorXd& internalTorque() const { return tau_int_; }
  const Eigen::VectorXd& predictedReactionForces() const override { return reaction_; }  // F_r, eq. 30
  const Eigen::VectorXd& predictedInternalForces() const override { return f_int_predicted_; }
  const Eigen::VectorXd& measuredInternalForces() const override { return f_int_measured_; }
  const Eigen::MatrixXd& internalForceMatrix() const { return contacts_.internalForces(); }
  const Eigen::MatrixXd& internalForceJacobianBar() const { return X_; }       // J̄*_{i|l}
  const Eigen::MatrixXd& internalForceJacobianT() const { return JintT_; }     // J*_{i|l}ᵀ
  const Eigen::VectorXd& frictionMargin() const override { return margin_; }   // μ f_n − |f_t| per contact
  unsigned contactViolations() const override { return violations_; }         // bit i: contact i outside its cone
  unsigned saturatedJoints() const override { return saturated_; }            // bit j: joint j at its limit
  const std::vector<LevelReport>& levels() const { return level_reports_; }
  int rankDeficit() const override {
    int d = 0;
    for (const auto& l : level_reports_) d += l.dim - l.rank;
    return d;
  }
  Status lastStatus() const override { return last_status_; }
  // QP mode: the contact-force QP of the last tick (its F_r,ref, iterations, status) and whether
  // the tick fell back to method 1. Needs numInternalForces() > 0.
  const ContactForceQp& contactForceQp() const { return *qp_; }
  ContactForceQp::Status contactForceQpStatus() const { return qp_ ? qp_->status() : ContactForceQp::Status::kNotRun; }
  bool internalForceFallback() const { return fallback_; }

  // transitionForce(contact) (WholeBodyController): f_dual→single = S_dual→single F_r (eq. 2) from
  // this controller's last torque.

  // Inspection (allocates): per task J* = J ŪNs (eq. 35), Λ* = (J* Φ J*ᵀ)⁺, μ*, p* (eq. 37).
  struct TaskQuantities {
    Eigen::MatrixXd contact_consistent_jacobian, inertia;
    Eigen::VectorXd coriolis_force, gravity_force;
  };
  TaskQuantities taskQuantities(const RobotModel& model, int task) const;

 private:
  struct Level {
    std::vector<int> tasks;
    int dim = 0;
    Eigen::MatrixXd G, Gp, GpPhi, lambda_Gp, M;
    Eigen::VectorXd r, F;
    SymmetricPseudoInverse lambda;
  };
  Status fail(Status s) noexcept;
  void computeInternalForces(const RobotModel& model) noexcept;

  ContactSet contacts_;
  std::vector<Task> tasks_;
  std::vector<Level> levels_;
  std::vector<LevelReport> level_reports_;
  WboscOptions options_;
  int na_ = 0, nv_ = 0, n_int_ = 0;
  Eigen::MatrixXd P_, X_, XtX_, JintT_, Mtmp_;
  Eigen::VectorXd tau_, tau_task_, tau_int_, reaction_, f_int_predicted_, f_int_measured_, margin_;
  Eigen::VectorXd vtmp_na_, vtmp_rows_, vtmp_int_, vtmp_int2_, internal_bias_, f_perp_, f_candidate_;
  Eigen::MatrixXd W_pinvT_;  // Wᵀ (W Wᵀ)⁺: internal forces -> reaction forces
  Eigen::VectorXd internal_force_reference_saved_;  // restored by fail()
  SymmetricPseudoInverse xtx_pinv_, wwt_pinv_;
  std::unique_ptr<ContactForceQp> qp_;  // method 2 (k ≥ 2 contacts)
  bool fallback_ = false;
  unsigned violations_ = 0, saturated_ = 0;
  SafeTorque safe_;  // the last good torque, held on failed ticks
  Status last_status_ = Status::kNotUpdated;
};

}  // namespace wbosc
