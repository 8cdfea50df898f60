// Counting the heap allocations a scope makes: the binary that includes this (once, in one file) has malloc, calloc
// and realloc (which operator new uses too) replaced with counting versions, which count only while an
// AllocationCounter lives.
#pragma once

#include <atomic>
#include <cstddef>

extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t count, size_t size);
void* __libc_realloc(void* ptr, size_t size);
}

namespace caging::testing {
inline std::atomic<bool> counting_allocations{false};
inline std::atomic<long> allocations{0};
}  // namespace caging::testing

extern "C" {
void* malloc(size_t size) {
  using namespace caging::testing;
  if (counting_allocations.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(size_t count, size_t size) {
  using namespace caging::testing;
  if (counting_allocations.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* ptr, size_t size) {
  using namespace caging::testing;
  if (counting_allocations.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(ptr, size);
}
}

namespace caging::testing {

// Counts the heap allocations made while it lives.
class AllocationCounter {
 public:
  AllocationCounter() {
    allocations = 0;
    counting_allocations = true;
  }
  ~AllocationCounter() { counting_allocations = false; }
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  long count() const { return allocations.load(); }
};

}  // namespace caging::testing
