// Arrays from Python (numpy, torch, anything with DLPack or the buffer protocol) as the plain
// pointers of hlbvh's views: without a copy when dtype, device and layout already fit, else with
// one conversion into an array the bindings own. Plus the arrays the bindings hand back.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace hlbvh::py {

namespace nb = nanobind;

/// Any array from Python, read-only arrays included (the library only reads its input).
using InArray = nb::ndarray<nb::ro>;

/// DLPack device types used here.
inline constexpr int kDeviceCpu = nb::device::cpu::value;
inline constexpr int kDeviceCuda = nb::device::cuda::value;

/// "float32", "int64", ... for an error message.
std::string dtype_name(const nb::dlpack::dtype& dt);
/// "(3, 4)" for an error message.
std::string shape_string(const InArray& a);

/// An (N, 3) array of float32 or (N, 3) uint32, as the library reads it: `data` points at N * 3
/// tightly packed values that stay valid while this object (or a copy of it) lives.
///
/// `object` is what the caller gave when no copy was needed (so `bvh.vertices is vertices`),
/// else a numpy array over the converted copy. `array` keeps the memory alive either way.
template <class T>
struct Rows3 {
  nb::object object;
  InArray array;
  const T* data = nullptr;
  std::size_t rows = 0;
  int device_type = kDeviceCpu;
  int device_id = 0;
  bool copied = false;

  [[nodiscard]] bool valid() const { return object.is_valid() && !object.is_none(); }
  [[nodiscard]] bool on_cuda() const { return device_type == kDeviceCuda; }
};

using Points = Rows3<float>;
using Faces = Rows3<std::uint32_t>;

/// Where an argument may live.
enum class Where { host, host_or_cuda };

/// `name` (N, 3) float32 / float64 (or a nested list): float32 C-contiguous arrays are used as
/// they are; anything else is converted into a new float32 array (float64 rounds to nearest;
/// values beyond the float32 range become inf, so their triangles are excluded). A CUDA array is
/// accepted only with Where::host_or_cuda; one that does not fit is converted by its framework
/// (torch: .to(float32).contiguous()) on the device. Throws TypeError for a wrong dtype, ValueError
/// for a wrong shape, both naming the argument and what it got.
Points import_points(nb::handle obj, const char* name, Where where = Where::host);

/// `name` (M, 3) integer array of vertex indices: uint32 C-contiguous arrays are used as they
/// are, and int32 ones too after a check that no index is negative; any other integer dtype is
/// checked (no index negative or above 2^32 - 1) and converted. Throws ValueError naming the
/// first bad row: "faces[17] = (3, -1, 5): negative vertex index". CUDA arrays: as for points
/// (int32 there is reinterpreted without the check: a negative index becomes >= 2^31 and the
/// build names its triangle as out of range).
Faces import_faces(nb::handle obj, const char* name, Where where = Where::host);

/// A 1-D float array of `count` values (or one number, broadcast). Returns the values.
std::vector<float> import_scalars(nb::handle obj, std::size_t count, const char* name);

/// A fresh numpy array that owns `values` (moved, not copied).
template <class T>
nb::object numpy_array(std::vector<T>&& values, std::initializer_list<std::size_t> shape) {
  auto* owned = new std::vector<T>(std::move(values));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  static T empty_slot{};  // numpy wants a pointer even for 0 elements
  T* data = owned->empty() ? &empty_slot : owned->data();
  return nb::ndarray<nb::numpy, T>(data, shape, owner).cast();
}

/// A read-only numpy view of memory kept alive by `owner` (no copy).
template <class T>
nb::object numpy_view(const T* data, std::initializer_list<std::size_t> shape, nb::handle owner) {
  static const T empty_slot{};
  return nb::ndarray<nb::numpy, const T>(data ? data : &empty_slot, shape, owner).cast();
}

/// numpy.dtype of the 32-byte node: lo (3 f4), hi (3 f4), a (u4), b (u4), little-endian.
nb::object node_dtype();

}  // namespace hlbvh::py
