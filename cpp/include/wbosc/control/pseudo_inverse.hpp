// Thresholded pseudo-inverse of a symmetric positive semi-definite matrix, allocation-free after
// construction (the eigen-solver and outputs are sized once).
//
// Eigenvalues below  relative_tolerance * max(λ_max, absolute_floor)  count as zero. The rank
// used is reported: multi-contact matrices such as U Ns A⁻¹ (U Ns)ᵀ are singular by construction
// (rank 5 of 6 for Hume in dual support), and rank-deficient task sets must not blow up.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

namespace wbosc {

class SymmetricPseudoInverse {
 public:
  explicit SymmetricPseudoInverse(Eigen::Index n = 0) { resize(n); }

  void resize(Eigen::Index n) {
    solver_ = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(n);
    pinv_ = Eigen::MatrixXd::Zero(n, n);
    scaled_ = Eigen::MatrixXd::Zero(n, n);
    inverse_values_ = Eigen::VectorXd::Zero(n);
    rank_ = 0;
  }

  // Returns the rank used; the pseudo-inverse is then pinv(). A non-finite input gives rank -1
  // and a zero pseudo-inverse.
  int compute(const Eigen::Ref<const Eigen::MatrixXd>& m, double relative_tolerance,
              double absolute_floor = 1e-300) noexcept {
    const Eigen::Index n = m.rows();
    if (n == 0) { rank_ = 0; return 0; }
    if (!m.allFinite()) { pinv_.setZero(); rank_ = -1; return -1; }
    solver_.compute(m, Eigen::ComputeEigenvectors);
    if (solver_.info() != Eigen::Success) { pinv_.setZero(); rank_ = -1; return -1; }
    const auto& values = solver_.eigenvalues();  // ascending
    const double threshold = relative_tolerance * std::max(values[n - 1], absolute_floor);
    rank_ = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (values[i] > threshold) { inverse_values_[i] = 1.0 / values[i]; ++rank_; }
      else inverse_values_[i] = 0.0;
    }
    const auto& vectors = solver_.eigenvectors();
    scaled_.noalias() = vectors * inverse_values_.asDiagonal();
    pinv_.noalias() = scaled_ * vectors.transpose();
    return rank_;
  }

  const Eigen::MatrixXd& pinv() const { return pinv_; }
  int rank() const { return rank_; }
  const Eigen::VectorXd& eigenvalues() const { return solver_.eigenvalues(); }

 private:
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver_;
  Eigen::MatrixXd pinv_, scaled_;
  Eigen::VectorXd inverse_values_;
  int rank_ = 0;
};

}  // namespace wbosc
