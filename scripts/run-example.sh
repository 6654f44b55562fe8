#!/usr/bin/env bash
# Builds everything and builds the BVH of the shipped bunny, printing the statistics table.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/tools/hlbvh build scenes/bunny.ply --repeat 5 --out build/bunny.bvh
./build/tools/hlbvh validate build/bunny.bvh scenes/bunny.ply
