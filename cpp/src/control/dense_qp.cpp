// DenseQp's solvers: eiquadprog here; ProxSuite in dense_qp_proxsuite.cpp (its own translation
// unit: its headers are heavy to compile).
#include "wbosc/control/dense_qp.hpp"

#include <eiquadprog/eiquadprog-fast.hpp>

#include <stdexcept>

namespace wbosc {

#ifdef WBOSC_WITH_PROXSUITE
std::unique_ptr<DenseQp> makeProxsuiteQp(int n, int n_eq, int n_in, int max_iterations, double tolerance);
#endif

namespace {

class EiquadprogQp final : public DenseQp {
 public:
  EiquadprogQp(int n, int n_eq, int n_in, int max_iterations) {
    solver_.reset(static_cast<std::size_t>(n), static_cast<std::size_t>(n_eq), static_cast<std::size_t>(n_in));
    solver_.setMaxIter(max_iterations);
  }
  QpStatus solve(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& E, const Eigen::VectorXd& e,
                 const Eigen::MatrixXd& C, const Eigen::VectorXd& c, Eigen::VectorXd& x) noexcept override {
    if (!H.allFinite() || !g.allFinite() || !E.allFinite() || !e.allFinite() || !C.allFinite() || !c.allFinite())
      return QpStatus::kNonFinite;
    const auto s = solver_.solve_quadprog(H, g, E, e, C, c, x);
    switch (s) {
      case eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL: break;
      // eiquadprog-fast reports an infeasible problem as UNBOUNDED (Goldfarb-Idnani: the dual is
      // unbounded); the primal cannot be, H is positive definite
      case eiquadprog::solvers::EIQUADPROG_FAST_INFEASIBLE:
      case eiquadprog::solvers::EIQUADPROG_FAST_UNBOUNDED: return QpStatus::kInfeasible;
      case eiquadprog::solvers::EIQUADPROG_FAST_MAX_ITER_REACHED: return QpStatus::kMaxIterations;
      default: return QpStatus::kFailed;
    }
    return x.allFinite() ? QpStatus::kOptimal : QpStatus::kNonFinite;
  }
  int iterations() const noexcept override { return solver_.getIteratios(); }
  const char* name() const noexcept override { return "eiquadprog"; }

 private:
  eiquadprog::solvers::EiquadprogFast solver_;
};

}  // namespace

std::unique_ptr<DenseQp> makeDenseQp(const std::string& name, int n, int n_eq, int n_in, int max_iterations,
                                     double tolerance) {
  if (n < 1 || n_eq < 0 || n_in < 0) throw std::invalid_argument("DenseQp: sizes must be n >= 1, n_eq, n_in >= 0");
  if (max_iterations < 1) throw std::invalid_argument("DenseQp: max_iterations must be at least 1");
  if (!(tolerance > 0.0)) throw std::invalid_argument("DenseQp: the tolerance must be positive");
  if (name == "eiquadprog") return std::make_unique<EiquadprogQp>(n, n_eq, n_in, max_iterations);
#ifdef WBOSC_WITH_PROXSUITE
  if (name == "proxsuite") return makeProxsuiteQp(n, n_eq, n_in, max_iterations, tolerance);
  const char* known = "eiquadprog, proxsuite";
#else
  const char* known = "eiquadprog (this build has no proxsuite)";
#endif
  throw std::invalid_argument("unknown qp_solver '" + name + "' (known: " + known + ")");
}

const char* toString(QpStatus s) {
  switch (s) {
    case QpStatus::kOptimal: return "optimal";
    case QpStatus::kInfeasible: return "infeasible";
    case QpStatus::kMaxIterations: return "max_iterations";
    case QpStatus::kFailed: return "failed";
    case QpStatus::kNonFinite: return "non_finite";
    case QpStatus::kNotRun: return "not_run";
  }
  return "unknown";
}

}  // namespace wbosc
