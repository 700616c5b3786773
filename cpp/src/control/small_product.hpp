// Dense products of the tick sized for their cost (internal to the control library).
//
// Eigen's blocked matrix product (GEMM) packs its operands before the arithmetic; for the
// products of a 12-DoF robot's tick (a few hundred multiply-adds) that set-up costs more than the
// arithmetic, and the coefficient-wise product (lazyProduct) is faster. For larger products (a
// 30-DoF model's 24 x 24 blocks) the blocked product is faster again. The choice is by the number
// of multiply-adds, so the result is the same product either way (to rounding).
#pragma once

#include <Eigen/Core>

namespace wbosc::detail {

constexpr Eigen::Index kLazyProductMaxMadds = 1024;

template <typename A, typename B>
bool lazyIsCheaper(const A& a, const B& b) {
  return a.rows() * a.cols() * b.cols() <= kLazyProductMaxMadds;
}

// dst = a * b (dst must not alias a or b)
template <typename Dst, typename A, typename B>
void setProduct(Dst&& dst, const A& a, const B& b) {
  if (lazyIsCheaper(a, b)) dst.noalias() = a.lazyProduct(b);
  else dst.noalias() = a * b;
}

// dst -= a * b (dst must not alias a or b)
template <typename Dst, typename A, typename B>
void subtractProduct(Dst&& dst, const A& a, const B& b) {
  if (lazyIsCheaper(a, b)) dst.noalias() -= a.lazyProduct(b);
  else dst.noalias() -= a * b;
}

}  // namespace wbosc::detail
