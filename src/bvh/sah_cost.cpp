// SAH cost of a finished tree, the quality figure reported for every build.
#include <cstddef>

#include "hlbvh/bvh.hpp"

namespace hlbvh {

namespace {

// Half the surface area; the cost only uses ratios, so the factor 2 cancels. Extents are taken
// in double: hi - lo of floats near 3e38 overflows float but not double, and so do the products.
double half_area(const Node& n) {
  const double dx = static_cast<double>(n.hi[0]) - static_cast<double>(n.lo[0]);
  const double dy = static_cast<double>(n.hi[1]) - static_cast<double>(n.lo[1]);
  const double dz = static_cast<double>(n.hi[2]) - static_cast<double>(n.lo[2]);
  return dx * dy + dy * dz + dz * dx;
}

}  // namespace

double sah_cost(const Bvh& bvh) {
  if (bvh.nodes.empty()) return 0.0;
  // Every node of a valid tree is reachable from the root, so a linear pass sees each once.
  const double root_area = half_area(bvh.nodes[0]);
  // A root of zero area (every primitive on one point or one line) has no meaningful ratio: then
  // every node counts with ratio 1, so the cost is inner nodes + sum of leaf sizes, still finite
  // and still lower for shallower trees.
  const bool flat_root = !(root_area > 0.0);
  double cost = 0.0;
  for (const Node& n : bvh.nodes) {
    const double ratio = flat_root ? 1.0 : half_area(n) / root_area;
    cost += is_leaf(n) ? static_cast<double>(leaf_count(n)) * ratio : ratio;
  }
  return cost;
}

}  // namespace hlbvh
