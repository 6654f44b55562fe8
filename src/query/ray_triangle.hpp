// Watertight ray/triangle intersection, after S. Woop, C. Benthin, I. Wald, "Watertight
// Ray/Triangle Intersection", Journal of Computer Graphics Techniques 2(1), 2013.
//
// The triangle is moved into ray space, where the ray starts at the origin and runs along +z:
// translate by the ray origin, shear the two lateral axes along the dominant axis kz, scale z.
// There the hit test is 2D: the origin must lie inside the projected triangle, decided by the
// signs of three edge functions. An edge shared by two triangles gives both the same products
// with opposite sign, so a ray through an edge or a vertex can never slip between them.
//
// Two deviations, both in the fallback to double that the paper uses for edge functions equal to
// zero: the fallback also runs when a float edge function, det or T is not finite (coordinates
// above ~1e12 overflow their products), and it finishes det, T and the division in double.
// The sign of a float edge function, when non-zero and finite, equals the exact sign for the
// sheared coordinates (rounding is monotonic), so mixing the two paths keeps watertightness.
#pragma once

#include "hlbvh/config.hpp"
#include "core/vec3.hpp"
#include "query/scalars.hpp"

namespace hlbvh::query {

/// The per-ray part of the transform.
struct RaySpace {
  float org[3];
  int kx, ky, kz;
  float sx, sy, sz;
};

/// `dir` must be finite and non-zero.
HLBVH_HD inline RaySpace make_ray_space(const float org[3], const float dir[3]) {
  RaySpace s;
  for (int k = 0; k < 3; ++k) s.org[k] = org[k];
  // kz: the axis of largest |dir| (the first on ties), so sx, sy have magnitude <= 1.
  int kz = 0;
  if (abs_f(dir[1]) > abs_f(dir[kz])) kz = 1;
  if (abs_f(dir[2]) > abs_f(dir[kz])) kz = 2;
  int kx = kz == 2 ? 0 : kz + 1;
  int ky = kx == 2 ? 0 : kx + 1;
  // A negative dominant component mirrors space; swapping the lateral axes undoes the mirror,
  // so the edge functions keep one sign convention for every ray.
  if (dir[kz] < 0.0f) {
    const int t = kx;
    kx = ky;
    ky = t;
  }
  s.kx = kx;
  s.ky = ky;
  s.kz = kz;
  s.sx = dir[kx] / dir[kz];
  s.sy = dir[ky] / dir[kz];
  s.sz = 1.0f / dir[kz];
  return s;
}

/// A hit: distance t along the ray, barycentrics u (of v1) and v (of v2).
struct TriangleHit {
  float t, u, v;
};

/// Double-sided test of triangle (a, b, c) against the ray; true for a hit with a finite t in
/// [t_min, t_max] (closed), then `hit` is set. Degenerate triangles (det == 0) never hit.
HLBVH_HD inline bool intersect_triangle(const RaySpace& s, const float* a, const float* b, const float* c, float t_min,
                                        float t_max, TriangleHit& hit) {
  // Vertices relative to the origin, then sheared so that the ray is the z axis.
  const float az = a[s.kz] - s.org[s.kz], bz = b[s.kz] - s.org[s.kz], cz = c[s.kz] - s.org[s.kz];
  const float ax = (a[s.kx] - s.org[s.kx]) - s.sx * az;
  const float ay = (a[s.ky] - s.org[s.ky]) - s.sy * az;
  const float bx = (b[s.kx] - s.org[s.kx]) - s.sx * bz;
  const float by = (b[s.ky] - s.org[s.ky]) - s.sy * bz;
  const float cx = (c[s.kx] - s.org[s.kx]) - s.sx * cz;
  const float cy = (c[s.ky] - s.org[s.ky]) - s.sy * cz;

  // Edge functions: twice the signed areas of the sub-triangles the origin makes with each edge.
  float u = cx * by - cy * bx;
  float v = ax * cy - ay * cx;
  float w = bx * ay - by * ax;
  float t_out, u_out, v_out;
  const bool float_ok = u != 0.0f && v != 0.0f && w != 0.0f && core::is_finite(u) && core::is_finite(v) && core::is_finite(w);
  float det = 0.0f, t_num = 0.0f;
  if (float_ok) {
    if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f)) return false;
    det = u + v + w;
    t_num = u * (s.sz * az) + v * (s.sz * bz) + w * (s.sz * cz);
  }
  if (float_ok && core::is_finite(det) && core::is_finite(t_num)) {
    const float rcp = 1.0f / det;
    t_out = t_num * rcp;
    u_out = v * rcp;
    v_out = w * rcp;
  } else {
    // Products of two floats are exact in double, so the signs below are exact for the sheared
    // coordinates: an edge through the origin gives exactly 0 and counts as inside.
    const double ud = double(cx) * by - double(cy) * bx;
    const double vd = double(ax) * cy - double(ay) * cx;
    const double wd = double(bx) * ay - double(by) * ax;
    if ((ud < 0.0 || vd < 0.0 || wd < 0.0) && (ud > 0.0 || vd > 0.0 || wd > 0.0)) return false;
    const double detd = ud + vd + wd;
    if (detd == 0.0) return false;
    const double sz = s.sz;
    const double td = ud * (sz * az) + vd * (sz * bz) + wd * (sz * cz);
    t_out = float(td / detd);
    u_out = float(vd / detd);
    v_out = float(wd / detd);
  }
  // A hit too far for a float (a direction of subnormal length) is a miss: t = inf means no
  // hit in the results, even when t_max is inf.
  if (!(t_out >= t_min && t_out <= t_max) || !core::is_finite(t_out)) return false;
  hit.t = t_out;
  hit.u = u_out;
  hit.v = v_out;
  return true;
}

}  // namespace hlbvh::query
