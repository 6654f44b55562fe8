// The invariants of the output contract, checked against the input the tree was built from.
#pragma once

#include <string>

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"

namespace hlbvh {

struct ValidationResult {
  bool ok = true;
  std::string message;  ///< the first violation found, empty when ok
  explicit operator bool() const { return ok; }
};

/// Checks: node indices in range, depth-first order with the root at 0 and no cycles or sharing;
/// every valid input primitive exactly once in `prim_order` and no invalid one; leaves tile
/// `prim_order` in depth-first order with 1..max_leaf_size primitives; every child box inside its
/// parent; every leaf box holding its primitives' boxes.
[[nodiscard]] ValidationResult validate(const Bvh& bvh, const TriangleMeshView& mesh);
[[nodiscard]] ValidationResult validate(const Bvh& bvh, const BoxesView& boxes);

}  // namespace hlbvh
