#include "wbosc/control/qp_controller.hpp"

#include "wbosc/control/contact_force_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace wbosc {

namespace {
void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("QpControllerOptions: " + what);
}
bool finite(double x) { return std::isfinite(x); }
}  // namespace

QpController::QpController(const RobotModel& model, std::vector<ContactSpec> contacts, std::vector<TaskSpec> tasks,
                           QpControllerOptions options)
    : opt_(std::move(options)), contacts_(model, std::move(contacts)) {
  na_ = model.numActuated();
  nv_ = model.nv();
  k_ = contacts_.numContacts();
  if (tasks.empty()) throw std::invalid_argument("QpController: no tasks");
  require(opt_.dt > 0.0 && finite(opt_.dt), "dt must be a positive number of seconds");
  require(opt_.torque_limit.size() == 0 || opt_.torque_limit.size() == na_,
          "torque_limit has " + std::to_string(opt_.torque_limit.size()) + " entries but the model has " +
              std::to_string(na_) + " actuated joints");
  require(opt_.torque_limit.size() == 0 || ((opt_.torque_limit.array() > 0.0).all() && opt_.torque_limit.allFinite()),
          "torque limits must be positive and finite");
  require(opt_.hold_ticks >= 0, "hold_ticks must not be negative");
  require(opt_.max_iterations >= 1, "max_iterations must be at least 1");
  require(opt_.friction_facets >= 3, "friction_facets must be at least 3, got " + std::to_string(opt_.friction_facets));
  require(opt_.min_normal_force >= 0.0 && opt_.max_normal_force > opt_.min_normal_force && finite(opt_.max_normal_force),
          "normal-force bounds need 0 <= min_normal_force < max_normal_force < inf");
  require(opt_.level_weight_ratio > 0.0 && opt_.level_weight_ratio <= 1.0, "level_weight_ratio must be in (0, 1]");
  require(opt_.acceleration_regularization > 0.0 && finite(opt_.acceleration_regularization),
          "acceleration_regularization must be a positive number");
  require(opt_.force_regularization > 0.0 && finite(opt_.force_regularization),
          "force_regularization must be a positive number");
  require(opt_.friction_weight >= 0.0 && finite(opt_.friction_weight), "friction_weight must be a finite number >= 0");
  require(opt_.internal_force_weight >= 0.0 && finite(opt_.internal_force_weight),
          "internal_force_weight must be a finite number >= 0");
  require(opt_.solver_tolerance > 0.0 && finite(opt_.solver_tolerance), "solver_tolerance must be a positive number");
  int max_dim = 0;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j)
      if (tasks[i].name == tasks[j].name) throw std::invalid_argument("task name '" + tasks[i].name + "' repeated");
    if (tasks[i].priority < 0) throw std::invalid_argument("task '" + tasks[i].name + "': negative priority");
    tasks_.emplace_back(model, tasks[i]);
    weights_.push_back(std::pow(opt_.level_weight_ratio, tasks[i].priority));
    max_dim = std::max(max_dim, tasks_.back().dim());
  }
  n_int_ = k_ >= 2 ? wbosc::numInternalForces(k_) : 0;
  n_ = nv_ + 3 * k_;
  const int n_eq = 6 + 3 * k_;
  const int n_in = (opt_.torque_limit.size() ? 2 * na_ : 0) + (opt_.friction_facets + 2) * k_;
  qp_ = makeDenseQp(opt_.solver, n_, n_eq, n_in, opt_.max_iterations, opt_.solver_tolerance);
  qp_eq_ = makeDenseQp("eiquadprog", n_, n_eq, 0, opt_.max_iterations, opt_.solver_tolerance);
  H_ = Eigen::MatrixXd::Zero(n_, n_);
  g_ = Eigen::VectorXd::Zero(n_);
  CE_ = Eigen::MatrixXd::Zero(n_eq, n_);
  ce0_ = Eigen::VectorXd::Zero(n_eq);
  CI_ = Eigen::MatrixXd::Zero(n_in, n_);
  ci0_ = Eigen::VectorXd::Zero(n_in);
  CI_empty_ = Eigen::MatrixXd::Zero(0, n_);
  ci0_empty_ = Eigen::VectorXd::Zero(0);
  T_ = Eigen::MatrixXd::Zero(na_, n_);
  x_ = Eigen::VectorXd::Zero(n_);
  qdd_ = Eigen::VectorXd::Zero(nv_);
  h_ = Eigen::VectorXd::Zero(nv_);
  tau_ = Eigen::VectorXd::Zero(na_);
  safe_ = SafeTorque(na_);
  for (Eigen::VectorXd* v : {&f_, &reaction_, &vtmp_rows_}) *v = Eigen::VectorXd::Zero(3 * k_);
  for (Eigen::VectorXd* v : {&f_int_predicted_, &f_int_measured_, &internal_force_reference,
                             &internal_force_reference_saved_})
    *v = Eigen::VectorXd::Zero(n_int_);
  margin_ = Eigen::VectorXd::Zero(k_);
  bound_.assign(static_cast<std::size_t>(k_), std::numeric_limits<double>::infinity());
  measured_joint_torque = Eigen::VectorXd::Zero(na_);
  target_ = Eigen::VectorXd::Zero(std::max(n_int_, max_dim));
  if (n_int_ == 0) internal_force_mode = InternalForceMode::kOff;
}

QpController::~QpController() = default;

void QpController::resetIntegrals() noexcept {
  for (auto& t : tasks_) t.resetIntegral();
}

void QpController::setNormalForceBound(int contact, double newtons) noexcept {
  if (contact < 0 || contact >= k_) return;
  bound_[static_cast<std::size_t>(contact)] =
      std::isnan(newtons) ? std::numeric_limits<double>::infinity() : std::max(newtons, 0.0);
}

int QpController::iterations() const { return used_eq_ ? qp_eq_->iterations() : qp_->iterations(); }
const char* QpController::solverName() const { return qp_->name(); }

Status QpController::fail(Status s) noexcept {
  for (auto& t : tasks_) t.restoreIntegral();
  internal_force_reference = internal_force_reference_saved_;
  last_status_ = s;
  safe_.failed(tau_, opt_.hold_ticks);
  return s;
}

Status QpController::compute(const RobotModel& model) noexcept {
  for (auto& t : tasks_) t.saveIntegral();
  const bool writes_reference =
      internal_force_mode == InternalForceMode::kStatics || internal_force_mode == InternalForceMode::kQp;
  if (writes_reference && !internal_force_reference.allFinite()) internal_force_reference.setZero();
  internal_force_reference_saved_ = internal_force_reference;
  qp_status_ = QpStatus::kNotRun;
  fallback_ = used_eq_ = false;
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
  const Eigen::MatrixXd& A = model.massMatrix();
  const Eigen::MatrixXd& Js = contacts_.supportJacobian();
  const int r = 3 * k_;
  h_ = contacts_.biasForces();  // b + g

  // ---- cost: ½ xᵀ H x + gᵀ x over x = (q̈, f)
  H_.setZero();
  g_.setZero();
  const double eq = opt_.acceleration_regularization;
  H_.topLeftCorner(nv_, nv_) = eq * A;  // Gauss: ε_q (½ q̈ᵀ A q̈ + hᵀ q̈)
  g_.head(nv_) = eq * h_;
  for (std::size_t i = 0; i < tasks_.size(); ++i) {
    Task& t = tasks_[i];
    t.update(model);
    t.computeCommand(opt_.dt);
    const int m = t.dim();
    const double w = weights_[i];
    target_.head(m) = t.jdot_qdot - t.command;  // J q̈ + J̇q̇ − u = J q̈ + (J̇q̇ − u)
    H_.topLeftCorner(nv_, nv_).noalias() += w * (t.jacobian.transpose() * t.jacobian);
    g_.head(nv_).noalias() += w * (t.jacobian.transpose() * target_.head(m));
  }
  for (int c = 0; c < k_; ++c) {
    const ContactSpec& spec = contacts_.specs()[static_cast<std::size_t>(c)];
    const Eigen::Vector3d& n = spec.normal;  // unit (ContactSet normalises)
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - n * n.transpose();
    H_.block<3, 3>(nv_ + 3 * c, nv_ + 3 * c) = (opt_.friction_weight / (spec.friction * spec.friction)) * P;
    H_.block<3, 3>(nv_ + 3 * c, nv_ + 3 * c).diagonal().array() += opt_.force_regularization;
  }
  const Eigen::MatrixXd& W = contacts_.internalForces();  // W_int of this tick's contact update
  if (n_int_ > 0) {
    // measured internal forces from the spring torques (eq. 6)
    contacts_.reactionForces(model, measured_joint_torque, vtmp_rows_);
    f_int_measured_.noalias() = W * vtmp_rows_;
    if (internal_force_mode == InternalForceMode::kUserReference) {
      // ½ w_int ‖W F_r − F_target‖², F_r = −f
      target_.head(n_int_) = internal_force_reference;
      if (internal_force_feedback)
        target_.head(n_int_) += internal_force_gain * (internal_force_reference - f_int_measured_);
      const double wi = opt_.internal_force_weight;
      H_.bottomRightCorner(r, r).noalias() += wi * (W.transpose() * W);
      g_.tail(r).noalias() += wi * (W.transpose() * target_.head(n_int_));
    }
  }

  // ---- equalities E x + e = 0: floating-base rows of the dynamics, then the contacts
  CE_.setZero();
  CE_.topLeftCorner(6, nv_) = A.topRows(6);
  CE_.topRightCorner(6, r) = -Js.leftCols(6).transpose();
  ce0_.head(6) = h_.head(6);
  CE_.bottomLeftCorner(r, nv_) = Js;
  ce0_.tail(r) = contacts_.supportJdotQdot();

  // ---- τ = T x + h_a, and the inequalities C x + c ≥ 0
  T_.leftCols(nv_) = A.bottomRows(na_);
  T_.rightCols(r) = -Js.rightCols(na_).transpose();
  CI_.setZero();
  int row = 0;
  if (opt_.torque_limit.size()) {
    CI_.topRows(na_) = -T_;  // τ_max − τ ≥ 0
    ci0_.head(na_) = opt_.torque_limit - h_.tail(na_);
    CI_.middleRows(na_, na_) = T_;  // τ + τ_max ≥ 0
    ci0_.segment(na_, na_) = opt_.torque_limit + h_.tail(na_);
    row = 2 * na_;
  }
  const int facets = opt_.friction_facets;
  for (int c = 0; c < k_; ++c) {
    const ContactSpec& spec = contacts_.specs()[static_cast<std::size_t>(c)];
    const Eigen::Vector3d& n = spec.normal;
    const int col = nv_ + 3 * c;
    for (int j = 0; j < facets; ++j) {
      CI_.block<1, 3>(row, col) = frictionPyramidFacet(n, spec.friction, facets, j).transpose();
      ci0_[row++] = 0.0;
    }
    // f_min ≤ n·f ≤ f_max for an ordinary contact; 0 ≤ n·f ≤ max(b, 1 mN) for one bounded below
    // f_max (the sliver keeps the two bounds apart: coincident bounds are linearly dependent
    // constraints for the active set)
    const double b = bound_[static_cast<std::size_t>(c)];
    const bool bounded = b < opt_.max_normal_force;
    CI_.block<1, 3>(row, col) = n.transpose();
    ci0_[row++] = bounded ? 0.0 : -opt_.min_normal_force;
    CI_.block<1, 3>(row, col) = -n.transpose();
    ci0_[row++] = bounded ? std::max(b, 1e-3) : opt_.max_normal_force;
  }

  // ---- solve; the equality-only problem where the full one fails
  qp_status_ = qp_->solve(H_, g_, CE_, ce0_, CI_, ci0_, x_);
  if (qp_status_ != QpStatus::kOptimal) {
    fallback_ = used_eq_ = true;
    if (qp_eq_->solve(H_, g_, CE_, ce0_, CI_empty_, ci0_empty_, x_) != QpStatus::kOptimal) return fail(Status::kInfeasible);
  }
  qdd_ = x_.head(nv_);
  f_ = x_.tail(r);
  tau_ = h_.tail(na_);
  tau_.noalias() += T_ * x_;
  if (!tau_.allFinite()) return fail(Status::kInfeasible);
  saturated_ = 0;
  if (opt_.torque_limit.size() == na_) {
    for (int j = 0; j < na_; ++j) {
      const double lim = opt_.torque_limit[j];
      if (std::abs(tau_[j]) >= lim * (1.0 - 1e-9)) {
        tau_[j] = std::copysign(std::min(std::abs(tau_[j]), lim), tau_[j]);
        saturated_ |= 1u << j;
      }
    }
  }
  reaction_ = -f_;
  if (n_int_ > 0) {
    f_int_predicted_.noalias() = W * reaction_;
    if (writes_reference) internal_force_reference = f_int_predicted_;
  }
  violations_ = 0;
  for (int c = 0; c < k_; ++c) {
    const ContactSpec& spec = contacts_.specs()[static_cast<std::size_t>(c)];
    const Eigen::Vector3d f = f_.segment<3>(3 * c);
    const double fn = spec.normal.dot(f);
    const double ft = (f - fn * spec.normal).norm();
    margin_[c] = spec.friction * fn - ft;
    if (fn < 0.0 || margin_[c] < -1e-9 * (1.0 + std::abs(fn))) violations_ |= 1u << c;
  }
  safe_.good(tau_);
  last_status_ = Status::kOk;
  return Status::kOk;
}

}  // namespace wbosc
