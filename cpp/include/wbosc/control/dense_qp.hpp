// DenseQp: a dense convex quadratic program of fixed size, solved by a maintained solver by name.
//
//   min_x ½ xᵀ H x + gᵀ x   s.t.   E x + e = 0   (n_eq rows),   C x + c ≥ 0   (n_in rows)
//
// H must be symmetric positive definite. The sizes are fixed at construction; solve() allocates
// nothing and throws nothing. Solvers (names for the `qp_solver` options):
//   "eiquadprog"  eiquadprog's EiquadprogFast (Goldfarb-Idnani dual active set; the eiquadprog
//                 wheel of PyPI, which TSID uses): exact to rounding at its optimum, iterations =
//                 active-set changes
//   "proxsuite"   ProxSuite's dense ProxQP (primal-dual augmented Lagrangian, warm-started from the
//                 last solution; the proxsuite wheel of PyPI): optimal to its tolerance eps_abs
// docs/benchmarks.md, "The QP controller" compares them on the controller's own problems.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>

namespace wbosc {

enum class QpStatus { kOptimal = 0, kInfeasible, kMaxIterations, kFailed, kNonFinite, kNotRun };
const char* toString(QpStatus s);

class DenseQp {
 public:
  virtual ~DenseQp() = default;
  virtual QpStatus solve(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& E,
                         const Eigen::VectorXd& e, const Eigen::MatrixXd& C, const Eigen::VectorXd& c,
                         Eigen::VectorXd& x) noexcept = 0;
  virtual int iterations() const noexcept = 0;
  virtual const char* name() const noexcept = 0;
};

// The solver `name` ("eiquadprog", "proxsuite") for n variables, n_eq equalities and n_in
// inequalities, at most max_iterations iterations (proxsuite: also its absolute tolerance
// tolerance). Another name, or one this build has not: std::invalid_argument naming the known.
std::unique_ptr<DenseQp> makeDenseQp(const std::string& name, int n, int n_eq, int n_in, int max_iterations,
                                     double tolerance = 1e-9);

}  // namespace wbosc
