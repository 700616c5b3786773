// Counts heap allocations on glibc by interposing malloc and friends in the test executable
// (the executable's definitions take precedence over libc's for every shared library, so
// allocations inside libwbosc and Pinocchio are counted too; operator new calls malloc).
#pragma once
#include <cerrno>
#include <cstddef>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace alloc_counter {
inline bool& counting() { static bool c = false; return c; }
inline long& count() { static long n = 0; return n; }
struct Scope {  // counts allocations while alive
  Scope() { count() = 0; counting() = true; }
  ~Scope() { counting() = false; }
  long allocations() const { return count(); }
};
// Called for each counted allocation: a debugger breakpoint here shows who allocated.
extern "C" __attribute__((noinline)) inline void alloc_counter_hit() { asm volatile(""); }
inline void note() {
  if (counting()) {
    ++count();
    alloc_counter_hit();
  }
}
}  // namespace alloc_counter

extern "C" {
void* malloc(std::size_t n) { alloc_counter::note(); return __libc_malloc(n); }
void* calloc(std::size_t a, std::size_t b) { alloc_counter::note(); return __libc_calloc(a, b); }
void* realloc(void* p, std::size_t n) { alloc_counter::note(); return __libc_realloc(p, n); }
void* memalign(std::size_t a, std::size_t n) { alloc_counter::note(); return __libc_memalign(a, n); }
void* aligned_alloc(std::size_t a, std::size_t n) { alloc_counter::note(); return __libc_memalign(a, n); }
int posix_memalign(void** p, std::size_t a, std::size_t n) {
  alloc_counter::note();
  *p = __libc_memalign(a, n);
  return *p ? 0 : ENOMEM;
}
}
