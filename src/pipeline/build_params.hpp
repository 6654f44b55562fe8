// Host-side glue shared by the backends: options to parameters, input views to sources, errors
// and statistics. No device code here.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>

#include "hlbvh/bvh.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/options.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/primitive_source.hpp"
#include "pipeline/run_pipeline.hpp"

namespace hlbvh::pipeline {

/// The pipeline numbers primitives and nodes with 32-bit words whose top bit is a flag. Node ids
/// reach n - 1 + 2C - 2 < 3n (bottom nodes, cluster roots, top nodes; C <= n clusters) and a
/// child slot is 2 * id + 1, which must stay below the flag bit: 3n <= 2^30 suffices.
inline constexpr std::size_t kMaxPrimitives = std::size_t{1} << 28;
static_assert(3 * kMaxPrimitives <= std::size_t{1} << 30, "child slots of every node id stay below the flag bit");

inline BuildParams build_params(const Options& o) {
  // The size classes follow the cluster's position bits, as far as the code has room.
  const int size_bits = std::min(o.size_bits, o.morton_bits - o.cluster_bits);
  return BuildParams{o.morton_bits, o.cluster_bits + size_bits, size_bits,
                     // cluster_bits 0 asks for one cluster: no extra bits then
                     o.cluster_bits == 0 ? 0 : std::min(o.extra_cluster_bits, o.morton_bits - o.cluster_bits - size_bits),
                     o.fit_cells,
                     o.sah_bins,
                     core::CostModel{o.traversal_cost, o.intersection_cost,
                                     static_cast<std::uint32_t>(o.max_leaf_size)},
                     static_cast<std::uint32_t>(o.bottom_merge_size)};
}

inline void check_count(std::size_t count, const char* what) {
  if (count >= kMaxPrimitives)
    throw InvalidInput(std::string("too many ") + what + ": " + std::to_string(count) + " (the limit is " +
                       std::to_string(kMaxPrimitives - 1) + ")");
}

inline TriangleSource triangle_source(const TriangleMeshView& m) {
  if (m.num_vertices > 0 && !m.vertices) throw InvalidInput("mesh has vertices but a null vertex pointer");
  if (!m.indices && m.num_vertices % 3 != 0)
    throw InvalidInput("triangle soup needs a multiple of 3 vertices, got " + std::to_string(m.num_vertices));
  if (m.indices == nullptr && m.num_triangles != 0 && m.num_triangles != m.num_vertices / 3)
    throw InvalidInput("triangle soup: num_triangles must be 0 or num_vertices / 3");
  check_count(m.triangle_count(), "triangles");
  if (m.num_vertices >= (std::size_t{1} << 32)) throw InvalidInput("too many vertices (the limit is 2^32 - 1)");
  return TriangleSource{m.vertices, static_cast<std::uint32_t>(m.num_vertices), m.indices,
                        static_cast<std::uint32_t>(m.triangle_count())};
}

inline BoxSource box_source(const BoxesView& b) {
  if (b.count > 0 && (!b.lo || !b.hi)) throw InvalidInput("boxes: null lo or hi pointer");
  check_count(b.count, "boxes");
  return BoxSource{b.lo, b.hi, static_cast<std::uint32_t>(b.count)};
}

/// Names triangle `tri`, whose three vertex indices are `idx`, and its first index out of range
/// (a device backend copies the three indices to the host first).
[[noreturn]] inline void throw_index_error(std::uint32_t tri, const std::uint32_t (&idx)[3],
                                           std::uint32_t num_vertices) {
  std::string bad;
  for (int k = 0; k < 3; ++k) {
    if (idx[k] >= num_vertices) {
      bad = std::to_string(idx[k]);
      break;
    }
  }
  throw InvalidInput("triangle " + std::to_string(tri) + ": vertex index " + bad +
                     " out of range (the mesh has " + std::to_string(num_vertices) + " vertices)");
}
/// Names the first triangle whose vertex index is out of range. `indices` must be host memory.
[[noreturn]] inline void throw_index_error(const TriangleSource& src, std::uint32_t tri) {
  const std::uint32_t idx[3] = {src.indices[3 * tri], src.indices[3 * tri + 1], src.indices[3 * tri + 2]};
  throw_index_error(tri, idx, src.num_vertices);
}
[[noreturn]] inline void throw_index_error(const BoxSource&, std::uint32_t i) {
  throw InvalidInput("box " + std::to_string(i) + " is invalid");
}

inline std::size_t output_bytes(const Bvh& bvh) {
  return bvh.nodes.size() * sizeof(Node) + bvh.prim_order.size() * sizeof(std::uint32_t);
}

inline void fill_stats(BuildStats& st, const PipelineOutcome& r, std::size_t input, const char* backend,
                       std::size_t peak_bytes) {
  st.input_primitives = input;
  st.excluded = input - r.valid;
  st.clusters = r.clusters;
  st.cluster_bits = r.cluster_bits;
  for (int a = 0; a < 3; ++a) st.cell_stretch[a] = r.cell_stretch[a];
  st.morton_collision_rate = r.valid > 1 ? static_cast<double>(r.equal_neighbours) / (r.valid - 1) : 0.0;
  st.stages_ms = r.stages_ms;
  st.build_ms = 0;
  for (const auto& [name, ms] : st.stages_ms) st.build_ms += ms;
  st.peak_bytes = peak_bytes;
  st.builder = "hlbvh";
  st.backend = backend;
}

}  // namespace hlbvh::pipeline
