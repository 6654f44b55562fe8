// Importing arrays from Python without a copy where they fit, with one conversion where not.
#include "array_views.hpp"

#include "hlbvh/errors.hpp"

#include <cmath>
#include <cstring>
#include <nanobind/stl/string.h>
#include <limits>

namespace hlbvh::py {

namespace {

using nb::dlpack::dtype_code;

bool is_float(const nb::dlpack::dtype& dt) {
  return dt.code == static_cast<std::uint8_t>(dtype_code::Float) && dt.lanes == 1 && (dt.bits == 32 || dt.bits == 64);
}
bool is_integer(const nb::dlpack::dtype& dt) {
  return (dt.code == static_cast<std::uint8_t>(dtype_code::Int) ||
          dt.code == static_cast<std::uint8_t>(dtype_code::UInt)) &&
         dt.lanes == 1 && (dt.bits == 8 || dt.bits == 16 || dt.bits == 32 || dt.bits == 64);
}
bool same(const nb::dlpack::dtype& dt, dtype_code code, int bits) {
  return dt.code == static_cast<std::uint8_t>(code) && dt.bits == bits && dt.lanes == 1;
}

std::string py_type_name(nb::handle obj) { return nb::cast<std::string>(obj.type().attr("__qualname__")); }

// Imports anything array-like as a DLPack view, without copying; nested lists and tuples go
// through numpy.asarray first. Throws TypeError naming the argument.
InArray as_ndarray(nb::handle obj, const char* name, const char* expected, nb::object& holder) {
  InArray a;
  holder = nb::borrow(obj);
  if (nb::try_cast(obj, a, false)) return a;
  if (nb::isinstance<nb::list>(obj) || nb::isinstance<nb::tuple>(obj)) {
    holder = nb::module_::import_("numpy").attr("asarray")(obj);
    if (nb::try_cast(holder, a, false)) return a;
  } else if (nb::hasattr(obj, "requires_grad") && nb::hasattr(obj, "detach")) {
    // A torch tensor that requires grad does not export through DLPack; its data does.
    holder = obj.attr("detach")();
    if (nb::try_cast(holder, a, false)) return a;
  }
  // An array that DLPack cannot export (object, string, structured or byte-swapped dtypes) is
  // named with its dtype, which is what the caller has to change.
  std::string got = py_type_name(obj);
  if (nb::hasattr(obj, "dtype")) {
    const nb::object dtype = obj.attr("dtype");
    got += " of dtype " + std::string(nb::str(dtype).c_str());
  }
  throw nb::type_error((std::string(name) + " must be " + expected + " (numpy array, torch tensor or anything with "
                        "DLPack), got " + got)
                           .c_str());
}

bool on_host(const InArray& a) { return a.device_type() == kDeviceCpu; }
bool on_device(const InArray& a) {
  return a.device_type() == kDeviceCuda || a.device_type() == nb::device::cuda_managed::value;
}

// Rows of three, C-contiguous (the row stride is free when there is at most one row).
bool packed_rows3(const InArray& a) {
  return a.stride(1) == 1 && (a.shape(0) <= 1 || a.stride(0) == 3);
}

template <class T>
bool aligned(const void* p) {
  return reinterpret_cast<std::uintptr_t>(p) % alignof(T) == 0;
}

void check_rows3(const InArray& a, const char* name, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw nb::value_error((std::string(name) + " must have shape (N, 3) (" + what + "), got shape " + shape_string(a))
                              .c_str());
}

void check_device(const InArray& a, const char* name, Where where) {
  if (on_host(a)) return;
  if (on_device(a) && where == Where::host_or_cuda) return;
  if (on_device(a))
    throw nb::value_error((std::string(name) + " is in CUDA memory, but this call needs host memory (e.g. .cpu())").c_str());
  throw nb::type_error((std::string(name) + " lives on DLPack device type " + std::to_string(a.device_type()) +
                        ": only host (CPU) and CUDA memory are supported")
                           .c_str());
}

// Element (i, j) of a 2-D array of any layout, read as T.
template <class S>
S element(const InArray& a, std::size_t i, std::size_t j) {
  const auto* base = static_cast<const unsigned char*>(a.data());
  const std::int64_t off = static_cast<std::int64_t>(i) * a.stride(0) + static_cast<std::int64_t>(j) * a.stride(1);
  S v;
  std::memcpy(&v, base + off * static_cast<std::int64_t>(sizeof(S)), sizeof(S));
  return v;
}

// A framework conversion on the device (torch only): x.to(dtype).contiguous().
nb::object convert_on_device(nb::handle obj, const char* name, const char* torch_dtype, const std::string& got) {
  nb::object torch;
  try {
    torch = nb::module_::import_("torch");
  } catch (const nb::python_error&) {
  }
  if (torch.is_valid() && nb::isinstance(obj, torch.attr("Tensor")))
    return nb::borrow(obj).attr("to")(torch.attr(torch_dtype)).attr("contiguous")();
  throw nb::type_error((std::string(name) + " in CUDA memory must be C-contiguous " + torch_dtype +
                        " (only torch tensors are converted on the device), got " + got)
                           .c_str());
}

template <class T>
Rows3<T> as_given(nb::object object, const InArray& a) {
  Rows3<T> r;
  r.object = std::move(object);
  r.array = a;
  r.data = static_cast<const T*>(a.data());
  r.rows = a.shape(0);
  r.device_type = on_host(a) ? kDeviceCpu : kDeviceCuda;
  r.device_id = a.device_id();
  return r;
}

template <class T>
Rows3<T> as_copy(std::vector<T>&& values, std::size_t rows) {
  nb::object arr = numpy_array(std::move(values), {rows, 3});
  Rows3<T> r = as_given<T>(arr, nb::cast<InArray>(arr));
  r.copied = true;
  return r;
}

std::string row_string(const InArray& a, std::size_t row) {
  std::string s = "(";
  for (std::size_t j = 0; j < 3; ++j) {
    if (j) s += ", ";
    const auto& dt = a.dtype();
    const bool sign = dt.code == static_cast<std::uint8_t>(dtype_code::Int);
    switch (dt.bits) {
      case 8: s += sign ? std::to_string(element<std::int8_t>(a, row, j)) : std::to_string(element<std::uint8_t>(a, row, j)); break;
      case 16: s += sign ? std::to_string(element<std::int16_t>(a, row, j)) : std::to_string(element<std::uint16_t>(a, row, j)); break;
      case 32: s += sign ? std::to_string(element<std::int32_t>(a, row, j)) : std::to_string(element<std::uint32_t>(a, row, j)); break;
      default: s += sign ? std::to_string(element<std::int64_t>(a, row, j)) : std::to_string(element<std::uint64_t>(a, row, j)); break;
    }
  }
  return s + ")";
}

[[noreturn]] void bad_index(const InArray& a, const char* name, std::size_t row, const char* why) {
  throw InvalidInput(std::string(name) + "[" + std::to_string(row) + "] = " + row_string(a, row) + ": " + why);
}

// Checks every index of an integer array and converts it to uint32.
template <class S>
std::vector<std::uint32_t> convert_indices(const InArray& a, const char* name) {
  const std::size_t rows = a.shape(0);
  std::vector<std::uint32_t> out(rows * 3);
  for (std::size_t i = 0; i < rows; ++i) {
    for (std::size_t j = 0; j < 3; ++j) {
      const S v = element<S>(a, i, j);
      if constexpr (std::is_signed_v<S>) {
        if (v < 0) bad_index(a, name, i, "negative vertex index");
      }
      if constexpr (sizeof(S) > 4) {
        if (static_cast<std::uint64_t>(v) > std::numeric_limits<std::uint32_t>::max())
          bad_index(a, name, i, "vertex index does not fit in 32 bits");
      }
      out[3 * i + j] = static_cast<std::uint32_t>(v);
    }
  }
  return out;
}

}  // namespace

std::string dtype_name(const nb::dlpack::dtype& dt) {
  std::string base;
  switch (static_cast<dtype_code>(dt.code)) {
    case dtype_code::Int: base = "int"; break;
    case dtype_code::UInt: base = "uint"; break;
    case dtype_code::Float: base = "float"; break;
    case dtype_code::Bfloat: base = "bfloat"; break;
    case dtype_code::Complex: base = "complex"; break;
    case dtype_code::Bool: return "bool";
    default: base = "dtype code " + std::to_string(dt.code) + " bits "; break;
  }
  std::string s = base + std::to_string(dt.bits);
  if (dt.lanes != 1) s += " x" + std::to_string(dt.lanes);
  return s;
}

std::string shape_string(const InArray& a) {
  std::string s = "(";
  for (std::size_t i = 0; i < a.ndim(); ++i) {
    if (i) s += ", ";
    s += std::to_string(a.shape(i));
  }
  if (a.ndim() == 1) s += ",";
  return s + ")";
}

Points import_points(nb::handle obj, const char* name, Where where) {
  nb::object holder;
  InArray a = as_ndarray(obj, name, "an (N, 3) float array", holder);
  check_rows3(a, name, "x, y, z per row");
  if (!is_float(a.dtype()))
    throw nb::type_error((std::string(name) + " must be float32 or float64, got " + dtype_name(a.dtype())).c_str());
  check_device(a, name, where);
  const bool fits = same(a.dtype(), dtype_code::Float, 32) && packed_rows3(a) && aligned<float>(a.data());
  if (fits) return as_given<float>(holder, a);
  if (on_device(a)) {
    nb::object converted = convert_on_device(holder, name, "float32", dtype_name(a.dtype()) + " " + shape_string(a));
    Points p = import_points(converted, name, where);
    p.copied = true;
    return p;
  }
  const std::size_t rows = a.shape(0);
  std::vector<float> out(rows * 3);
  if (a.dtype().bits == 64) {
    for (std::size_t i = 0; i < rows; ++i)
      for (std::size_t j = 0; j < 3; ++j) out[3 * i + j] = static_cast<float>(element<double>(a, i, j));
  } else {
    for (std::size_t i = 0; i < rows; ++i)
      for (std::size_t j = 0; j < 3; ++j) out[3 * i + j] = element<float>(a, i, j);
  }
  return as_copy(std::move(out), rows);
}

Faces import_faces(nb::handle obj, const char* name, Where where) {
  nb::object holder;
  InArray a = as_ndarray(obj, name, "an (M, 3) integer array", holder);
  check_rows3(a, name, "three vertex indices per triangle");
  if (!is_integer(a.dtype()))
    throw nb::type_error((std::string(name) + " must be an integer array (int32, int64, uint32, ...), got " +
                          dtype_name(a.dtype()))
                             .c_str());
  check_device(a, name, where);
  const bool word = same(a.dtype(), dtype_code::UInt, 32) || same(a.dtype(), dtype_code::Int, 32);
  const bool fits = word && packed_rows3(a) && aligned<std::uint32_t>(a.data());
  if (on_device(a)) {
    if (fits) return as_given<std::uint32_t>(holder, a);
    nb::object converted = convert_on_device(holder, name, "int32", dtype_name(a.dtype()) + " " + shape_string(a));
    Faces f = import_faces(converted, name, where);
    f.copied = true;
    return f;
  }
  if (fits) {
    if (same(a.dtype(), dtype_code::Int, 32)) {
      // Reinterpreted as uint32 once no index is negative.
      const auto* v = static_cast<const std::int32_t*>(a.data());
      const std::size_t n = a.shape(0) * 3;
      for (std::size_t k = 0; k < n; ++k)
        if (v[k] < 0) bad_index(a, name, k / 3, "negative vertex index");
    }
    return as_given<std::uint32_t>(holder, a);
  }
  const bool sign = a.dtype().code == static_cast<std::uint8_t>(dtype_code::Int);
  std::vector<std::uint32_t> out;
  switch (a.dtype().bits) {
    case 8: out = sign ? convert_indices<std::int8_t>(a, name) : convert_indices<std::uint8_t>(a, name); break;
    case 16: out = sign ? convert_indices<std::int16_t>(a, name) : convert_indices<std::uint16_t>(a, name); break;
    case 32: out = sign ? convert_indices<std::int32_t>(a, name) : convert_indices<std::uint32_t>(a, name); break;
    default: out = sign ? convert_indices<std::int64_t>(a, name) : convert_indices<std::uint64_t>(a, name); break;
  }
  return as_copy(std::move(out), a.shape(0));
}

namespace {

/// A Python number as a double; an int past a double's range or a complex number is a TypeError
/// naming the argument, not nanobind's bare std::bad_cast.
double real_number(nb::handle v, const char* name) {
  double d = 0;
  if (nb::try_cast<double>(v, d)) return d;
  throw nb::type_error((std::string(name) + " must be a real number that a Python float holds, got " +
                        nb::cast<std::string>(nb::repr(v)).substr(0, 40))
                           .c_str());
}

}  // namespace

std::vector<float> import_scalars(nb::handle obj, std::size_t count, const char* name) {
  if (nb::isinstance<nb::float_>(obj) || nb::isinstance<nb::int_>(obj))
    return std::vector<float>(count, static_cast<float>(real_number(obj, name)));
  nb::object holder;
  InArray a = as_ndarray(obj, name, "a number or a 1-D float array", holder);
  if (a.ndim() == 0) return std::vector<float>(count, static_cast<float>(real_number(holder.attr("item")(), name)));
  if (a.ndim() != 1 || a.shape(0) != count)
    throw nb::value_error((std::string(name) + " must be a number or have shape (" + std::to_string(count) +
                           ",), got shape " + shape_string(a))
                              .c_str());
  check_device(a, name, Where::host);
  if (is_integer(a.dtype()) && !nb::isinstance<nb::bool_>(obj)) {
    holder = nb::module_::import_("numpy").attr("asarray")(holder, "float64");
    return import_scalars(holder, count, name);
  }
  const auto* base = static_cast<const unsigned char*>(a.data());
  std::vector<float> out(count);
  const auto& dt = a.dtype();
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* p = base + static_cast<std::int64_t>(i) * a.stride(0) * static_cast<std::int64_t>(a.itemsize());
    if (same(dt, dtype_code::Float, 32)) {
      float v;
      std::memcpy(&v, p, 4);
      out[i] = v;
    } else if (same(dt, dtype_code::Float, 64)) {
      double v;
      std::memcpy(&v, p, 8);
      out[i] = static_cast<float>(v);
    } else {
      throw nb::type_error((std::string(name) + " must be float32 or float64, got " + dtype_name(dt)).c_str());
    }
  }
  return out;
}

nb::object node_dtype() {
  static PyObject* dt = nullptr;  // kept for the life of the process, never released
  if (!dt) {
    nb::module_ np = nb::module_::import_("numpy");
    nb::dict spec;
    spec["names"] = nb::make_tuple("lo", "hi", "a", "b");
    spec["formats"] = nb::make_tuple(nb::make_tuple("<f4", nb::make_tuple(3)), nb::make_tuple("<f4", nb::make_tuple(3)),
                                     "<u4", "<u4");
    spec["offsets"] = nb::make_tuple(0, 12, 24, 28);
    spec["itemsize"] = 32;
    dt = np.attr("dtype")(spec).release().ptr();
  }
  return nb::borrow(dt);
}

}  // namespace hlbvh::py
