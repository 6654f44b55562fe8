// The reference builder: serial top-down SAH with a full sweep over every split position of the
// centroid-sorted primitives along each axis. Slow but simple; it is the quality yardstick the
// HLBVH is measured against, so clarity wins over speed here.
//
// Steps: gather the valid primitives' boxes; presort them by centroid along x, y and z; then,
// from an explicit stack of ranges, sweep each range, make a leaf or split it, and partition the
// three sorted lists stably so each child's range stays sorted. Nodes come out in depth-first
// preorder directly, and the leaves' ranges are prim_order's slots.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "hlbvh/build.hpp"
#include "hlbvh/errors.hpp"

namespace hlbvh {
namespace {

using std::to_string;

struct Box {
  float lo[3] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                 std::numeric_limits<float>::infinity()};
  float hi[3] = {-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                 -std::numeric_limits<float>::infinity()};

  void grow(const Box& b) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = b.lo[k] < lo[k] ? b.lo[k] : lo[k];
      hi[k] = b.hi[k] > hi[k] ? b.hi[k] : hi[k];
    }
  }

  // Half the surface area, in double: extents of floats up to 3.4e38 and down to 1e-38 neither
  // overflow nor underflow when squared. The factor 2 cancels out of every cost comparison.
  [[nodiscard]] double half_area() const {
    const double dx = double(hi[0]) - double(lo[0]);
    const double dy = double(hi[1]) - double(lo[1]);
    const double dz = double(hi[2]) - double(lo[2]);
    return dx * dy + dy * dz + dz * dx;
  }
};

// The valid primitives, compacted: box[i] is the box of input primitive id[i].
struct Prims {
  std::vector<Box> box;
  std::vector<std::uint32_t> id;
  std::size_t excluded = 0;
};

// prim_order stores input indices in 32 bits, and node indices must stay below 2^31.
void check_count(std::size_t input, std::size_t valid) {
  if (input > std::numeric_limits<std::uint32_t>::max() || valid > (std::size_t{1} << 30)) {
    throw InvalidInput("too many primitives (" + to_string(input) + "); at most 2^30 can be built");
  }
}

bool finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

Prims gather(const TriangleMeshView& mesh) {
  if (mesh.num_vertices > 0 && mesh.vertices == nullptr) {
    throw InvalidInput("mesh: vertices is null but num_vertices is " + to_string(mesh.num_vertices));
  }
  if (mesh.indices == nullptr && mesh.num_vertices % 3 != 0) {
    throw InvalidInput("triangle soup: num_vertices (" + to_string(mesh.num_vertices) +
                       ") is not a multiple of 3");
  }
  const std::size_t n = mesh.triangle_count();
  Prims prims;
  prims.box.reserve(n);
  prims.id.reserve(n);
  for (std::size_t t = 0; t < n; ++t) {
    const float* v[3];
    for (int j = 0; j < 3; ++j) {
      std::size_t index = 3 * t + j;
      if (mesh.indices) {
        index = mesh.indices[3 * t + j];
        if (index >= mesh.num_vertices) {
          throw InvalidInput("triangle " + to_string(t) + ": vertex index " + to_string(index) +
                             " out of range (mesh has " + to_string(mesh.num_vertices) + " vertices)");
        }
      }
      v[j] = mesh.vertices + 3 * index;
    }
    if (!finite3(v[0]) || !finite3(v[1]) || !finite3(v[2])) {
      ++prims.excluded;
      continue;
    }
    Box b;
    for (const float* p : v) b.grow({{p[0], p[1], p[2]}, {p[0], p[1], p[2]}});
    prims.box.push_back(b);
    prims.id.push_back(static_cast<std::uint32_t>(t));
  }
  check_count(n, prims.id.size());
  return prims;
}

Prims gather(const BoxesView& boxes) {
  if (boxes.count > 0 && (boxes.lo == nullptr || boxes.hi == nullptr)) {
    throw InvalidInput("boxes: lo or hi is null but count is " + to_string(boxes.count));
  }
  Prims prims;
  prims.box.reserve(boxes.count);
  prims.id.reserve(boxes.count);
  for (std::size_t i = 0; i < boxes.count; ++i) {
    const float* lo = boxes.lo + 3 * i;
    const float* hi = boxes.hi + 3 * i;
    const bool ok = finite3(lo) && finite3(hi) && lo[0] <= hi[0] && lo[1] <= hi[1] && lo[2] <= hi[2];
    if (!ok) {
      ++prims.excluded;
      continue;
    }
    prims.box.push_back({{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}});
    prims.id.push_back(static_cast<std::uint32_t>(i));
  }
  check_count(boxes.count, prims.id.size());
  return prims;
}

// A split of a range: the first `left` primitives of the list sorted along `axis` go left.
struct Split {
  double cost = std::numeric_limits<double>::infinity();
  int axis = 0;
  std::uint32_t left = 0;
};

class SweepBuilder {
 public:
  SweepBuilder(const Prims& prims, const Options& options)
      : box_(prims.box), options_(options), m_(static_cast<std::uint32_t>(prims.box.size())) {}

  void build(Bvh& bvh);
  [[nodiscard]] std::size_t working_bytes() const;
  // The compact primitive in slot s of the final x-sorted list, once build() is done.
  [[nodiscard]] std::uint32_t slot(std::size_t s) const { return order_[0][s]; }

 private:
  void presort();
  [[nodiscard]] Box range_box(std::uint32_t begin, std::uint32_t end) const;
  [[nodiscard]] Split best_split(std::uint32_t begin, std::uint32_t end, double node_area);
  void partition(std::uint32_t begin, std::uint32_t end, const Split& split);

  const std::vector<Box>& box_;
  const Options& options_;
  std::uint32_t m_;
  std::vector<std::uint32_t> order_[3];  // compact primitive ids sorted by centroid, per axis
  std::vector<double> cost_[3];          // sweep scratch: right areas, then split costs
  std::vector<std::uint8_t> goes_left_;  // partition flags, by compact id
  std::vector<std::uint32_t> scratch_;   // partition buffer for the right side
};

// Ties broken by primitive index, so the order (and the tree) is deterministic.
void SweepBuilder::presort() {
  std::vector<std::pair<float, std::uint32_t>> keyed(m_);
  for (int axis = 0; axis < 3; ++axis) {
    for (std::uint32_t i = 0; i < m_; ++i) {
      // Written as two halves so centroids of boxes near the float range do not overflow.
      keyed[i] = {box_[i].lo[axis] * 0.5f + box_[i].hi[axis] * 0.5f, i};
    }
    std::sort(keyed.begin(), keyed.end());
    order_[axis].resize(m_);
    for (std::uint32_t i = 0; i < m_; ++i) order_[axis][i] = keyed[i].second;
  }
}

Box SweepBuilder::range_box(std::uint32_t begin, std::uint32_t end) const {
  Box b;
  for (std::uint32_t i = begin; i < end; ++i) b.grow(box_[order_[0][i]]);
  return b;
}

// Costs every split position of the range along each axis, then picks among those within a
// relative 1e-9 of the cheapest the most balanced one (first by axis, then position). The
// tolerance matters: for many equal primitives every split costs the same up to rounding, and
// taking the rounding winner would give a chain-like tree and a quadratic build.
Split SweepBuilder::best_split(std::uint32_t begin, std::uint32_t end, double node_area) {
  const std::uint32_t n = end - begin;
  const double ct = options_.traversal_cost;
  const double ci = options_.intersection_cost;
  double cheapest = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    const std::uint32_t* ord = order_[axis].data() + begin;
    double* cost = cost_[axis].data() + begin;  // cost[i]: split with i primitives on the left
    Box right;
    for (std::uint32_t i = n - 1; i >= 1; --i) {
      right.grow(box_[ord[i]]);
      cost[i] = right.half_area();
    }
    Box left;
    for (std::uint32_t i = 1; i < n; ++i) {
      left.grow(box_[ord[i - 1]]);
      cost[i] = ct * node_area + ci * (double(i) * left.half_area() + double(n - i) * cost[i]);
      cheapest = std::min(cheapest, cost[i]);
    }
  }
  const double limit = cheapest + cheapest * 1e-9;
  Split best;
  std::uint32_t best_imbalance = std::numeric_limits<std::uint32_t>::max();
  for (int axis = 0; axis < 3; ++axis) {
    const double* cost = cost_[axis].data() + begin;
    for (std::uint32_t i = 1; i < n; ++i) {
      const std::uint32_t imbalance = i < n - i ? n - 2 * i : 2 * i - n;
      if (cost[i] <= limit && imbalance < best_imbalance) {
        best = {cost[i], axis, i};
        best_imbalance = imbalance;
      }
    }
  }
  // The leaf test compares against the cheapest split, not the balanced pick.
  best.cost = cheapest;
  return best;
}

// Stable partition of the two lists not split on, so each child's lists stay sorted.
void SweepBuilder::partition(std::uint32_t begin, std::uint32_t end, const Split& split) {
  const std::uint32_t mid = begin + split.left;
  const std::uint32_t* chosen = order_[split.axis].data();
  for (std::uint32_t i = begin; i < mid; ++i) goes_left_[chosen[i]] = 1;
  for (int axis = 0; axis < 3; ++axis) {
    if (axis == split.axis) continue;
    std::uint32_t* ord = order_[axis].data();
    std::uint32_t l = begin;
    std::uint32_t r = 0;
    for (std::uint32_t i = begin; i < end; ++i) {
      const std::uint32_t p = ord[i];
      if (goes_left_[p]) {
        ord[l++] = p;
      } else {
        scratch_[r++] = p;
      }
    }
    std::copy(scratch_.begin(), scratch_.begin() + r, ord + l);
  }
  for (std::uint32_t i = begin; i < mid; ++i) goes_left_[chosen[i]] = 0;
}

void SweepBuilder::build(Bvh& bvh) {
  if (m_ == 0) return;
  presort();
  for (auto& c : cost_) c.resize(m_);
  goes_left_.assign(m_, 0);
  scratch_.resize(m_);

  // A range still to be emitted. The left child is always popped right after its parent, so it
  // gets index parent + 1; a right child patches its index into the parent when it is popped.
  constexpr std::uint32_t kNoParent = 0xffffffffu;
  struct Task {
    std::uint32_t begin, end, parent;
  };
  std::vector<Task> stack{{0, m_, kNoParent}};
  const double ci = options_.intersection_cost;
  const auto max_leaf = static_cast<std::uint32_t>(options_.max_leaf_size);
  while (!stack.empty()) {
    const Task task = stack.back();
    stack.pop_back();
    const auto index = static_cast<std::uint32_t>(bvh.nodes.size());
    if (task.parent != kNoParent) bvh.nodes[task.parent].b = index;

    const Box box = range_box(task.begin, task.end);
    Node node{{box.lo[0], box.lo[1], box.lo[2]}, {box.hi[0], box.hi[1], box.hi[2]}, 0, 0};
    const std::uint32_t n = task.end - task.begin;
    bool leaf = n == 1;
    Split split;
    if (!leaf) {
      const double area = box.half_area();
      split = best_split(task.begin, task.end, area);
      leaf = n <= max_leaf && ci * double(n) * area <= split.cost;
    }
    if (leaf) {
      node.a = task.begin;  // ranges are visited left to right, so they are the leaf slots
      node.b = kLeafFlag | n;
      bvh.nodes.push_back(node);
      continue;
    }
    partition(task.begin, task.end, split);
    node.a = index + 1;
    bvh.nodes.push_back(node);
    const std::uint32_t mid = task.begin + split.left;
    stack.push_back({mid, task.end, index});
    stack.push_back({task.begin, mid, kNoParent});
  }
}

std::size_t SweepBuilder::working_bytes() const {
  std::size_t bytes = box_.capacity() * sizeof(Box) + goes_left_.capacity() +
                      scratch_.capacity() * sizeof(std::uint32_t);
  for (int axis = 0; axis < 3; ++axis) {
    bytes += order_[axis].capacity() * sizeof(std::uint32_t) + cost_[axis].capacity() * sizeof(double);
  }
  return bytes;
}

template <class View>
Bvh sweep(const View& input, std::size_t input_count, const Options& options) {
  check_options(options);
  const auto start = std::chrono::steady_clock::now();

  const Prims prims = gather(input);
  Bvh bvh;
  bvh.max_leaf_size = static_cast<std::uint32_t>(options.max_leaf_size);
  bvh.input_primitives = input_count;
  SweepBuilder builder(prims, options);
  builder.build(bvh);
  // The leaves tile the final x-sorted list, whatever axis each split used.
  bvh.prim_order.resize(bvh.nodes.empty() ? 0 : prims.id.size());  // every slot written below
  for (std::size_t s = 0; s < bvh.prim_order.size(); ++s) bvh.prim_order[s] = prims.id[builder.slot(s)];

  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  BuildStats& st = bvh.stats;
  st.input_primitives = input_count;
  st.excluded = prims.excluded;
  st.stages_ms = {{"sweep", ms}};
  st.build_ms = ms;
  st.builder = "sweep";
  st.backend = "cpu";
  st.peak_bytes = builder.working_bytes() + prims.id.capacity() * sizeof(std::uint32_t) +
                  bvh.nodes.capacity() * sizeof(Node) + bvh.prim_order.capacity() * sizeof(std::uint32_t);
  return bvh;
}

}  // namespace

Bvh build_sweep(const TriangleMeshView& mesh, const Options& options) {
  return sweep(mesh, mesh.triangle_count(), options);
}

Bvh build_sweep_boxes(const BoxesView& boxes, const Options& options) {
  return sweep(boxes, boxes.count, options);
}

}  // namespace hlbvh
