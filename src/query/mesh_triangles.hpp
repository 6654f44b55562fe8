// The triangles of a query: vertex fetch with the index checks a query cannot skip (the tree may
// be handed a mesh other than its own), reporting the smallest bad triangle. Host and device.
#pragma once

#include <cstdint>

#include "core/atomics.hpp"
#include "hlbvh/config.hpp"
#include "pipeline/primitive_source.hpp"
#include "query/scalars.hpp"

namespace hlbvh::query {

/// Sets a, b, c to the vertices of triangle `prim`; false when prim or one of its vertex
/// indices is out of range.
HLBVH_HD inline bool triangle_vertices(const pipeline::TriangleSource& m, std::uint32_t prim, const float*& a,
                                       const float*& b, const float*& c) {
  if (prim >= m.count || !m.indices_ok(prim)) return false;
  const std::uint32_t ia = m.indices ? m.indices[3 * prim] : 3 * prim;
  const std::uint32_t ib = m.indices ? m.indices[3 * prim + 1] : 3 * prim + 1;
  const std::uint32_t ic = m.indices ? m.indices[3 * prim + 2] : 3 * prim + 2;
  a = m.vertices + 3 * static_cast<std::uint64_t>(ia);
  b = m.vertices + 3 * static_cast<std::uint64_t>(ib);
  c = m.vertices + 3 * static_cast<std::uint64_t>(ic);
  return true;
}

/// Records `prim` as bad: the smallest one wins, so the error names the same triangle on any
/// thread count or device.
HLBVH_HD inline void report_bad(std::uint32_t* bad, std::uint32_t prim) { core::atomic_min(bad, prim); }

}  // namespace hlbvh::query
