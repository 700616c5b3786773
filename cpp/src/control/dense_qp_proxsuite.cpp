// DenseQp by ProxSuite's dense ProxQP (header-only, from the proxsuite wheel's cmeel.prefix). Its
// model is set up once at construction (the workspace is sized there); each solve updates the
// matrices in place and warm-starts from the previous solution.
#include <proxsuite/proxqp/dense/dense.hpp>

#include <limits>

#include "wbosc/control/dense_qp.hpp"

namespace wbosc {

namespace {

namespace pq = proxsuite::proxqp;

class ProxsuiteQp final : public DenseQp {
 public:
  ProxsuiteQp(int n, int n_eq, int n_in, int max_iterations, double tolerance) : qp_(n, n_eq, n_in) {
    qp_.settings.eps_abs = tolerance;
    qp_.settings.eps_rel = 0.0;
    qp_.settings.max_iter = max_iterations;
    qp_.settings.verbose = false;
    qp_.settings.compute_timings = false;
    qp_.settings.initial_guess = pq::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
    b_ = Eigen::VectorXd::Zero(n_eq);
    l_ = Eigen::VectorXd::Zero(n_in);
    u_ = Eigen::VectorXd::Constant(n_in, 1e20);  // one-sided: C x ≥ l
    const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(n, n);
    const Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
    const Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n_eq, n), C = Eigen::MatrixXd::Zero(n_in, n);
    qp_.init(H, g, A, b_, C, l_, u_, false);  // no preconditioner: the problem is already scaled by its weights
  }
  QpStatus solve(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& E, const Eigen::VectorXd& e,
                 const Eigen::MatrixXd& C, const Eigen::VectorXd& c, Eigen::VectorXd& x) noexcept override {
    if (!H.allFinite() || !g.allFinite() || !E.allFinite() || !e.allFinite() || !C.allFinite() || !c.allFinite())
      return QpStatus::kNonFinite;
    b_ = -e;
    l_ = -c;
    try {
      qp_.update(H, g, E, b_, C, l_, u_, false);
      qp_.solve();
    } catch (...) {
      return QpStatus::kFailed;
    }
    switch (qp_.results.info.status) {
      case pq::QPSolverOutput::PROXQP_SOLVED: break;
      case pq::QPSolverOutput::PROXQP_MAX_ITER_REACHED: return QpStatus::kMaxIterations;
      case pq::QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE:
      case pq::QPSolverOutput::PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: return QpStatus::kInfeasible;
      default: return QpStatus::kFailed;
    }
    x = qp_.results.x;
    return x.allFinite() ? QpStatus::kOptimal : QpStatus::kNonFinite;
  }
  int iterations() const noexcept override { return static_cast<int>(qp_.results.info.iter); }
  const char* name() const noexcept override { return "proxsuite"; }

 private:
  pq::dense::QP<double> qp_;
  Eigen::VectorXd b_, l_, u_;
};

}  // namespace

std::unique_ptr<DenseQp> makeProxsuiteQp(int n, int n_eq, int n_in, int max_iterations, double tolerance) {
  return std::make_unique<ProxsuiteQp>(n, n_eq, n_in, max_iterations, tolerance);
}

}  // namespace wbosc
