#include "wbosc/control/contact_force_qp.hpp"

#include <eiquadprog/eiquadprog-fast.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace wbosc {

ContactForceQp::ContactForceQp(int contacts, ContactForceQpOptions options) : opt_(options), k_(contacts) {
  if (k_ < 2) throw std::invalid_argument("ContactForceQp: needs at least 2 contacts, got " + std::to_string(k_));
  if (opt_.friction_facets < 3)
    throw std::invalid_argument("ContactForceQp: friction_facets must be at least 3, got " + std::to_string(opt_.friction_facets));
  if (!(opt_.min_normal_force >= 0.0) || !(opt_.max_normal_force > opt_.min_normal_force) || !std::isfinite(opt_.max_normal_force))
    throw std::invalid_argument("ContactForceQp: normal-force bounds need 0 <= min < max < inf");
  if (!(opt_.regularization > 0.0) || !std::isfinite(opt_.regularization))
    throw std::invalid_argument("ContactForceQp: regularization must be a positive number");
  if (opt_.max_iterations < 1) throw std::invalid_argument("ContactForceQp: max_iterations must be at least 1");
  n_ = k_ * (k_ - 1) / 2;
  const int m = (opt_.friction_facets + 2) * k_;
  H_ = Eigen::MatrixXd::Zero(n_, n_);
  g_ = Eigen::VectorXd::Zero(n_);
  CE_ = Eigen::MatrixXd::Zero(0, n_);
  ce0_ = Eigen::VectorXd::Zero(0);
  CI_ = Eigen::MatrixXd::Zero(m, n_);
  ci0_ = Eigen::VectorXd::Zero(m);
  Bc_ = Eigen::MatrixXd::Zero(3, n_);
  x_ = Eigen::VectorXd::Zero(n_);
  f_ref_ = Eigen::VectorXd::Zero(3 * k_);
  solver_ = std::make_unique<eiquadprog::solvers::EiquadprogFast>();
  solver_->reset(static_cast<std::size_t>(n_), 0, static_cast<std::size_t>(m));
  solver_->setMaxIter(opt_.max_iterations);
}

ContactForceQp::~ContactForceQp() = default;
ContactForceQp::ContactForceQp(ContactForceQp&&) noexcept = default;
ContactForceQp& ContactForceQp::operator=(ContactForceQp&&) noexcept = default;

ContactForceQp::Status ContactForceQp::solve(const std::vector<ContactSpec>& contacts, const Eigen::VectorXd& f_perp,
                                             const Eigen::MatrixXd& w_pinv_t) noexcept {
  iterations_ = 0;
  if (static_cast<int>(contacts.size()) != k_ || f_perp.size() != 3 * k_ || w_pinv_t.rows() != 3 * k_ ||
      w_pinv_t.cols() != n_)
    return status_ = Status::kFailed;
  if (!f_perp.allFinite() || !w_pinv_t.allFinite()) return status_ = Status::kNonFinite;
  const int facets = opt_.friction_facets;
  H_.setIdentity();
  H_ *= opt_.regularization;
  g_.setZero();
  int row = 0;
  for (int c = 0; c < k_; ++c) {
    const ContactSpec& spec = contacts[static_cast<std::size_t>(c)];
    const double mu = spec.friction;
    const double nn = spec.normal.norm();
    if (!(mu > 0.0) || !std::isfinite(mu) || !(nn > 0.0) || !std::isfinite(nn)) return status_ = Status::kNonFinite;
    const Eigen::Vector3d n = spec.normal / nn;
    // f_c = −(F_⊥,c + B_c x): the ground force on the robot, affine in x
    Bc_ = -w_pinv_t.middleRows<3>(3 * c);
    const Eigen::Vector3d f0 = -f_perp.segment<3>(3 * c);
    // inequalities a ᵀ f ≥ 0 as CI x + ci0 ≥ 0, CI = aᵀ B_c, ci0 = aᵀ f0
    for (int j = 0; j < facets; ++j) {
      const Eigen::Vector3d a = frictionPyramidFacet(n, mu, facets, j);
      CI_.row(row).noalias() = a.transpose() * Bc_;
      ci0_[row++] = a.dot(f0);
    }
    CI_.row(row).noalias() = n.transpose() * Bc_;  // n·f − f_min ≥ 0
    ci0_[row++] = n.dot(f0) - opt_.min_normal_force;
    CI_.row(row).noalias() = -n.transpose() * Bc_;  // f_max − n·f ≥ 0
    ci0_[row++] = opt_.max_normal_force - n.dot(f0);
    // cost Σ ‖P f‖²/μ², P = I − n nᵀ (symmetric, idempotent): with B̃ = P B_c, H += B̃ᵀB̃/μ²,
    // g += B̃ᵀ P f0/μ² (eiquadprog's ½xᵀHx + gᵀx). B̃ overwrites B_c column by column (no heap temporary).
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - n * n.transpose();
    const double w = 1.0 / (mu * mu);
    for (int j = 0; j < n_; ++j) {
      const Eigen::Vector3d b = Bc_.col(j);
      Bc_.col(j) = P * b;
    }
    const Eigen::Vector3d pf0 = P * f0;
    H_.noalias() += w * (Bc_.transpose() * Bc_);
    g_.noalias() += w * (Bc_.transpose() * pf0);
  }
  const auto s = solver_->solve_quadprog(H_, g_, CE_, ce0_, CI_, ci0_, x_);
  iterations_ = solver_->getIteratios();
  switch (s) {
    case eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL: break;
    // eiquadprog-fast reports an infeasible problem as UNBOUNDED (Goldfarb-Idnani: the dual is
    // unbounded); the primal cannot be, H is positive definite
    case eiquadprog::solvers::EIQUADPROG_FAST_INFEASIBLE:
    case eiquadprog::solvers::EIQUADPROG_FAST_UNBOUNDED: return status_ = Status::kInfeasible;
    case eiquadprog::solvers::EIQUADPROG_FAST_MAX_ITER_REACHED: return status_ = Status::kMaxIterations;
    default: return status_ = Status::kFailed;
  }
  if (!x_.allFinite()) return status_ = Status::kNonFinite;
  f_ref_ = f_perp;
  f_ref_.noalias() += w_pinv_t * x_;  // F_r,ref = F_⊥ + W⁺ x
  return status_ = Status::kOptimal;
}

Eigen::Vector3d frictionPyramidFacet(const Eigen::Vector3d& n, double mu, int facets, int j) noexcept {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  if (std::abs(n.x()) > std::abs(n.y())) axis = Eigen::Vector3d::UnitY();
  if (std::abs(n.dot(axis)) > std::abs(n.z())) axis = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d t1 = (axis - n.dot(axis) * n).normalized();
  const Eigen::Vector3d t2 = n.cross(t1);
  const double phi = 2.0 * M_PI * j / facets;
  return mu * std::cos(M_PI / facets) * n - (std::cos(phi) * t1 + std::sin(phi) * t2);
}

const char* toString(ContactForceQp::Status s) {
  switch (s) {
    case ContactForceQp::Status::kOptimal: return "optimal";
    case ContactForceQp::Status::kInfeasible: return "infeasible";
    case ContactForceQp::Status::kMaxIterations: return "max_iterations";
    case ContactForceQp::Status::kFailed: return "failed";
    case ContactForceQp::Status::kNonFinite: return "non_finite";
    case ContactForceQp::Status::kNotRun: return "not_run";
  }
  return "unknown";
}

}  // namespace wbosc

namespace wbosc {

// Method 1 of Sec. IV-B: statics. Among the internal forces, pick the one whose contact forces sit
// deepest inside their friction cones: maximise min_c (μ_c f_n,c − |f_t,c|), a concave function of
// F_int, by golden-section search per coordinate (bounded work: 4 sweeps of 48 evaluations).
void staticsInternalForces(const std::vector<ContactSpec>& contacts, const Eigen::VectorXd& f_perp,
                           const Eigen::MatrixXd& w_pinv_t, Eigen::VectorXd& x) noexcept {
  const int k = static_cast<int>(contacts.size());
  const int n_int = static_cast<int>(x.size());
  double weight = 0.0;
  for (int c = 0; c < k; ++c) weight += f_perp.segment<3>(3 * c).norm();
  const double bound = 4.0 * std::max(weight, 1.0);
  auto score = [&](const Eigen::VectorXd& fint) {
    double worst = std::numeric_limits<double>::infinity();
    for (int c = 0; c < k; ++c) {
      const ContactSpec& spec = contacts[static_cast<std::size_t>(c)];
      Eigen::Vector3d f = -f_perp.segment<3>(3 * c);
      f.noalias() -= w_pinv_t.middleRows<3>(3 * c) * fint;
      const double fn = spec.normal.dot(f);
      worst = std::min(worst, spec.friction * fn - (f - fn * spec.normal).norm());
    }
    return worst;
  };
  const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int sweep = 0; sweep < (n_int == 1 ? 1 : 4); ++sweep) {
    for (int i = 0; i < n_int; ++i) {
      double lo = -bound, hi = bound;
      double a = hi - golden * (hi - lo), b = lo + golden * (hi - lo);
      x[i] = a; double fa = score(x);
      x[i] = b; double fb = score(x);
      for (int it = 0; it < 48; ++it) {
        if (fa < fb) { lo = a; a = b; fa = fb; b = lo + golden * (hi - lo); x[i] = b; fb = score(x); }
        else { hi = b; b = a; fb = fa; a = hi - golden * (hi - lo); x[i] = a; fa = score(x); }
      }
      x[i] = 0.5 * (lo + hi);
    }
  }
}

}  // namespace wbosc
