// What one work-queue task pushes to the next queue: at most K new tasks.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

namespace hlbvh::core {

template <class T, int K>
struct Emit {
  T items[K];
  std::uint32_t count = 0;
  HLBVH_HD void push(const T& t) { items[count++] = t; }
};

}  // namespace hlbvh::core
