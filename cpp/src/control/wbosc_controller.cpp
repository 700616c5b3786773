#include "wbosc/control/wbosc_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "small_product.hpp"

namespace wbosc {

WboscController::WboscController(const RobotModel& model, std::vector<ContactSpec> contacts,
                                 std::vector<TaskSpec> tasks, WboscOptions options)
    : contacts_(model, std::move(contacts)), options_(std::move(options)) {
  na_ = model.numActuated();
  nv_ = model.nv();
  if (tasks.empty()) throw std::invalid_argument("WboscController: no tasks");
  if (!(options_.dt > 0.0) || !std::isfinite(options_.dt))
    throw std::invalid_argument("WboscController: dt must be a positive number of seconds");
  if (options_.torque_limit.size() != 0 && options_.torque_limit.size() != na_)
    throw std::invalid_argument("WboscController: torque_limit has " + std::to_string(options_.torque_limit.size()) +
                                " entries but the model has " + std::to_string(na_) + " actuated joints");
  if (options_.torque_limit.size() != 0 && (options_.torque_limit.array() <= 0.0).any())
    throw std::invalid_argument("WboscController: torque limits must be positive");
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j)
      if (tasks[i].name == tasks[j].name) throw std::invalid_argument("task name '" + tasks[i].name + "' repeated");
    if (tasks[i].priority < 0) throw std::invalid_argument("task '" + tasks[i].name + "': negative priority");
    tasks_.emplace_back(model, tasks[i]);
  }
  std::map<int, std::vector<int>> by_priority;
  for (int i = 0; i < numTasks(); ++i) by_priority[tasks_[static_cast<std::size_t>(i)].spec().priority].push_back(i);
  for (const auto& [prio, ids] : by_priority) {
    Level L;
    L.tasks = ids;
    for (int i : ids) L.dim += tasks_[static_cast<std::size_t>(i)].dim();
    L.G = Eigen::MatrixXd::Zero(L.dim, na_);
    L.Gp = L.G;
    L.GpPhi = L.G;
    L.lambda_Gp = L.G;
    L.r = Eigen::VectorXd::Zero(L.dim);
    L.F = L.r;
    L.M = Eigen::MatrixXd::Zero(L.dim, L.dim);
    L.lambda.resize(L.dim);
    levels_.push_back(std::move(L));
    level_reports_.push_back({levels_.back().dim, 0});
  }
  const int k = contacts_.numContacts();
  n_int_ = k >= 2 ? wbosc::numInternalForces(k) : 0;
  P_ = Eigen::MatrixXd::Identity(na_, na_);
  X_ = Eigen::MatrixXd::Zero(na_, n_int_);
  XtX_ = Eigen::MatrixXd::Zero(n_int_, n_int_);
  JintT_ = Eigen::MatrixXd::Zero(na_, n_int_);
  W_pinvT_ = Eigen::MatrixXd::Zero(3 * k, n_int_);
  Mtmp_ = Eigen::MatrixXd::Zero(n_int_, n_int_);
  xtx_pinv_.resize(n_int_);
  wwt_pinv_.resize(n_int_);
  for (Eigen::VectorXd* v : {&tau_, &tau_task_, &tau_int_, &vtmp_na_}) *v = Eigen::VectorXd::Zero(na_);
  safe_ = SafeTorque(na_);
  for (Eigen::VectorXd* v : {&reaction_, &vtmp_rows_, &f_perp_, &f_candidate_}) *v = Eigen::VectorXd::Zero(3 * k);
  for (Eigen::VectorXd* v : {&f_int_predicted_, &f_int_measured_, &vtmp_int_, &vtmp_int2_, &internal_bias_, &internal_force_reference,
                             &internal_force_reference_saved_})
    *v = Eigen::VectorXd::Zero(n_int_);
  margin_ = Eigen::VectorXd::Zero(k);
  measured_joint_torque = Eigen::VectorXd::Zero(na_);
  if (n_int_ == 0) internal_force_mode = InternalForceMode::kOff;
  else qp_ = std::make_unique<ContactForceQp>(k, options_.contact_qp);
}

void WboscController::resetIntegrals() noexcept {
  for (auto& t : tasks_) t.resetIntegral();
}

Status WboscController::fail(Status s) noexcept {
  // undo what the failed tick changed: the integrals (advanced by Task::computeCommand) and the
  // internal force reference (written by the statics search)
  for (auto& t : tasks_) t.restoreIntegral();
  internal_force_reference = internal_force_reference_saved_;
  last_status_ = s;
  safe_.failed(tau_, options_.hold_ticks);
  return s;
}

Status WboscController::compute(const RobotModel& model) noexcept {
  for (auto& t : tasks_) t.saveIntegral();
  // statics and QP modes write the reference (an output there): a non-finite one is not the user's input
  if ((internal_force_mode == InternalForceMode::kStatics || internal_force_mode == InternalForceMode::kQp) &&
      !internal_force_reference.allFinite())
    internal_force_reference.setZero();
  internal_force_reference_saved_ = internal_force_reference;
  if (!model.updated()) return fail(Status::kNotUpdated);
  for (const auto& t : tasks_) {
    const Status s = t.checkReferences();
    if (s != Status::kOk) return fail(s);
  }
  if (!internal_force_reference.allFinite() || !std::isfinite(internal_force_gain) ||
      (internal_force_feedback && !measured_joint_torque.allFinite()))
    return fail(Status::kNonFiniteInput);
  const Status cs = contacts_.update(model);
  if (cs != Status::kOk) return fail(cs);

  const Eigen::MatrixXd& psi_ut = contacts_.constrainedInverseInertiaActuated();  // Ψ Uᵀ
  const Eigen::MatrixXd& phi_pinv = contacts_.actuatedInverseInertiaPinv();
  const Eigen::VectorXd& drift = contacts_.driftAcceleration();

  // ---- prioritized tasks (the matrix products coefficient-wise or blocked by size: small_product.hpp)
  tau_task_.setZero();
  P_.setIdentity();
  for (std::size_t l = 0; l < levels_.size(); ++l) {
    Level& L = levels_[l];
    int row = 0;
    for (int i : L.tasks) {
      Task& t = tasks_[static_cast<std::size_t>(i)];
      t.update(model);
      t.computeCommand(options_.dt);
      const int m = t.dim();
      detail::setProduct(L.G.middleRows(row, m), t.jacobian, psi_ut);  // G = J Ψ Uᵀ
      // r = u − a, a = J̇q̇ − J c
      L.r.segment(row, m) = t.command - t.jdot_qdot;
      detail::addProduct(L.r.segment(row, m), t.jacobian, drift);
      L.F.segment(row, m) = t.feedforward_force;  // f, added after Λ* r below
      row += m;
    }
    detail::subtractProduct(L.r, L.G, tau_task_);  // coupling with the levels above
    // Scale of the level before projection, trace(G Φ⁺ Gᵀ): the pseudo-inverse threshold is
    // relative to it, so that what the levels above consumed counts as zero (not rescaled).
    detail::setProduct(L.GpPhi, L.G, phi_pinv);
    const double scale = L.GpPhi.cwiseProduct(L.G).sum();
    if (l == 0) {
      L.Gp = L.G;                       // the first level: P = I, and G Φ⁺ is already there
    } else {
      detail::setProduct(L.Gp, L.G, P_);        // G_{l|p}
      detail::setProduct(L.GpPhi, L.Gp, phi_pinv);
    }
    detail::setProduct(L.M, L.GpPhi, L.Gp.transpose());
    const int rank = L.lambda.compute(L.M, options_.task_tolerance, scale);
    if (rank < 0) return fail(Status::kFactorizationFailed);
    level_reports_[l].rank = rank;
    detail::addProduct(L.F, L.lambda.pinv(), L.r);             // F = Λ*(u − a − G τ_prev) + f
    tau_task_.noalias() += L.GpPhi.transpose() * L.F;     // τ_l = J*_{l|p}ᵀ F, J*_{l|p} = G_{l|p} Φ⁺
    if (l + 1 == levels_.size()) break;                     // no level below needs P_l
    detail::setProduct(L.lambda_Gp, L.lambda.pinv(), L.Gp);
    detail::subtractProduct(P_, L.GpPhi.transpose(), L.lambda_Gp);    // P_l = P_{l−1} − Φ⁺ G_{l|p}ᵀ Λ* G_{l|p}
  }

  // ---- internal forces
  tau_int_.setZero();
  if (n_int_ > 0) computeInternalForces(model);
  tau_ = tau_task_;
  if (internal_force_mode != InternalForceMode::kOff) tau_.noalias() += contacts_.actuationNullProjector().transpose() * tau_int_;

  // ---- torque limits (an overflowed torque is an error, not a saturation)
  if (!tau_.allFinite()) return fail(Status::kInfeasible);
  saturated_ = 0;
  if (options_.torque_limit.size() == na_) {
    for (int j = 0; j < na_; ++j) {
      const double lim = options_.torque_limit[j];
      if (std::abs(tau_[j]) > lim) { tau_[j] = std::copysign(lim, tau_[j]); saturated_ |= 1u << j; }
    }
  }

  // ---- predicted reaction forces (eq. 30/31) and contact feasibility
  contacts_.reactionForces(model, tau_, reaction_);
  if (n_int_ > 0) detail::setProduct(f_int_predicted_, contacts_.internalForces(), reaction_);
  violations_ = 0;
  for (int c = 0; c < contacts_.numContacts(); ++c) {
    const ContactSpec& spec = contacts_.specs()[static_cast<std::size_t>(c)];
    const Eigen::Vector3d f = -reaction_.segment<3>(3 * c);  // ground on robot
    const double fn = spec.normal.dot(f);
    const double ft = (f - fn * spec.normal).norm();
    margin_[c] = spec.friction * fn - ft;
    if (fn < 0.0 || margin_[c] < 0.0) violations_ |= 1u << c;
  }

  safe_.good(tau_);
  last_status_ = Status::kOk;
  return Status::kOk;
}

void WboscController::computeInternalForces(const RobotModel& model) noexcept {
  const Eigen::MatrixXd& W = contacts_.internalForces();  // W_int of this tick's contact update
  const Eigen::MatrixXd& Jbar = contacts_.supportJacobianBar();
  const Eigen::MatrixXd& Lstar = contacts_.actuationNullProjector();
  // X = J̄*_{i|l} = L* U J̄s Wᵀ  (na x n_int)
  f_candidate_.setZero();
  detail::setProduct(JintT_, Jbar.bottomRows(na_), W.transpose());
  detail::setProduct(X_, Lstar, JintT_);
  XtX_.noalias() = X_.transpose() * X_;
  xtx_pinv_.compute(XtX_, 1e-9);
  detail::setProduct(JintT_, X_, xtx_pinv_.pinv());  // J*_{i|l}ᵀ = X (XᵀX)⁺
  // μ_i* + p_i* = W (J̄sᵀ (b + g) − Λs J̇s q̇) = −W F_r(0)
  detail::setProduct(internal_bias_, W, contacts_.reactionForceBias());
  internal_bias_ = -internal_bias_;
  // F_int,{t} = W J̄sᵀ Uᵀ τ_task
  detail::setProduct(vtmp_rows_, contacts_.actuatedJacobianBarT(), tau_task_);
  detail::setProduct(vtmp_int_, W, vtmp_rows_);
  // measured internal forces from the spring torques (eq. 6, with the J̇s the print drops)
  contacts_.reactionForces(model, measured_joint_torque, f_candidate_);
  detail::setProduct(f_int_measured_, W, f_candidate_);
  if (internal_force_mode == InternalForceMode::kOff) return;
  fallback_ = false;
  if (internal_force_mode == InternalForceMode::kStatics || internal_force_mode == InternalForceMode::kQp) {
    // reaction forces of the task torques alone, without their internal component
    contacts_.reactionForces(model, tau_task_, f_candidate_);
    Mtmp_.noalias() = W * W.transpose();
    wwt_pinv_.compute(Mtmp_, 1e-9);
    W_pinvT_.noalias() = W.transpose() * wwt_pinv_.pinv();
    f_perp_ = f_candidate_;
    detail::setProduct(vtmp_int2_, W, f_candidate_);
    detail::subtractProduct(f_perp_, W_pinvT_, vtmp_int2_);
    if (internal_force_mode == InternalForceMode::kQp &&
        qp_->solve(contacts_.specs(), f_perp_, W_pinvT_) == ContactForceQp::Status::kOptimal) {
      internal_force_reference.noalias() = W * qp_->reactionForces();  // eq. 11: F_int,ref = W_int F_r,ref
    } else {
      fallback_ = internal_force_mode == InternalForceMode::kQp;  // method 1 at this state
      staticsInternalForces(contacts_.specs(), f_perp_, W_pinvT_, internal_force_reference);
    }
  }
  // τ_int = J*_{i|l}ᵀ (F_ref − F_int,{t} + μ* + p* + K_F (F_ref − F_act))
  Eigen::VectorXd& rhs = vtmp_int_;  // holds F_int,{t}
  rhs = internal_force_reference - rhs + internal_bias_;
  if (internal_force_feedback) rhs.noalias() += internal_force_gain * (internal_force_reference - f_int_measured_);
  detail::setProduct(tau_int_, JintT_, rhs);
}

WboscController::TaskQuantities WboscController::taskQuantities(const RobotModel& model, int i) const {
  const Task& t = tasks_[static_cast<std::size_t>(i)];
  const Eigen::MatrixXd ubar = contacts_.dynamicallyConsistentInverseUNs();
  const Eigen::MatrixXd& psi = contacts_.constrainedInverseInertia();
  TaskQuantities out;
  out.contact_consistent_jacobian = t.jacobian * ubar;  // J* = J ŪNs (eq. 35)
  const Eigen::MatrixXd lambda_inv =
      out.contact_consistent_jacobian * contacts_.actuatedInverseInertia() * out.contact_consistent_jacobian.transpose();
  SymmetricPseudoInverse pinv(lambda_inv.rows());
  pinv.compute(lambda_inv, options_.task_tolerance);
  out.inertia = pinv.pinv();
  // a = a_velocity + a_gravity; μ* = −Λ* a_velocity, p* = −Λ* a_gravity
  const Eigen::VectorXd a_vel = t.jdot_qdot - t.jacobian * (contacts_.supportJacobianBar() * contacts_.supportJdotQdot() +
                                                            psi * model.coriolis());
  const Eigen::VectorXd a_grav = -t.jacobian * (psi * model.gravity());
  out.coriolis_force = -out.inertia * a_vel;
  out.gravity_force = -out.inertia * a_grav;
  return out;
}

InternalForceMode internalForceModeNamed(const std::string& name, const char* who) {
  if (name == "reference") return InternalForceMode::kUserReference;
  if (name == "statics") return InternalForceMode::kStatics;
  if (name == "qp") return InternalForceMode::kQp;
  throw std::invalid_argument(std::string(who) + ": unknown internal_force_method '" + name +
                              "' (known: reference, statics, qp)");
}

}  // namespace wbosc
