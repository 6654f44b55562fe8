// The extension module hlbvh._hlbvh: exceptions, then the classes, then the functions.
#include <nanobind/nanobind.h>

#include <string>

#include "bindings.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/output_allocator.hpp"

namespace nb = nanobind;

namespace hlbvh::py {

namespace {

// Exception classes, created once with the module and kept for the life of the process.
PyObject* error_type = nullptr;
PyObject* invalid_input_type = nullptr;
PyObject* invalid_option_type = nullptr;
PyObject* out_of_memory_type = nullptr;
PyObject* validation_error_type = nullptr;

PyObject* new_exception(nb::module_& m, const char* name, const char* doc, nb::handle bases) {
  const std::string qualified = std::string("hlbvh.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases.ptr(), nullptr);
  if (!type) throw nb::python_error();
  m.attr(name) = nb::handle(type);
  return type;
}

}  // namespace

void raise_validation_error(const std::string& message) {
  PyErr_SetString(validation_error_type, message.c_str());
  throw nb::python_error();
}

void register_errors(nb::module_& m) {
  error_type = new_exception(m, "Error",
                             "Base of every error raised by the hlbvh library (a RuntimeError).",
                             PyExc_RuntimeError);
  invalid_input_type = new_exception(
      m, "InvalidInput",
      "The input cannot be built or queried as given: a vertex index out of range (the message names the "
      "triangle), sizes that do not match the tree, a file that is not an hlbvh file. Also a ValueError.",
      nb::make_tuple(nb::handle(error_type), nb::handle(PyExc_ValueError)));
  invalid_option_type = new_exception(
      m, "InvalidOption",
      "An option has a value that cannot be honoured (the message names it), or the CUDA backend was asked for "
      "where it is not available. Also a ValueError.",
      nb::make_tuple(nb::handle(error_type), nb::handle(PyExc_ValueError)));
  out_of_memory_type = new_exception(m, "OutOfMemory",
                                     "A memory allocation of the build failed (host or device). Also a MemoryError.",
                                     nb::make_tuple(nb::handle(error_type), nb::handle(PyExc_MemoryError)));
  validation_error_type = new_exception(
      m, "ValidationError",
      "Bvh.validate() found a violation of the output contract (docs/FORMAT.md); the message names the first one.",
      nb::handle(error_type));

  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const InvalidInput& e) {
      PyErr_SetString(invalid_input_type, e.what());
    } catch (const InvalidOption& e) {
      PyErr_SetString(invalid_option_type, e.what());
    } catch (const OutOfMemory& e) {
      PyErr_SetString(out_of_memory_type, e.what());
    } catch (const Error& e) {
      PyErr_SetString(error_type, e.what());
    }
  });
}

}  // namespace hlbvh::py

NB_MODULE(_hlbvh, m) {
  m.doc() = "Native part of the hlbvh package (nanobind). Use the package `hlbvh`, which re-exports it.";
  hlbvh::py::register_errors(m);
  hlbvh::py::register_bvh(m);
  hlbvh::py::register_build(m);
  m.def("cuda_available", &hlbvh::cuda_available,
        "True when this module was built with the CUDA backend and a CUDA device is usable now.");
  m.def(
      "release_cached_memory",
      [] {
        hlbvh::release_cached_memory();
        hlbvh::cuda::release_cached_memory();
      },
      "Returns the memory the library keeps between builds for the next one (host scratch and "
      "output blocks; device memory of the CUDA pool) to the system. Live trees are not affected.");
  m.def("set_huge_pages", &hlbvh::set_huge_pages, nb::arg("enabled"),
        "Whether the host pool's new blocks of 2 MiB or more are advised for transparent huge pages "
        "(Linux; on by default): fewer TLB misses in builds and traversals of large meshes. Off avoids "
        "the kernel's memory compaction on their first touch where THP defrag is 'madvise'.");
  m.def("huge_pages_enabled", &hlbvh::huge_pages_enabled, "Whether set_huge_pages is on (the default).");
#if HLBVH_PY_HAVE_CUDA
  m.attr("built_with_cuda") = true;
#else
  m.attr("built_with_cuda") = false;
#endif
}
