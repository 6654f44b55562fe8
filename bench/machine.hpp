// The machine the numbers come from.
#pragma once

#include <string>

namespace hlbvh::bench {

/// Hardware threads the OS reports (std::thread::hardware_concurrency).
[[nodiscard]] unsigned hardware_threads();

/// The first "model name" of /proc/cpuinfo, or "unknown CPU".
[[nodiscard]] std::string cpu_model();

/// The 1, 5 and 15 minute load averages of /proc/loadavg ("?" when unreadable): other work on
/// the machine shows here, and it makes timings noisy.
[[nodiscard]] std::string load_average();

}  // namespace hlbvh::bench
