#!/usr/bin/env bash
# Builds the C++ tests and the CLI with AddressSanitizer and UndefinedBehaviorSanitizer (CUDA,
# Python and the benchmark off) in build-sanitize/, then runs the tests and builds and validates
# the shipped bunny with every preset. Any report fails the run (UBSan does not recover). Not
# part of CI: on 2 cores the build alone takes about 9 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
dir=build-sanitize
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHLBVH_CUDA=OFF -DHLBVH_PYTHON=OFF \
  -DHLBVH_BENCH=OFF -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
ninja -C "$dir" hlbvh_tests hlbvh_cli
# Leak checking is off: oneTBB's worker threads keep their allocations until exit.
export ASAN_OPTIONS=detect_leaks=0
"$dir/tests/hlbvh_tests" --gtest_brief=1
for preset in balanced fast quality; do
  "$dir/tools/hlbvh" build scenes/bunny.ply --preset "$preset" --threads 2 --out "$dir/bunny-$preset.bvh" >/dev/null
  "$dir/tools/hlbvh" validate "$dir/bunny-$preset.bvh" scenes/bunny.ply
done
echo "sanitizers: no reports"
