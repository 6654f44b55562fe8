// Presets and the checking of option values.
#include "hlbvh/options.hpp"

#include <cmath>
#include <string>

#include "hlbvh/errors.hpp"

namespace hlbvh {

Options preset_options(Preset preset) {
  Options o;
  switch (preset) {
    case Preset::fast:
      o.cluster_bits = 15;
      o.extra_cluster_bits = 0;  // large clusters on purpose: the fewest top-level items
      o.size_bits = 2;  // without size classes: SAH 1.23x the sweep on samurai, 1.14x on cocoa (change 58)
      o.sah_bins = 8;
      break;
    case Preset::balanced:
      break;
    case Preset::quality:
      o.morton_bits = 63;
      o.cluster_bits = 21;
      o.extra_cluster_bits = 0;  // with merging at the bottom, finer cells measured worse on cocoa (change 59)
      o.size_bits = 1;           // 0.5-2% lower SAH on four of the five shared meshes (change 58)
      o.bottom_merge_size = 32;  // 32 bins measured worse SAH on fg_hawaii and cocoa (change 57)
      break;
  }
  return o;
}

Preset parse_preset(const std::string& name) {
  if (name == "fast") return Preset::fast;
  if (name == "balanced") return Preset::balanced;
  if (name == "quality") return Preset::quality;
  throw InvalidOption("unknown preset '" + name + "' (expected fast, balanced or quality)");
}

namespace {
void require(bool ok, const std::string& what) {
  if (!ok) throw InvalidOption(what);
}
}  // namespace

void check_options(const Options& o) {
  require(o.morton_bits == 30 || o.morton_bits == 63,
          "morton_bits must be 30 or 63, got " + std::to_string(o.morton_bits));
  require(o.cluster_bits >= 0 && o.cluster_bits <= o.morton_bits,
          "cluster_bits must be between 0 and morton_bits (" + std::to_string(o.morton_bits) +
              "), got " + std::to_string(o.cluster_bits));
  require(o.extra_cluster_bits >= 0 && o.extra_cluster_bits <= 4,
          "extra_cluster_bits must be between 0 and 4, got " + std::to_string(o.extra_cluster_bits));
  require(o.size_bits >= 0 && o.size_bits <= 3, "size_bits must be between 0 and 3, got " + std::to_string(o.size_bits));
  require(o.sah_bins >= 2 && o.sah_bins <= 64,
          "sah_bins must be between 2 and 64, got " + std::to_string(o.sah_bins));
  require(o.bottom_merge_size == 0 || (o.bottom_merge_size >= 2 && o.bottom_merge_size <= 32),
          "bottom_merge_size must be 0 (off) or between 2 and 32, got " + std::to_string(o.bottom_merge_size));
  require(o.max_leaf_size >= 1 && o.max_leaf_size <= 1024,
          "max_leaf_size must be between 1 and 1024, got " + std::to_string(o.max_leaf_size));
  require(std::isfinite(o.traversal_cost) && o.traversal_cost > 0,
          "traversal_cost must be a positive finite number");
  require(std::isfinite(o.intersection_cost) && o.intersection_cost > 0,
          "intersection_cost must be a positive finite number");
  require(o.threads >= 0 && o.threads <= kMaxThreads, "threads must be between 0 (all cores) and " +
                                                          std::to_string(kMaxThreads) + ", got " +
                                                          std::to_string(o.threads));
}

}  // namespace hlbvh
