// validate(): passes on good trees, and reports each kind of corruption, naming what is wrong.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "hlbvh/hlbvh.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

using test::Scene;

// A violation whose message mentions `what`.
void expect_violation(const ValidationResult& r, const std::string& what) {
  EXPECT_FALSE(r.ok) << "expected a violation mentioning '" << what << "'";
  EXPECT_FALSE(r.message.empty());
  EXPECT_NE(r.message.find(what), std::string::npos) << "message: " << r.message;
}

// The first node (in index order) satisfying pred; fails the test when there is none.
template <class Pred>
std::uint32_t find_node(const Bvh& bvh, Pred pred) {
  for (std::uint32_t i = 0; i < bvh.nodes.size(); ++i) {
    if (pred(bvh.nodes[i])) return i;
  }
  ADD_FAILURE() << "no such node";
  return 0;
}

class ValidateCorruption : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = test::uniform_scene(400, 7);
    Options o;
    o.max_leaf_size = 4;
    bvh_ = build_sweep(scene_.view(), o);
    ASSERT_TRUE(validate(bvh_, scene_.view()).ok) << validate(bvh_, scene_.view()).message;
    ASSERT_FALSE(is_leaf(bvh_.nodes[1]));
  }
  [[nodiscard]] ValidationResult check() const { return validate(bvh_, scene_.view()); }

  Scene scene_;
  Bvh bvh_;
};

TEST(Validate, PassesOnSweepTreesOfSmallScenes) {
  for (const Scene& s : {test::uniform_scene(1, 1), test::uniform_scene(2, 1), test::clustered_scene(100, 2),
                         test::nan_scene(100, 3), test::grid_scene(5, 4, 4), test::one_point_scene(50, 5)}) {
    const ValidationResult r = validate(build_sweep(s.view()), s.view());
    EXPECT_TRUE(r.ok) << s.name << ": " << r.message;
    EXPECT_TRUE(r.message.empty());
  }
}

TEST(Validate, EmptyTreeOfEmptyOrAllInvalidInput) {
  const Scene empty = test::uniform_scene(0, 1);
  EXPECT_TRUE(validate(build_sweep(empty.view()), empty.view()).ok);
  Scene bad = test::uniform_scene(3, 1);
  for (float& v : bad.vertices) v = std::numeric_limits<float>::quiet_NaN();
  const Bvh bvh = build_sweep(bad.view());
  EXPECT_TRUE(bvh.empty());
  EXPECT_TRUE(validate(bvh, bad.view()).ok);
}

TEST(Validate, PassesOnBoxes) {
  const test::BoxSet boxes = test::boxes_of(test::nan_scene(300, 9), /*invert=*/true);
  const ValidationResult r = validate(build_sweep_boxes(boxes.view()), boxes.view());
  EXPECT_TRUE(r.ok) << r.message;
}

TEST_F(ValidateCorruption, WrongInputCount) {
  bvh_.input_primitives += 1;
  expect_violation(check(), "input_primitives");
}

TEST_F(ValidateCorruption, ChildOutOfRange) {
  bvh_.nodes[0].b = static_cast<std::uint32_t>(bvh_.nodes.size() + 3);
  expect_violation(check(), "node 0: right child");
  expect_violation(check(), "out of range");
}

TEST_F(ValidateCorruption, CycleBackToRoot) {
  bvh_.nodes[1].b = 0;
  expect_violation(check(), "node 1: right child 0 is not after the node");
}

TEST_F(ValidateCorruption, SharedSubtree) {
  bvh_.nodes[0].b = bvh_.nodes[1].b;  // the root's right child is also node 1's right child
  expect_violation(check(), "reached twice");
}

TEST_F(ValidateCorruption, LeftChildNotNext) {
  std::swap(bvh_.nodes[0].a, bvh_.nodes[0].b);
  expect_violation(check(), "node 0: left child");
}

TEST_F(ValidateCorruption, NotPreorder) {
  bvh_.nodes[0].b += 1;  // skips the real right child: the walk meets a later node first
  expect_violation(check(), "was expected");
}

TEST_F(ValidateCorruption, UnreachableNode) {
  bvh_.nodes.push_back(bvh_.nodes.back());
  expect_violation(check(), "unreachable");
}

TEST_F(ValidateCorruption, DuplicatePrimitive) {
  bvh_.prim_order[1] = bvh_.prim_order[0];
  expect_violation(check(), "primitive " + std::to_string(bvh_.prim_order[0]) + " appears twice");
}

TEST_F(ValidateCorruption, PrimitiveOutOfRange) {
  bvh_.prim_order[5] = 100000;
  expect_violation(check(), "primitive 100000");
}

TEST_F(ValidateCorruption, InvalidPrimitiveIncluded) {
  const std::uint32_t p = bvh_.prim_order[10];
  scene_.vertices[9 * p + 4] = std::numeric_limits<float>::infinity();
  expect_violation(check(), "primitive " + std::to_string(p));
  expect_violation(check(), "invalid");
}

TEST_F(ValidateCorruption, MissingPrimitive) {
  // A triangle made valid in the input after the build is missing from the tree.
  Scene s = test::nan_scene(200, 11);
  const Bvh bvh = build_sweep(s.view());
  ASSERT_TRUE(validate(bvh, s.view()).ok);
  std::size_t t = 0;
  while (s.valid(t)) ++t;
  for (int k = 0; k < 9; ++k) s.vertices[9 * t + k] = 0.25f;
  expect_violation(validate(bvh, s.view()), "primitive " + std::to_string(t) + " is valid but missing");
}

TEST_F(ValidateCorruption, LeafOverMaxSize) {
  bvh_.max_leaf_size = 1;
  expect_violation(check(), "over max_leaf_size 1");
}

TEST_F(ValidateCorruption, EmptyLeaf) {
  const std::uint32_t i = find_node(bvh_, [](const Node& n) { return is_leaf(n); });
  bvh_.nodes[i].b = kLeafFlag;
  expect_violation(check(), "leaf " + std::to_string(i) + " holds no primitive");
}

TEST_F(ValidateCorruption, LeafRangesWithGap) {
  const std::uint32_t i = find_node(bvh_, [](const Node& n) { return is_leaf(n); });
  bvh_.nodes[i].a += 1;
  expect_violation(check(), "leaf " + std::to_string(i) + " starts at slot");
}

TEST_F(ValidateCorruption, PrimOrderLongerThanLeaves) {
  bvh_.prim_order.push_back(0);
  expect_violation(check(), "the leaves cover");
}

TEST_F(ValidateCorruption, ChildBoxOutsideParent) {
  bvh_.nodes[1].hi[0] = std::nextafter(bvh_.nodes[0].hi[0], std::numeric_limits<float>::infinity());
  expect_violation(check(), "node 1: box is not inside its parent node 0");
}

TEST_F(ValidateCorruption, LeafBoxDoesNotHoldPrimitive) {
  const std::uint32_t i = find_node(bvh_, [](const Node& n) { return is_leaf(n) && n.hi[0] > n.lo[0]; });
  bvh_.nodes[i].hi[0] = std::nextafter(bvh_.nodes[i].hi[0], -std::numeric_limits<float>::infinity());
  expect_violation(check(), "leaf " + std::to_string(i) + " box does not hold primitive");
}

TEST_F(ValidateCorruption, NanInBox) {
  bvh_.nodes[3].lo[1] = std::numeric_limits<float>::quiet_NaN();
  expect_violation(check(), "node 3: box has a NaN");
}

TEST_F(ValidateCorruption, EmptyTreeWithValidPrimitives) {
  bvh_.nodes.clear();
  bvh_.prim_order.clear();
  expect_violation(check(), "empty");
}

TEST_F(ValidateCorruption, TreeOverNoValidPrimitive) {
  for (float& v : scene_.vertices) v = std::numeric_limits<float>::quiet_NaN();
  expect_violation(check(), "no input primitive is valid");
}

TEST(Validate, MeshIndexOutOfRangeIsAViolation) {
  Scene s = test::grid_scene(4, 4, 1);
  const Bvh bvh = build_sweep(s.view());
  s.indices[3 * 7 + 2] = 999;
  expect_violation(validate(bvh, s.view()), "triangle 7: vertex index 999 out of range");
}

TEST(Validate, SoupWithBadVertexCountIsAViolation) {
  Scene s = test::uniform_scene(4, 1);
  Bvh bvh = build_sweep(s.view());
  s.vertices.resize(s.vertices.size() - 3);  // 11 vertices: 3 triangles and a stray vertex
  bvh.input_primitives = 3;
  expect_violation(validate(bvh, s.view()), "not a multiple of 3");
}

TEST(Validate, InvertedBoxIncluded) {
  test::BoxSet boxes = test::boxes_of(test::uniform_scene(100, 4));
  const Bvh bvh = build_sweep_boxes(boxes.view());
  const std::uint32_t p = bvh.prim_order[0];
  boxes.hi[3 * p + 2] = boxes.lo[3 * p + 2] - 1.0f;
  expect_violation(validate(bvh, boxes.view()), "primitive " + std::to_string(p));
}

// A left-deep caterpillar of 100k levels over equal unit boxes: inner node i has left child
// i + 1 and its right leaf after the whole left part. A recursive validator would overflow.
TEST(Validate, DeepTreeWithoutRecursion) {
  constexpr std::uint32_t kDepth = 100000;
  test::BoxSet boxes;
  for (std::uint32_t i = 0; i <= kDepth; ++i) {
    boxes.lo.insert(boxes.lo.end(), {0, 0, 0});
    boxes.hi.insert(boxes.hi.end(), {1, 1, 1});
  }
  Bvh bvh;
  bvh.max_leaf_size = 1;
  bvh.input_primitives = kDepth + 1;
  const Node unit{{0, 0, 0}, {1, 1, 1}, 0, 0};
  bvh.nodes.assign(2 * kDepth + 1, unit);
  for (std::uint32_t i = 0; i < kDepth; ++i) {
    bvh.nodes[i].a = i + 1;
    bvh.nodes[i].b = 2 * kDepth - i;
  }
  for (std::uint32_t slot = 0; slot <= kDepth; ++slot) {
    bvh.nodes[kDepth + slot].a = slot;
    bvh.nodes[kDepth + slot].b = kLeafFlag | 1;
    bvh.prim_order.push_back(slot);
  }
  const ValidationResult ok = validate(bvh, boxes.view());
  EXPECT_TRUE(ok.ok) << ok.message;

  bvh.nodes[kDepth - 1].b = 5;  // a deep back edge
  expect_violation(validate(bvh, boxes.view()), "node " + std::to_string(kDepth - 1) + ": right child 5");
}

}  // namespace
}  // namespace hlbvh
