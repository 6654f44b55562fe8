// Compiler portability for code shared by the host and the CUDA device.
#pragma once

#if defined(__CUDACC__)
#define HLBVH_HD __host__ __device__
#define HLBVH_LAMBDA __host__ __device__
#else
#define HLBVH_HD
#define HLBVH_LAMBDA
#endif

#if defined(__CUDA_ARCH__)
#define HLBVH_DEVICE_CODE 1
#else
#define HLBVH_DEVICE_CODE 0
#endif
