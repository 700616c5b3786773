// QpController: a whole-body controller by one weighted quadratic program, beside WboscController
// and behind the same tasks and contacts (whole_body_controller.hpp). docs/equations.md, "The QP
// controller", derives it; docs/experiments.md compares it with WBOSC run for run.
//
// Decision variables x = (q̈, f): the joint-space accelerations (nv) and the ground's force on the
// robot at each point contact (3k, world axes; f = −F_r of the paper's eq. 29). Torques are not
// variables: τ = A_a q̈ + h_a − J_s,aᵀ f, the actuated rows of A q̈ + h = Uᵀτ + Jsᵀ f (h = b + g).
//
//   min  ½ Σ_tasks w_p ‖J q̈ + J̇q̇ − u‖²                      tasks' PID commands u (task.hpp), w_p =
//                                                           level_weight_ratio^priority
//      + ε_q (½ q̈ᵀ A q̈ + hᵀ q̈)                              Gauss's least constraint: among the
//                                                           accelerations the tasks leave free, the
//                                                           one WBOSC's dynamically consistent
//                                                           inverse picks (docs/equations.md)
//      + ½ w_μ Σ_c ‖f_t,c‖² / μ_c²                           friction use (as method 2's QP)
//      + ½ w_int ‖W_int F_r − F_int,target‖²                 internal forces (user reference only)
//      + ½ ε_f ‖f‖²
//   s.t. A_b q̈ + h_b − J_s,bᵀ f = 0                          floating-base dynamics (6 rows)
//        Js q̈ + J̇s q̇ = 0                                    point contacts hold (3k rows)
//        −τ_max ≤ τ(q̈, f) ≤ τ_max                            actuators' torque limits (if given)
//        d_jᵀ f_t,c ≤ μ_c cos(π/m) n_cᵀ f_c, j = 1..m         friction pyramids (inscribed)
//        f_min,c ≤ n_cᵀ f_c ≤ s_c f_max                      unilateral, bounded normal forces
//
// Priorities are weighted, not strict: one QP per tick keeps the work bounded and lets the
// inequalities act on every task (a hierarchy of QPs would solve one QP per level, and a lower
// level could then never trade against a torque limit the level above saturates). Its cost is that
// a lower-priority task's error leaks into a higher one by about w_{p+1}/w_p; Hume's and Bolt's
// task sets have one priority level, where the two are the same.
//
// Contact switching (WBLC's relaxed contact): setNormalForceBound(c, b) bounds contact c's normal
// force by min(b, f_max) (and its lower bound drops to 0 when b < f_max). A behaviour ramps b from
// the foot's load down to 0 over the lift transition and from 0 up to its load over the landing
// transition, in place of WBOSC's transition-force ramp.
//
// Internal forces (k ≥ 2): kUserReference tracks F_int,target = F_int,ref + K_F (F_int,ref −
// F_int,act) (eq. 44's feedback with F_int,act from τ_sensor, eq. 6) with weight w_int; kStatics
// and kQp leave them to the friction-use cost inside the cones (method 2 within the whole-body
// problem) and write the result into internal_force_reference.
//
// Real-time contract: sizes fixed at construction; compute() allocates nothing and throws nothing.
// When the QP fails (infeasible, iteration limit, non-finite) the tick solves the same problem
// without its inequalities (the equalities alone are always solvable for a non-singular contact
// Jacobian) and clamps the torques to their limits: qpStatus() says why, fallback() is true, and
// the Status is kOk. When that fails too, or on bad input: the error Status and the safe command
// (the last good torque for hold_ticks ticks, zero after). Error statuses as WboscController's.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "wbosc/control/contact_set.hpp"
#include "wbosc/control/dense_qp.hpp"
#include "wbosc/control/task.hpp"
#include "wbosc/control/whole_body_controller.hpp"
#include "wbosc/model/robot_model.hpp"
#include "wbosc/status.hpp"

namespace wbosc {

struct QpControllerOptions {
  double dt = 1.0 / 1500.0;              // servo period, for the integral terms (s)
  Eigen::VectorXd torque_limit;          // per actuated joint (N m); empty = none
  int hold_ticks = 3;                    // safe command: hold the last good torque this many ticks
  std::string solver = "eiquadprog";     // dense_qp.hpp: "eiquadprog" or "proxsuite"
  int max_iterations = 200;              // solver iterations per tick
  double solver_tolerance = 1e-6;        // proxsuite's eps_abs (eiquadprog is exact to rounding)
  int friction_facets = 4;               // m ≥ 3: facets of each friction pyramid
  double min_normal_force = 1.0;         // f_min (N) of a contact not bounded below f_max
  double max_normal_force = 1000.0;      // f_max (N)
  double level_weight_ratio = 1e-3;      // w_p = ratio^p for priority p (0 is the highest, w_0 = 1)
  // The cost's weights, relative to the tasks' (m/s²)² at w_0 = 1. The regularizations bias a task
  // the QP can meet exactly by O(ε) (docs/equations.md).
  double acceleration_regularization = 1e-6;  // ε_q (per kg m²/s⁴ of ½q̈ᵀAq̈ + hᵀq̈)
  double friction_weight = 1e-9;         // w_μ (per N² of tangential force, divided by μ²)
  double internal_force_weight = 1e-3;   // w_int (per N² of internal-force error)
  double force_regularization = 1e-12;   // ε_f (per N² of contact force)
};

class QpController : public WholeBodyController {
 public:
  // Throws std::invalid_argument on bad options (named) or specifications.
  QpController(const RobotModel& model, std::vector<ContactSpec> contacts, std::vector<TaskSpec> tasks,
               QpControllerOptions options = {});
  ~QpController() override;

  int numTasks() const override { return static_cast<int>(tasks_.size()); }
  Task& task(int i) override { return tasks_[static_cast<std::size_t>(i)]; }
  const Task& task(int i) const override { return tasks_[static_cast<std::size_t>(i)]; }
  int numActuated() const override { return na_; }
  int numContacts() const override { return k_; }
  int numInternalForces() const override { return n_int_; }
  ControllerKind kind() const override { return ControllerKind::kQp; }
  ContactSet& contacts() { return contacts_; }
  const ContactSet& contacts() const { return contacts_; }
  const QpControllerOptions& options() const { return opt_; }

  Status compute(const RobotModel& model) noexcept override;
  void resetIntegrals() noexcept override;
  bool switchesByForceBounds() const noexcept override { return true; }
  void setNormalForceBound(int contact, double newtons) noexcept override;
  double normalForceBound(int contact) const { return bound_[static_cast<std::size_t>(contact)]; }  // N

  const Eigen::VectorXd& torque() const override { return tau_; }
  const Eigen::VectorXd& predictedReactionForces() const override { return reaction_; }
  const Eigen::VectorXd& predictedInternalForces() const override { return f_int_predicted_; }
  const Eigen::VectorXd& measuredInternalForces() const override { return f_int_measured_; }
  const Eigen::VectorXd& frictionMargin() const override { return margin_; }
  unsigned contactViolations() const override { return violations_; }
  unsigned saturatedJoints() const override { return saturated_; }
  int rankDeficit() const override { return 0; }
  Status lastStatus() const override { return last_status_; }

  const Eigen::VectorXd& accelerations() const { return qdd_; }  // q̈ of the solution (nv)
  QpStatus qpStatus() const { return qp_status_; }                // the full QP's, this tick
  bool fallback() const { return fallback_; }                     // the tick used the equality-only QP
  int iterations() const;                                          // of the last solve
  const char* solverName() const;
  int numVariables() const { return static_cast<int>(x_.size()); }
  int numEqualities() const { return static_cast<int>(ce0_.size()); }
  int numInequalities() const { return static_cast<int>(ci0_.size()); }
  // The last tick's QP (½xᵀHx + gᵀx, E x + e = 0, C x + c ≥ 0), for inspection and the benchmark.
  const Eigen::MatrixXd& hessian() const { return H_; }
  const Eigen::VectorXd& gradient() const { return g_; }
  const Eigen::MatrixXd& equalityMatrix() const { return CE_; }
  const Eigen::VectorXd& equalityVector() const { return ce0_; }
  const Eigen::MatrixXd& inequalityMatrix() const { return CI_; }
  const Eigen::VectorXd& inequalityVector() const { return ci0_; }

 private:
  Status fail(Status s) noexcept;

  QpControllerOptions opt_;
  ContactSet contacts_;
  std::vector<Task> tasks_;
  std::vector<double> weights_;  // per task
  std::vector<double> bound_;    // per contact: the normal force's upper bound (N)
  int na_ = 0, nv_ = 0, k_ = 0, n_int_ = 0, n_ = 0;
  std::unique_ptr<DenseQp> qp_, qp_eq_;  // the full problem; the equality-only fallback
  Eigen::MatrixXd H_, CE_, CI_, CI_empty_, T_;
  Eigen::VectorXd target_;  // the tasks' J̇q̇ − u, then the internal forces' target (the larger size)
  Eigen::VectorXd g_, ce0_, ci0_, ci0_empty_, x_, qdd_, f_, h_, tau_, reaction_, f_int_predicted_,
      f_int_measured_, margin_, vtmp_rows_, internal_force_reference_saved_;
  QpStatus qp_status_ = QpStatus::kNotRun;
  bool fallback_ = false, used_eq_ = false;
  unsigned violations_ = 0, saturated_ = 0;
  SafeTorque safe_;  // the last good torque, held on failed ticks
  Status last_status_ = Status::kNotUpdated;
};

}  // namespace wbosc
