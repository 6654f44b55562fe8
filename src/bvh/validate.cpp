// Checks a BVH against the output contract and the input it was built from. The first violation
// found is reported, naming the node, slot or primitive. Iterative throughout: a hostile tree may
// be 100k levels deep. One pass over the input and one over the tree, so O(nodes + primitives).
#include "hlbvh/validate.hpp"

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace hlbvh {
namespace {

using std::to_string;

struct Box {
  float lo[3];
  float hi[3];
};

ValidationResult fail(std::string message) { return {false, std::move(message)}; }

bool all_finite(const float* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

// Exact float compare; a NaN on either side is "not inside".
bool inside(const Box& inner, const Box& outer) {
  for (int k = 0; k < 3; ++k) {
    if (!(outer.lo[k] <= inner.lo[k] && inner.hi[k] <= outer.hi[k])) return false;
  }
  return true;
}

Box node_box(const Node& n) { return {{n.lo[0], n.lo[1], n.lo[2]}, {n.hi[0], n.hi[1], n.hi[2]}}; }

bool has_nan(const Node& n) {
  for (int k = 0; k < 3; ++k) {
    if (std::isnan(n.lo[k]) || std::isnan(n.hi[k])) return true;
  }
  return false;
}

// Triangles as primitives: the input checks, validity and the box of each one.
class Triangles {
 public:
  explicit Triangles(const TriangleMeshView& mesh) : m_(mesh) {}

  [[nodiscard]] std::size_t count() const { return m_.triangle_count(); }

  // Empty when the mesh itself is well formed (sizes, pointers, indices in range).
  [[nodiscard]] std::string input_error() const {
    if (m_.num_vertices > 0 && m_.vertices == nullptr) {
      return "mesh: vertices is null but num_vertices is " + to_string(m_.num_vertices);
    }
    if (m_.indices == nullptr) {
      if (m_.num_vertices % 3 != 0) {
        return "triangle soup: num_vertices (" + to_string(m_.num_vertices) +
               ") is not a multiple of 3";
      }
      return {};
    }
    for (std::size_t t = 0; t < m_.num_triangles; ++t) {
      for (int j = 0; j < 3; ++j) {
        const std::uint32_t v = m_.indices[3 * t + j];
        if (v >= m_.num_vertices) {
          return "triangle " + to_string(t) + ": vertex index " + to_string(v) +
                 " out of range (mesh has " + to_string(m_.num_vertices) + " vertices)";
        }
      }
    }
    return {};
  }

  // Valid when all nine coordinates are finite. Assumes input_error() is empty.
  [[nodiscard]] bool valid(std::size_t t) const {
    for (int j = 0; j < 3; ++j) {
      if (!all_finite(vertex(t, j), 3)) return false;
    }
    return true;
  }

  [[nodiscard]] Box box(std::size_t t) const {
    Box b{};
    const float* v0 = vertex(t, 0);
    for (int k = 0; k < 3; ++k) b.lo[k] = b.hi[k] = v0[k];
    for (int j = 1; j < 3; ++j) {
      const float* v = vertex(t, j);
      for (int k = 0; k < 3; ++k) {
        b.lo[k] = v[k] < b.lo[k] ? v[k] : b.lo[k];
        b.hi[k] = v[k] > b.hi[k] ? v[k] : b.hi[k];
      }
    }
    return b;
  }

 private:
  [[nodiscard]] const float* vertex(std::size_t t, int j) const {
    const std::size_t v = m_.indices ? m_.indices[3 * t + j] : 3 * t + j;
    return m_.vertices + 3 * v;
  }

  TriangleMeshView m_;
};

// Boxes as primitives.
class Boxes {
 public:
  explicit Boxes(const BoxesView& boxes) : b_(boxes) {}

  [[nodiscard]] std::size_t count() const { return b_.count; }

  [[nodiscard]] std::string input_error() const {
    if (b_.count > 0 && (b_.lo == nullptr || b_.hi == nullptr)) {
      return "boxes: lo or hi is null but count is " + to_string(b_.count);
    }
    return {};
  }

  // Valid when all six coordinates are finite and lo <= hi on every axis.
  [[nodiscard]] bool valid(std::size_t i) const {
    const float* lo = b_.lo + 3 * i;
    const float* hi = b_.hi + 3 * i;
    if (!all_finite(lo, 3) || !all_finite(hi, 3)) return false;
    return lo[0] <= hi[0] && lo[1] <= hi[1] && lo[2] <= hi[2];
  }

  [[nodiscard]] Box box(std::size_t i) const {
    const float* lo = b_.lo + 3 * i;
    const float* hi = b_.hi + 3 * i;
    return {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
  }

 private:
  BoxesView b_;
};

// Per-primitive state while walking the tree.
enum : std::uint8_t { kInvalid = 0, kValid = 1, kSeen = 2 };

// Checks one leaf's slots: in range, valid, not seen before, inside the leaf box.
template <class Prims>
std::string check_leaf(const Bvh& bvh, const Prims& prims, std::uint32_t index,
                       std::vector<std::uint8_t>& state, std::size_t& next_slot) {
  const Node& leaf = bvh.nodes[index];
  const std::uint32_t count = leaf_count(leaf);
  const std::uint32_t first = leaf_first(leaf);
  // Messages are built only on failure: this runs once per leaf of trees with millions of them.
  const auto name = [&] { return "leaf " + to_string(index); };
  if (count == 0) return name() + " holds no primitive";
  if (count > bvh.max_leaf_size) {
    return name() + " holds " + to_string(count) + " primitives, over max_leaf_size " +
           to_string(bvh.max_leaf_size);
  }
  if (first != next_slot) {
    return name() + " starts at slot " + to_string(first) + ", expected " + to_string(next_slot) +
           " (leaves must tile prim_order in depth-first order without gaps)";
  }
  if (std::uint64_t{first} + count > bvh.prim_order.size()) {
    return name() + ": slots [" + to_string(first) + ", " + to_string(std::uint64_t{first} + count) +
           ") run past the end of prim_order (size " + to_string(bvh.prim_order.size()) + ")";
  }
  const Box box = node_box(leaf);
  for (std::size_t s = first; s < first + std::size_t{count}; ++s) {
    const std::uint32_t p = bvh.prim_order[s];
    const auto where = [&] { return " (slot " + to_string(s) + ", " + name() + ")"; };
    if (p >= state.size()) {
      return "primitive " + to_string(p) + where() + " is out of range (input has " +
             to_string(state.size()) + " primitives)";
    }
    if (state[p] == kInvalid) {
      return "primitive " + to_string(p) + where() + " is invalid (NaN/Inf or inverted) and must be excluded";
    }
    if (state[p] == kSeen) return "primitive " + to_string(p) + " appears twice" + where();
    state[p] = kSeen;
    if (!inside(prims.box(p), box)) return name() + " box does not hold primitive " + to_string(p);
  }
  next_slot += count;
  return {};
}

// Checks an inner node's child indices (the boxes are checked when the children are visited).
std::string check_inner(const Bvh& bvh, std::uint32_t index) {
  const Node& n = bvh.nodes[index];
  const std::size_t size = bvh.nodes.size();
  const std::uint32_t l = left_child(n);
  const std::uint32_t r = right_child(n);
  const auto name = [&] { return "node " + to_string(index); };
  if (l >= size) return name() + ": left child " + to_string(l) + " out of range (" + to_string(size) + " nodes)";
  if (r >= size) return name() + ": right child " + to_string(r) + " out of range (" + to_string(size) + " nodes)";
  if (r <= index) return name() + ": right child " + to_string(r) + " is not after the node";
  if (l != index + 1) {
    return name() + ": left child " + to_string(l) + " is not the next node (depth-first preorder needs " +
           to_string(index + 1) + ")";
  }
  if (r == l) return name() + ": both children are node " + to_string(l);
  return {};
}

// Depth-first walk with an explicit stack. The k-th node visited must have index k; since the
// visited nodes are then exactly 0..k-1, a smaller index means a node reached twice (cycle or
// sharing) and a larger one a numbering that is not preorder.
template <class Prims>
ValidationResult walk(const Bvh& bvh, const Prims& prims, std::vector<std::uint8_t>& state) {
  constexpr std::uint32_t kNoParent = 0xffffffffu;
  struct Visit {
    std::uint32_t node;
    std::uint32_t parent;
  };
  std::vector<Visit> stack{{0, kNoParent}};
  std::uint32_t visited = 0;
  std::size_t next_slot = 0;
  while (!stack.empty()) {
    const Visit v = stack.back();
    stack.pop_back();
    const auto name = [&] { return "node " + to_string(v.node); };
    if (v.node < visited) return fail(name() + " is reached twice (a cycle or a shared child)");
    if (v.node > visited) {
      return fail(name() + " is reached where node " + to_string(visited) +
                  " was expected (not depth-first preorder)");
    }
    ++visited;
    const Node& n = bvh.nodes[v.node];
    if (has_nan(n)) return fail(name() + ": box has a NaN");
    if (v.parent != kNoParent && !inside(node_box(n), node_box(bvh.nodes[v.parent]))) {
      return fail(name() + ": box is not inside its parent node " + to_string(v.parent));
    }
    if (is_leaf(n)) {
      if (auto e = check_leaf(bvh, prims, v.node, state, next_slot); !e.empty()) return fail(e);
    } else {
      if (auto e = check_inner(bvh, v.node); !e.empty()) return fail(e);
      stack.push_back({right_child(n), v.node});
      stack.push_back({left_child(n), v.node});
    }
  }
  if (visited != bvh.nodes.size()) {
    return fail("node " + to_string(visited) + " is unreachable from the root (" +
                to_string(bvh.nodes.size()) + " nodes, the walk reached " + to_string(visited) + ")");
  }
  if (next_slot != bvh.prim_order.size()) {
    return fail("prim_order has " + to_string(bvh.prim_order.size()) + " slots but the leaves cover " +
                to_string(next_slot));
  }
  for (std::size_t p = 0; p < state.size(); ++p) {
    if (state[p] == kValid) return fail("primitive " + to_string(p) + " is valid but missing from prim_order");
  }
  return {};
}

template <class Prims>
ValidationResult validate_with(const Bvh& bvh, const Prims& prims) {
  const std::size_t n = prims.count();
  if (bvh.input_primitives != n) {
    return fail("bvh.input_primitives is " + to_string(bvh.input_primitives) + " but the input has " +
                to_string(n) + " primitives");
  }
  if (auto e = prims.input_error(); !e.empty()) return fail(e);

  std::vector<std::uint8_t> state(n);
  std::size_t valid = 0;
  std::size_t first_valid = n;
  for (std::size_t p = 0; p < n; ++p) {
    if (prims.valid(p)) {
      state[p] = kValid;
      if (valid++ == 0) first_valid = p;
    }
  }

  if (bvh.nodes.empty()) {
    if (valid > 0) {
      return fail("the tree is empty but " + to_string(valid) + " primitives are valid (first: primitive " +
                  to_string(first_valid) + ")");
    }
    if (!bvh.prim_order.empty()) {
      return fail("the tree is empty but prim_order has " + to_string(bvh.prim_order.size()) + " entries");
    }
    return {};
  }
  if (valid == 0) {
    return fail("the tree has " + to_string(bvh.nodes.size()) + " nodes but no input primitive is valid");
  }
  if (bvh.nodes.size() > 0x80000000u) {
    return fail("the tree has " + to_string(bvh.nodes.size()) + " nodes, more than node indices can address");
  }
  return walk(bvh, prims, state);
}

}  // namespace

ValidationResult validate(const Bvh& bvh, const TriangleMeshView& mesh) {
  return validate_with(bvh, Triangles(mesh));
}

ValidationResult validate(const Bvh& bvh, const BoxesView& boxes) {
  return validate_with(bvh, Boxes(boxes));
}

}  // namespace hlbvh
