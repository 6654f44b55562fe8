// Wall-clock timing and the median the benchmark reports.
#pragma once

#include <algorithm>
#include <chrono>
#include <vector>

namespace hlbvh::bench {

using Clock = std::chrono::steady_clock;

inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// The lower middle for an even count, so the median is always a value that was measured.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[(v.size() - 1) / 2];
}

}  // namespace hlbvh::bench
