// Thresholded pseudo-inverse of a symmetric positive semi-definite matrix, allocation-free after
// construction (the eigen-solver and outputs are sized once).
//
// Eigenvalues below  relative_tolerance * max(λ_max, absolute_floor)  count as zero. The rank
// used is reported: multi-contact matrices such as U Ns A⁻¹ (U Ns)ᵀ are singular by construction
// (rank 5 of 6 for Hume in dual support), and rank-deficient task sets must not blow up.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <algorithm>

#include <cmath>
#include <stdexcept>
#include <string>

namespace wbosc {

class SymmetricPseudoInverse {
 public:
  // How the last compute() got its answer (for inspection and tests).
  enum class Method { kNone, kCholesky, kKnownNullSpace, kEigen };

  // Eigen's solver allocates Householder workspaces for fully dynamic matrices; with a
  // compile-time bound on the size they live on the stack. 24 covers 8 point contacts or
  // 24 actuated joints.
  static constexpr int kMaxSize = 24;
  using BoundedMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxSize, kMaxSize>;
  using BoundedVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxSize, 1>;

  explicit SymmetricPseudoInverse(Eigen::Index n = 0) { resize(n); }

  void resize(Eigen::Index n) {
    if (n > kMaxSize)
      throw std::invalid_argument("SymmetricPseudoInverse: size " + std::to_string(n) + " exceeds the bound " +
                                  std::to_string(kMaxSize));
    work_ = BoundedMatrix::Zero(n, n);
    solver_ = Eigen::SelfAdjointEigenSolver<BoundedMatrix>(n);
    factor_ = BoundedMatrix::Zero(n, n);
    llt_ = Eigen::LLT<BoundedMatrix>(n);
    pinv_ = Eigen::MatrixXd::Zero(n, n);
    scaled_ = BoundedMatrix::Zero(n, n);
    inverse_values_ = BoundedVector::Zero(n);
    basis_ = BoundedMatrix::Zero(n, n);
    rank_ = 0;
  }

  // Returns the rank used; the pseudo-inverse is then pinv(). A non-finite input gives rank -1
  // and a zero pseudo-inverse.
  int compute(const Eigen::Ref<const Eigen::MatrixXd>& m, double relative_tolerance,
              double absolute_floor = 1e-300) noexcept {
    const Eigen::Index n = m.rows();
    method_ = Method::kNone;
    null_dim_ = 0;
    if (n == 0) { rank_ = 0; return 0; }
    if (!m.allFinite()) { pinv_.setZero(); rank_ = -1; return -1; }
    work_ = m;
    // Fast path (8x cheaper for 6x6): when a Cholesky factorisation exists and proves the matrix
    // full rank under the same threshold, the pseudo-inverse is the inverse. Sufficient test:
    // λ_min ≥ 1/tr(M⁻¹) and λ_max ≤ tr(M), so 1/tr(M⁻¹) > tol · max(tr(M), floor) implies
    // λ_min > tol · max(λ_max, floor). Otherwise the eigen-decomposition decides the rank.
    if (choleskyInverse(n)) {
      const double trace_inverse = pinv_.trace();
      if (trace_inverse > 0.0 && std::isfinite(trace_inverse) &&
          1.0 / trace_inverse > relative_tolerance * std::max(work_.trace(), absolute_floor)) {
        rank_ = static_cast<int>(n);
        method_ = Method::kCholesky;
        return rank_;
      }
    }
    method_ = Method::kEigen;
    solver_.compute(work_, Eigen::ComputeEigenvectors);
    if (solver_.info() != Eigen::Success) { pinv_.setZero(); rank_ = -1; method_ = Method::kNone; return -1; }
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

  // The same pseudo-inverse when the null space of m is known: the columns of `null_basis` (n x p,
  // any scaling, possibly dependent) span it. With Q an orthonormal basis of those columns and
  // s = tr(m)/n, m + s Q Qᵀ is invertible exactly when null(m) = span(Q), and then
  //   m⁺ = (m + s Q Qᵀ)⁻¹ − Q Qᵀ / s,
  // one Cholesky instead of an eigen-decomposition (Φ in multi-contact support, whose null space
  // is the internal forces' torques). Used only when it proves itself: m Q ≈ 0 and the Cholesky
  // shows every other eigenvalue above the threshold (the test of compute()); otherwise this
  // falls back to compute(), so the result never depends on the hint being right.
  int compute(const Eigen::Ref<const Eigen::MatrixXd>& m, const Eigen::Ref<const Eigen::MatrixXd>& null_basis,
              double relative_tolerance, double absolute_floor = 1e-300) noexcept {
    const Eigen::Index n = m.rows();
    if (n == 0 || null_basis.cols() == 0 || null_basis.rows() != n || null_basis.cols() > n || !m.allFinite() ||
        !null_basis.allFinite())
      return compute(m, relative_tolerance, absolute_floor);
    // Modified Gram-Schmidt, dropping columns that add less than 1e-6 of their norm.
    Eigen::Index q = 0;
    for (Eigen::Index c = 0; c < null_basis.cols(); ++c) {
      const double norm0 = null_basis.col(c).norm();
      if (!(norm0 > 0.0)) continue;
      basis_.col(q) = null_basis.col(c);
      for (Eigen::Index j = 0; j < q; ++j) basis_.col(q) -= basis_.col(j).dot(basis_.col(q)) * basis_.col(j);
      const double norm = basis_.col(q).norm();
      if (norm > 1e-6 * norm0) { basis_.col(q) /= norm; ++q; }
    }
    const double trace = m.trace();
    if (q == 0 || !(trace > 0.0)) return compute(m, relative_tolerance, absolute_floor);
    const auto Q = basis_.leftCols(q);
    // The hint must be right: |m Q| at rounding level of m.
    scaled_.leftCols(q).noalias() = m.lazyProduct(Q);  // (coefficient-wise: no GEMM set-up)
    if (scaled_.leftCols(q).norm() > relative_tolerance * trace) return compute(m, relative_tolerance, absolute_floor);
    const double s = trace / static_cast<double>(n);
    work_ = m;
    work_.noalias() += (s * Q).lazyProduct(Q.transpose());
    if (!choleskyInverse(n)) return compute(m, relative_tolerance, absolute_floor);
    const double trace_inverse = pinv_.trace();
    if (!(trace_inverse > 0.0) || !std::isfinite(trace_inverse) ||
        !(1.0 / trace_inverse > relative_tolerance * std::max(work_.trace(), absolute_floor)))
      return compute(m, relative_tolerance, absolute_floor);
    pinv_.noalias() -= ((1.0 / s) * Q).lazyProduct(Q.transpose());
    null_dim_ = q;
    rank_ = static_cast<int>(n - q);
    method_ = Method::kKnownNullSpace;
    return rank_;
  }

  const Eigen::MatrixXd& pinv() const { return pinv_; }
  // After a compute() that used the known null space (method() == kKnownNullSpace): the
  // orthonormal basis Q of that null space (n x p); m m⁺ = I − Q Qᵀ.
  Eigen::Block<const BoundedMatrix, Eigen::Dynamic, Eigen::Dynamic, true> nullBasis() const {
    return basis_.leftCols(null_dim_);
  }
  int rank() const { return rank_; }
  Method method() const { return method_; }

 private:
  // pinv_ = work_⁻¹ from the Cholesky factorisation work_ = L Lᵀ of its lower triangle (as
  // Eigen::LLT reads it), false when a pivot is not positive (not positive definite). Up to
  // kPlainLoopsMax plain loops (pinv_ = L⁻ᵀ L⁻¹, symmetric by construction): at these sizes
  // Eigen's blocked triangular solves cost several times the arithmetic; beyond, Eigen's LLT.
  static constexpr Eigen::Index kPlainLoopsMax = 12;
  bool choleskyInverse(Eigen::Index n) noexcept {
    if (n > kPlainLoopsMax || n > factor_.rows() || n > scaled_.rows() || pinv_.rows() != n || pinv_.cols() != n) {
      llt_.compute(work_);
      if (llt_.info() != Eigen::Success) return false;
      pinv_.setIdentity();
      llt_.solveInPlace(pinv_);
      return std::isfinite(pinv_.trace());
    }
    switch (n) {  // the size a compile-time constant: loops the compiler unrolls
      case 1: return choleskyInverseFixed<1>();
      case 2: return choleskyInverseFixed<2>();
      case 3: return choleskyInverseFixed<3>();
      case 4: return choleskyInverseFixed<4>();
      case 5: return choleskyInverseFixed<5>();
      case 6: return choleskyInverseFixed<6>();
      case 7: return choleskyInverseFixed<7>();
      case 8: return choleskyInverseFixed<8>();
      case 9: return choleskyInverseFixed<9>();
      case 10: return choleskyInverseFixed<10>();
      case 11: return choleskyInverseFixed<11>();
      default: return choleskyInverseFixed<12>();
    }
  }

  // choleskyInverse for n = N (at most kPlainLoopsMax)
  template <int N>
  bool choleskyInverseFixed() noexcept {
    constexpr Eigen::Index n = N;
    // Column-major n x n storage throughout (the work matrices are sized n x n). The factor is
    // kept as R = Lᵀ (upper triangular), so that every inner product below runs over contiguous
    // memory: row i of L is column i of R.
    const Eigen::Index ld = n;
    const double* __restrict W = work_.data();
    double* __restrict R = factor_.data();       // R(k, i) = L(i, k) at R[k + i * ld]
    double* __restrict Li = scaled_.data();      // L⁻¹, lower triangular, column-major
    double* __restrict P = pinv_.data();
    double* __restrict inv_diag = inverse_values_.data();  // 1 / L(j, j): one division per pivot
    for (Eigen::Index j = 0; j < n; ++j) {
      const double* rj = R + j * ld;
      double d = W[j + j * ld];
      for (Eigen::Index k = 0; k < j; ++k) d -= rj[k] * rj[k];
      if (!(d > 0.0)) return false;
      const double ljj = std::sqrt(d);
      R[j + j * ld] = ljj;
      inv_diag[j] = 1.0 / ljj;
      for (Eigen::Index i = j + 1; i < n; ++i) {
        const double* ri = R + i * ld;
        double x = W[i + j * ld];  // the lower triangle, as Eigen::LLT reads it
        for (Eigen::Index k = 0; k < j; ++k) x -= ri[k] * rj[k];
        R[j + i * ld] = x * inv_diag[j];
      }
    }
    // L⁻¹: column j by forward substitution, Li(i, j) = −Σ_{j ≤ k < i} L(i, k) Li(k, j) / L(i, i)
    for (Eigen::Index j = 0; j < n; ++j) {
      double* lj = Li + j * ld;
      lj[j] = inv_diag[j];
      for (Eigen::Index i = j + 1; i < n; ++i) {
        const double* ri = R + i * ld;
        double x = 0.0;
        for (Eigen::Index k = j; k < i; ++k) x -= ri[k] * lj[k];
        lj[i] = x * inv_diag[i];
      }
    }
    // work_⁻¹ = L⁻ᵀ L⁻¹: entry (i, j), i ≥ j, is Σ_{k ≥ i} L⁻¹(k, i) L⁻¹(k, j)
    for (Eigen::Index j = 0; j < n; ++j) {
      const double* lj = Li + j * ld;
      for (Eigen::Index i = j; i < n; ++i) {
        const double* li = Li + i * ld;
        double x = 0.0;
        for (Eigen::Index k = i; k < n; ++k) x += li[k] * lj[k];
        P[i + j * ld] = x;
        P[j + i * ld] = x;
      }
    }
    return std::isfinite(pinv_.trace());
  }

  Eigen::SelfAdjointEigenSolver<BoundedMatrix> solver_;
  Eigen::LLT<BoundedMatrix> llt_;
  BoundedMatrix work_, scaled_, basis_, factor_;
  Eigen::MatrixXd pinv_;
  BoundedVector inverse_values_;
  int rank_ = 0;
  Eigen::Index null_dim_ = 0;
  Method method_ = Method::kNone;
};

}  // namespace wbosc
