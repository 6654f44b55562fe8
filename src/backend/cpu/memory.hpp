// Host buffers for the CPU backend, counted so a build can report its peak working memory.
// They come from the library's pool (hlbvh::detail::pooled_allocate: oneTBB's scalable
// allocator), which keeps freed large blocks for reuse, so repeated builds do not pay the
// kernel's page faults for fresh memory each time (a quarter of a 125K-triangle build with
// malloc, measured with perf).
#pragma once

#include <cstddef>
#include <utility>

#include "hlbvh/errors.hpp"
#include "hlbvh/output_allocator.hpp"

namespace hlbvh::cpu {

/// Bytes held now and at most, over one build.
struct MemoryCounter {
  std::size_t current = 0;
  std::size_t peak = 0;
  void add(std::size_t b) {
    current += b;
    if (current > peak) peak = current;
  }
  void sub(std::size_t b) { current -= b; }
};

/// An uninitialised array of trivially copyable T (the pipeline writes before it reads).
template <class T>
class Buffer {
 public:
  Buffer() = default;
  Buffer(std::size_t n, MemoryCounter* counter) : n_(n), counter_(counter) {
    if (n == 0) return;
    if (n > static_cast<std::size_t>(-1) / sizeof(T)) throw OutOfMemory("allocation size overflows");
    p_ = static_cast<T*>(hlbvh::detail::pooled_allocate(n * sizeof(T)));
    counter_->add(n * sizeof(T));
  }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept { swap(o); }
  Buffer& operator=(Buffer&& o) noexcept {
    Buffer tmp(std::move(o));
    swap(tmp);
    return *this;
  }
  ~Buffer() { reset(); }

  void reset() {
    if (p_) {
      hlbvh::detail::pooled_free(p_);
      counter_->sub(n_ * sizeof(T));
    }
    p_ = nullptr;
    n_ = 0;
  }
  void swap(Buffer& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(n_, o.n_);
    std::swap(counter_, o.counter_);
  }
  [[nodiscard]] T* data() const { return p_; }
  [[nodiscard]] std::size_t size() const { return n_; }

 private:
  T* p_ = nullptr;
  std::size_t n_ = 0;
  MemoryCounter* counter_ = nullptr;
};

}  // namespace hlbvh::cpu
