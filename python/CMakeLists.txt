# The Python extension module hlbvh._hlbvh (nanobind), linked against the same core library as the
# C++ tools. Built by `pip install .` (scikit-build-core, pyproject.toml) or by hand with
# -DHLBVH_PYTHON=ON.
find_package(Python 3.8 COMPONENTS Interpreter Development.Module REQUIRED)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE
  OUTPUT_VARIABLE nanobind_ROOT
  RESULT_VARIABLE nanobind_found)
if(NOT nanobind_found EQUAL 0)
  message(FATAL_ERROR "hlbvh: HLBVH_PYTHON needs nanobind for ${Python_EXECUTABLE} "
                      "(pip install nanobind), or build through `pip install .`")
endif()
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(_hlbvh NB_STATIC
  src/module.cpp
  src/build_bindings.cpp
  src/bvh_bindings.cpp
  src/query_bindings.cpp
  src/array_views.cpp
)
target_link_libraries(_hlbvh PRIVATE hlbvh::hlbvh)
target_compile_options(_hlbvh PRIVATE -Wall -Wextra)
if(HLBVH_HAVE_CUDA)
  # cudaGetDevice / cudaSetDevice around device builds (the same static runtime as the library).
  target_link_libraries(_hlbvh PRIVATE CUDA::cudart_static)
  target_compile_definitions(_hlbvh PRIVATE HLBVH_PY_HAVE_CUDA=1)
else()
  target_compile_definitions(_hlbvh PRIVATE HLBVH_PY_HAVE_CUDA=0)
endif()

# Under scikit-build-core the wheel root is the install prefix: the module goes into the package.
if(DEFINED SKBUILD)
  install(TARGETS _hlbvh LIBRARY DESTINATION hlbvh COMPONENT python)
else()
  install(TARGETS _hlbvh LIBRARY DESTINATION "${CMAKE_INSTALL_PREFIX}/hlbvh" COMPONENT python)
endif()
