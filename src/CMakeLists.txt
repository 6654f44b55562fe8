# Floating point must give the same bits on every backend: no contraction into FMA on the host.
set(HLBVH_STRICT_FP -ffp-contract=off)

add_library(hlbvh
  options.cpp
  backend/cpu/cpu_build.cpp
  backend/cpu/clustering_avx.cpp
  backend/cpu/morton_pdep.cpp
  backend/cpu/prepare_avx.cpp
  reference/sweep_builder.cpp
  bvh/validate.cpp
  bvh/sah_cost.cpp
  bvh/tree_shape.cpp
  bvh/file_format.cpp
  bvh/output_allocator.cpp
  query/intersect.cpp
  query/closest_points.cpp
  query/overlaps.cpp
  query/refit.cpp
)
add_library(hlbvh::hlbvh ALIAS hlbvh)
target_include_directories(hlbvh
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(hlbvh PUBLIC TBB::tbb TBB::tbbmalloc)
target_compile_options(hlbvh PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${HLBVH_STRICT_FP} -Wall -Wextra>)

if(HLBVH_HAVE_CUDA)
  # device_bvh.cpp lives with the code that creates DeviceBvh objects (static link order).
  add_library(hlbvh_cuda STATIC backend/cuda/cuda_build.cu backend/cuda/device_bvh.cpp)
  target_include_directories(hlbvh_cuda
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  # --fmad=false: the device must round exactly like the host, for byte-identical trees (and no
  # fast math: IEEE division and denormals, nvcc's defaults). The host half of the .cu gets the
  # host flag too: on aarch64 g++ would otherwise contract into FMA.
  target_compile_options(hlbvh_cuda PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr --fmad=false
                               -Xcompiler=${HLBVH_STRICT_FP}>)
  # C++20 like the host code. CMake before 3.26 does not know nvcc's flag for it: teach it.
  if(NOT CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
    set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
    set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
  endif()
  set_target_properties(hlbvh_cuda PROPERTIES
    CUDA_STANDARD 20 CUDA_STANDARD_REQUIRED ON CUDA_EXTENSIONS OFF
    POSITION_INDEPENDENT_CODE ON CUDA_SEPARABLE_COMPILATION OFF)
  target_link_libraries(hlbvh_cuda PUBLIC CUDA::cudart_static)
  target_link_libraries(hlbvh PRIVATE hlbvh_cuda)
  target_compile_definitions(hlbvh PRIVATE HLBVH_WITH_CUDA=1)
else()
  # The device API of include/hlbvh/cuda.hpp links and throws InvalidOption.
  target_sources(hlbvh PRIVATE backend/cuda/cuda_stubs.cpp backend/cuda/device_bvh.cpp)
endif()

# Mesh files through assimp; the CLI, tests and benchmarks use it, the core library does not.
find_package(assimp REQUIRED)
add_library(hlbvh_io io/mesh_loader.cpp io/ply_check.cpp io/reader_messages.cpp)
add_library(hlbvh::hlbvh_io ALIAS hlbvh_io)
target_link_libraries(hlbvh_io PUBLIC hlbvh PRIVATE assimp::assimp)
target_compile_options(hlbvh_io PRIVATE -Wall -Wextra)

include(${PROJECT_SOURCE_DIR}/cmake/install.cmake)
