// The small top-level task's clustering (pipeline/top_small.hpp) as it is defined, without its
// shortcuts: every pass, each item scans the items within the radius on either side in
// increasing position and keeps the first at the smallest distance; mutual pairs merge at the
// lower position, in order, and the rest keep their order. Header-only.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/aabb.hpp"

namespace hlbvh::test {

struct ClusterItem {
  core::Aabb box;
  std::uint32_t ref;  // what the item names: a cluster's root, or a node made by a merge
};

/// Builds the tree over `items` (in order) and returns the reference of its root. The n-th merge
/// makes node id0 + n: its children go to children[2 * (id0 + n)] and [... + 1], its box to
/// boxes[n].
inline std::uint32_t reference_ploc(std::vector<ClusterItem> items, std::uint32_t radius, core::AreaScale s,
                                    std::uint32_t id0, std::vector<std::uint32_t>& children,
                                    std::vector<core::Aabb>& boxes) {
  auto distance = [&](const core::Aabb& a, const core::Aabb& b) {
    return core::half_area(core::merge(a, b), s) - (0.5f * core::half_area(a, s) + 0.5f * core::half_area(b, s));
  };
  std::uint32_t made = 0;
  while (items.size() > 1) {
    const auto n = static_cast<std::uint32_t>(items.size());
    std::vector<std::uint32_t> nearest(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t lo = i > radius ? i - radius : 0u;
      const std::uint32_t hi = i + radius < n ? i + radius : n - 1;
      bool found = false;
      float best = 0.0f;
      for (std::uint32_t j = lo; j <= hi; ++j) {
        if (j == i) continue;
        const float d = distance(items[i].box, items[j].box);
        if (!found || d < best) {
          found = true;
          best = d;
          nearest[i] = j;
        }
      }
    }
    std::vector<ClusterItem> next;
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t j = nearest[i];
      if (nearest[j] != i) {
        next.push_back(items[i]);
      } else if (i < j) {
        const std::uint32_t id = id0 + made++;
        children[2 * id] = items[i].ref;
        children[2 * id + 1] = items[j].ref;
        boxes[id - id0] = core::merge(items[i].box, items[j].box);
        next.push_back({boxes[id - id0], id});
      }
    }
    items = std::move(next);
  }
  return items[0].ref;
}

}  // namespace hlbvh::test
