// The callback tree of rtcBuildBVH and its conversion to our format.
#include "embree_tree.hpp"

#include <algorithm>
#include <cstdint>
#include <new>
#include <vector>

namespace hlbvh::bench {

namespace {

struct Box {
  float lo[3], hi[3];
};

// Every node starts with the kind, so the converter can tell them apart from a void*.
enum class Kind : std::uint32_t { inner = 0, leaf = 1 };

struct InnerNode {
  Kind kind = Kind::inner;
  std::uint32_t child_count = 0;
  Box child_box[2]{};
  const void* child[2]{};
};

// The primIDs follow the header in the same allocation.
struct LeafNode {
  Kind kind = Kind::leaf;
  std::uint32_t count = 0;
  Box box{};  // of its primitives, used only when the whole tree is this one leaf
  [[nodiscard]] std::uint32_t* prims() { return reinterpret_cast<std::uint32_t*>(this + 1); }
  [[nodiscard]] const std::uint32_t* prims() const {
    return reinterpret_cast<const std::uint32_t*>(this + 1);
  }
};

Kind kind_of(const void* node) { return *static_cast<const Kind*>(node); }

void* create_node(RTCThreadLocalAllocator alloc, unsigned int child_count, void*) {
  void* mem = rtcThreadLocalAlloc(alloc, sizeof(InnerNode), alignof(InnerNode));
  auto* n = new (mem) InnerNode{};
  n->child_count = child_count;
  return n;
}

void set_children(void* node, void** children, unsigned int count, void*) {
  auto* n = static_cast<InnerNode*>(node);
  n->child_count = count;
  for (unsigned i = 0; i < std::min(count, 2u); ++i) n->child[i] = children[i];
}

// `bounds` point at Embree's temporaries: copy the values now.
void set_bounds(void* node, const RTCBounds** bounds, unsigned int count, void*) {
  auto* n = static_cast<InnerNode*>(node);
  for (unsigned i = 0; i < std::min(count, 2u); ++i) {
    const RTCBounds& b = *bounds[i];
    n->child_box[i] = Box{{b.lower_x, b.lower_y, b.lower_z}, {b.upper_x, b.upper_y, b.upper_z}};
  }
}

// `prims` may be a temporary (the Morton builder passes a stack copy): copy what we keep.
void* create_leaf(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive* prims, std::size_t count,
                  void*) {
  void* mem = rtcThreadLocalAlloc(alloc, sizeof(LeafNode) + count * sizeof(std::uint32_t),
                                  alignof(LeafNode));
  auto* l = new (mem) LeafNode{};
  l->count = static_cast<std::uint32_t>(count);
  Box b{{prims[0].lower_x, prims[0].lower_y, prims[0].lower_z},
        {prims[0].upper_x, prims[0].upper_y, prims[0].upper_z}};
  for (std::size_t i = 0; i < count; ++i) {
    const RTCBuildPrimitive& p = prims[i];
    l->prims()[i] = p.primID;
    const float lo[3] = {p.lower_x, p.lower_y, p.lower_z}, hi[3] = {p.upper_x, p.upper_y, p.upper_z};
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = std::min(b.lo[a], lo[a]);
      b.hi[a] = std::max(b.hi[a], hi[a]);
    }
  }
  l->box = b;
  return l;
}

Box merge(const Box& a, const Box& b) {
  Box r;
  for (int k = 0; k < 3; ++k) {
    r.lo[k] = std::min(a.lo[k], b.lo[k]);
    r.hi[k] = std::max(a.hi[k], b.hi[k]);
  }
  return r;
}

}  // namespace

void set_tree_callbacks(RTCBuildArguments& args) {
  args.createNode = create_node;
  args.setNodeChildren = set_children;
  args.setNodeBounds = set_bounds;
  args.createLeaf = create_leaf;
  args.splitPrimitive = nullptr;  // no spatial splits: every primitive appears once
}

Bvh to_bvh(const void* root, std::size_t input_primitives, unsigned max_leaf_size, std::string& error) {
  Bvh bvh;
  bvh.max_leaf_size = max_leaf_size;
  bvh.input_primitives = input_primitives;
  if (root == nullptr) return bvh;

  struct Item {
    const void* node;
    Box box;
    std::uint32_t parent;  // the inner node whose right child this is; kNone for a left child
  };
  constexpr std::uint32_t kNone = ~0u;
  Box root_box;
  if (kind_of(root) == Kind::leaf) {
    root_box = static_cast<const LeafNode*>(root)->box;
  } else {
    const auto* r = static_cast<const InnerNode*>(root);
    root_box = merge(r->child_box[0], r->child_box[1]);
  }

  // Preorder with an explicit stack: the left child is popped next, so it lands at index + 1;
  // the right child is popped after the whole left subtree and patches its parent's `b`.
  std::vector<Item> stack{{root, root_box, kNone}};
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    const auto index = static_cast<std::uint32_t>(bvh.nodes.size());
    if (it.parent != kNone) bvh.nodes[it.parent].b = index;
    Node n{{it.box.lo[0], it.box.lo[1], it.box.lo[2]}, {it.box.hi[0], it.box.hi[1], it.box.hi[2]}, 0, 0};
    if (kind_of(it.node) == Kind::leaf) {
      const auto* l = static_cast<const LeafNode*>(it.node);
      n.a = static_cast<std::uint32_t>(bvh.prim_order.size());
      n.b = kLeafFlag | l->count;
      bvh.prim_order.insert(bvh.prim_order.end(), l->prims(), l->prims() + l->count);
      bvh.nodes.push_back(n);
      continue;
    }
    const auto* in = static_cast<const InnerNode*>(it.node);
    if (in->child_count != 2) {
      error = "Embree made a node with " + std::to_string(in->child_count) + " children";
      return bvh;
    }
    n.a = index + 1;
    bvh.nodes.push_back(n);
    stack.push_back({in->child[1], in->child_box[1], index});
    stack.push_back({in->child[0], in->child_box[0], kNone});
  }
  return bvh;
}

}  // namespace hlbvh::bench
