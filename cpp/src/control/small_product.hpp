// Dense products of the tick sized for their cost (internal to the control library).
//
// Eigen's blocked matrix product (GEMM) packs its operands before the arithmetic; for the
// products of a 12-DoF robot's tick (a few hundred multiply-adds) that set-up costs more than the
// arithmetic. Below kLazyProductMaxMadds multiply-adds the product is coefficient-wise; for larger
// products (a 30-DoF model's 24 x 24 blocks) the blocked product is faster again.
//
// The coefficient-wise product has two forms. When the left factor and the destination are
// column-major with contiguous columns and the destination has at most kColumnKernelMaxRows rows,
// a column kernel whose column length is a compile-time constant (one instantiation per length,
// chosen at run time) accumulates each destination column in registers:
//   c(:, j) = Σ_p a(:, p) b(p, j), p in increasing order.
// That is the order of Eigen's lazyProduct, so both forms give the same bits; with the length
// known the compiler unrolls and vectorises the column, which Eigen's run-time-sized loop does
// not (docs/benchmarks.md). Anything else goes to Eigen's lazyProduct. The choice depends only on the sizes and storage, never on the values.
#pragma once

#include <Eigen/Core>

#include <type_traits>
#include <utility>

namespace wbosc::detail {

constexpr Eigen::Index kLazyProductMaxMadds = 1024;
constexpr int kColumnKernelMaxRows = 24;

template <typename A, typename B>
bool lazyIsCheaper(const A& a, const B& b) {
  return a.rows() * a.cols() * b.cols() <= kLazyProductMaxMadds;
}

namespace kernel {

enum class Mode { kSet, kAdd, kSubtract };

// c (M x n, leading dimension ldc) =, += or -= a (M x k, leading dimension lda) * b (k x n)
template <int M, Mode mode, typename B>
void columns(Eigen::Index n, Eigen::Index k, const double* __restrict a, Eigen::Index lda, const B& b,
             double* __restrict c, Eigen::Index ldc) noexcept {
  for (Eigen::Index j = 0; j < n; ++j) {
    double acc[M];
    const double b0 = b.coeff(0, j);
    for (int i = 0; i < M; ++i) acc[i] = a[i] * b0;
    for (Eigen::Index p = 1; p < k; ++p) {
      const double bp = b.coeff(p, j);
      const double* ap = a + p * lda;
      for (int i = 0; i < M; ++i) acc[i] += ap[i] * bp;
    }
    double* cj = c + j * ldc;
    if constexpr (mode == Mode::kSet) {
      for (int i = 0; i < M; ++i) cj[i] = acc[i];
    } else if constexpr (mode == Mode::kAdd) {
      for (int i = 0; i < M; ++i) cj[i] += acc[i];
    } else {
      for (int i = 0; i < M; ++i) cj[i] -= acc[i];
    }
  }
}

template <Mode mode, typename B, int... Ms>
bool dispatch(int m, Eigen::Index n, Eigen::Index k, const double* a, Eigen::Index lda, const B& b, double* c,
              Eigen::Index ldc, std::integer_sequence<int, Ms...>) noexcept {
  // one instantiation per column length 1..kColumnKernelMaxRows
  return ((m == Ms + 1 ? (columns<Ms + 1, mode>(n, k, a, lda, b, c, ldc), true) : false) || ...);
}

template <typename T>
constexpr bool kColumnMajorDirect = (std::decay_t<T>::Flags & Eigen::DirectAccessBit) &&
                                    !(std::decay_t<T>::Flags & Eigen::RowMajorBit);

// True when the column kernel did the product (k ≥ 1, a and dst column-major with unit inner stride).
template <Mode mode, typename Dst, typename A, typename B>
bool tryColumns(Dst& dst, const A& a, const B& b) noexcept {
  if constexpr (kColumnMajorDirect<A> && kColumnMajorDirect<Dst>) {
    if (a.rows() < 1 || a.rows() > kColumnKernelMaxRows || a.cols() < 1 || a.innerStride() != 1 ||
        dst.innerStride() != 1)
      return false;
    return dispatch<mode>(static_cast<int>(a.rows()), b.cols(), a.cols(), a.data(), a.outerStride(), b, dst.data(),
                          dst.outerStride(), std::make_integer_sequence<int, kColumnKernelMaxRows>{});
  } else {
    return false;
  }
}

}  // namespace kernel

// dst = a * b (dst must not alias a or b)
template <typename Dst, typename A, typename B>
void setProduct(Dst&& dst, const A& a, const B& b) {
  if (lazyIsCheaper(a, b)) {
    if (!kernel::tryColumns<kernel::Mode::kSet>(dst, a, b)) dst.noalias() = a.lazyProduct(b);
  } else {
    dst.noalias() = a * b;
  }
}

// dst += a * b (dst must not alias a or b)
template <typename Dst, typename A, typename B>
void addProduct(Dst&& dst, const A& a, const B& b) {
  if (lazyIsCheaper(a, b)) {
    if (!kernel::tryColumns<kernel::Mode::kAdd>(dst, a, b)) dst.noalias() += a.lazyProduct(b);
  } else {
    dst.noalias() += a * b;
  }
}

// dst -= a * b (dst must not alias a or b)
template <typename Dst, typename A, typename B>
void subtractProduct(Dst&& dst, const A& a, const B& b) {
  if (lazyIsCheaper(a, b)) {
    if (!kernel::tryColumns<kernel::Mode::kSubtract>(dst, a, b)) dst.noalias() -= a.lazyProduct(b);
  } else {
    dst.noalias() -= a * b;
  }
}

}  // namespace wbosc::detail
