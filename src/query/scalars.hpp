// Float helpers of the query code with one spelling on host and device.
#pragma once

#include <cstdint>
#include <limits>

#include "hlbvh/config.hpp"

namespace hlbvh::query {

/// "No primitive" (equals the public kNoPrim).
inline constexpr std::uint32_t kNone = 0xffffffffu;

HLBVH_HD inline float abs_f(float x) { return x < 0.0f ? -x : x; }
HLBVH_HD inline bool finite_d(double x) { return (x - x) == 0.0; }  // core::is_finite for doubles
// constexpr, so nvcc (--expt-relaxed-constexpr) takes them in device code.
HLBVH_HD inline float inf_f() { return std::numeric_limits<float>::infinity(); }
HLBVH_HD inline float nan_f() { return std::numeric_limits<float>::quiet_NaN(); }

}  // namespace hlbvh::query
