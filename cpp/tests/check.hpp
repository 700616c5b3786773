// Minimal test macros: a failed CHECK prints where and why and makes the test exit non-zero.
#pragma once
#include <cstdio>
#include <cstdlib>

inline int& wboscTestFailures() {
  static int n = 0;
  return n;
}

#define CHECK(cond)                                                              \
  do {                                                                           \
    if (!(cond)) {                                                               \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++wboscTestFailures();                                                     \
    }                                                                            \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                               \
  do {                                                                                      \
    const double _a = (a), _b = (b);                                                        \
    if (!(std::abs(_a - _b) <= (tol))) {                                                    \
      std::fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g vs %s = %.17g (tol %g)\n", \
                   __FILE__, __LINE__, #a, _a, #b, _b, double(tol));                        \
      ++wboscTestFailures();                                                                \
    }                                                                                       \
  } while (0)

#define TEST_MAIN_END()                                                 \
  do {                                                                  \
    if (wboscTestFailures()) {                                          \
      std::fprintf(stderr, "%d check(s) failed\n", wboscTestFailures()); \
      return 1;                                                         \
    }                                                                   \
    std::printf("all checks passed\n");                                 \
    return 0;                                                           \
  } while (0)
