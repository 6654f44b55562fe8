#!/usr/bin/env bash
# Fails when a compiled CUDA object calls cudaLaunchKernel itself. Our kernels launch through
# nvcc's generated stubs (__cudaLaunchKernel) and CUB through cudaLaunchKernelExC; a plain call
# to cudaLaunchKernel is nvcc's empty fallback for a kernel it never generated, which is what a
# device lambda gets when nvcc's host and device passes see different captures (a variable used
# under `#if !defined(__CUDA_ARCH__)`): the launch then does nothing, on every GPU, and no
# compiler warns. The source-level rule is tests/test_device_lambdas.cpp; this checks the result.
# Usage: cuda_launch_stubs.sh OBJECT...  (an argument may be a ;-separated list, as CMake's
# $<TARGET_OBJECTS> gives it)
set -euo pipefail
command -v objdump >/dev/null || { echo "objdump not found: cannot check the CUDA objects" >&2; exit 1; }
objects=()
for arg in "$@"; do
  IFS=';' read -r -a some <<<"$arg"
  objects+=("${some[@]}")
done
[ "${#objects[@]}" -gt 0 ] || { echo "no objects given" >&2; exit 1; }
status=0
for object in "${objects[@]}"; do
  [ -f "$object" ] || { echo "$object: no such object" >&2; exit 1; }
  listing=$(objdump -dr "$object") || { echo "$object: objdump failed" >&2; exit 1; }
  calls=$(grep -cE 'R_X86_64_(PLT32|PC32)[[:space:]]+cudaLaunchKernel-' <<<"$listing" || true)
  if [ "$calls" != 0 ]; then
    echo "$object: $calls launch(es) through nvcc's empty stub (a device lambda whose captures differ between the host and device passes?)" >&2
    objdump -dr -C "$object" | awk '/^[0-9a-f]+ <.*>:$/{fn=$0} /R_X86_64_(PLT32|PC32)[[:space:]]+cudaLaunchKernel-/{print "  in " substr(fn, 1, 300)}' >&2
    status=1
  fi
done
[ "$status" = 0 ] && echo "no empty kernel launches in ${#objects[@]} object(s)"
exit $status
