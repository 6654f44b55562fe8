#!/usr/bin/env bash
# The checks that need an NVIDIA GPU, in one run (under 5 minutes on an H100):
#   1. build with the CUDA backend for sm_90 into build-gpu/ (HLBVH_GPU_SKIP_BUILD=1 reuses it;
#      HLBVH_GPU_BUILD_DIR names another, relative to the repository or absolute; a machine without
#      the project's libraries runs the bundle of scripts/gpu-bundle.sh, made on another),
#   2. the GPU tests (hlbvh_tests --gtest_filter='Cuda*:*.Cuda*': every tree, query and refit equal
#      to the CPU's, byte for byte),
#   3. --backend cpu|cuda|auto reaches Options::backend,
#   4. timings with the CLI (--backend cuda --repeat 20 --json) of the shipped bunny, every mesh in
#      ./.meshes/ (an ignored folder: put larger meshes there) and a ~12M-triangle scene (the bunny
#      tiled 173 times with --tile), each also built on the CPU and the saved files compared (cmp),
#   5. a table: mesh, triangles, stage ms, total ms, Mtris/s, peak device bytes per triangle, GPU==CPU
#      (also written to table.txt),
#   6. compute-sanitizer memcheck, racecheck, synccheck and initcheck on the CLI building the bunny
#      (after the timings, so that a sanitizer that cannot run on the device costs no results; a
#      failure is reported at the end).
# Fails clearly when there is no GPU, and at the end when a check failed or any tree differs. Where
# $OUT is set (the device tool's folder that comes back), the logs and the table are archived to
# $OUT/gpu-check.tgz on any exit. Run it as: timeout 570 bash scripts/gpu-check.sh 2>&1 | tee $OUT/gpu-check.log
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build=${HLBVH_GPU_BUILD_DIR:-build-gpu}
case $build in /*) ;; *) build=$root/$build ;; esac
tile=${HLBVH_GPU_TILE:-173}   # 173 x 69,666 bunny triangles = 12.05M
repeat=${HLBVH_GPU_REPEAT:-20}

die() {
  echo "gpu-check: FAILED: $*" >&2
  exit 1
}
step() { echo; echo "== $*"; }

if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH=/usr/local/cuda/bin:$PATH; fi
if command -v nvidia-smi >/dev/null; then
  nvidia-smi -L >/dev/null 2>&1 || die "nvidia-smi finds no GPU: this check needs an NVIDIA GPU"
  nvidia-smi -L
else
  echo "gpu-check: nvidia-smi not found; the CLI will tell whether a device is usable"
fi

# ---------------------------------------------------------------------------------------------
step "build ($build, sm_90)"
if [ "${HLBVH_GPU_SKIP_BUILD:-0}" != 1 ]; then
  command -v nvcc >/dev/null || die "nvcc not found: the CUDA backend cannot be built"
  timeout 60 bash scripts/install-deps.sh </dev/null || echo "gpu-check: could not install missing packages; trying the build anyway"
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES=90 \
    -DHLBVH_BENCH=OFF >/dev/null
  grep -q 'hlbvh_cuda' "$build/build.ninja" || die "the CUDA backend was not configured (nvcc not found by CMake?)"
  cmake --build "$build" -j "$(nproc)" --target hlbvh_cli hlbvh_tests
fi
cli=$build/tools/hlbvh
tests=$build/tests/hlbvh_tests
# A bundle made elsewhere (scripts/gpu-bundle.sh) brings the libraries it needs, and its tests
# read the scenes of this checkout.
[ -d "$build/lib" ] && export LD_LIBRARY_PATH="$build/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export HLBVH_SCENE_DIR=$root/scenes
[ -x "$cli" ] && [ -x "$tests" ] || die "$cli or $tests missing"
bunny=$root/scenes/bunny.ply
out=$build/gpu-check
rm -rf "$out"
mkdir -p "$out"
# The device tool returns only files under $OUT (at most 8): one archive of the logs, whatever happens.
trap 'rc=$?; [ -n "${OUT:-}" ] && tar -czf "$OUT/gpu-check.tgz" -C "$out" --exclude="*.bvh" . ; exit $rc' EXIT
failed=()

# The card and its driver first (the bundle's runtime needs a driver at least as new as the
# CUDA toolkit that built it), then a device the library can use, or a clear stop.
if command -v nvidia-smi >/dev/null; then
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv >"$out/device.txt" 2>&1 || true
  nvidia-smi 2>/dev/null | grep -m1 "CUDA Version" >>"$out/device.txt" || true
  cat "$out/device.txt"
fi
if ! "$cli" build "$bunny" --backend cuda >"$out/probe.txt" 2>&1; then
  cat "$out/probe.txt" >&2
  die "the CUDA backend cannot run here (no usable GPU, or a driver older than the toolkit that built it?)"
fi

# ---------------------------------------------------------------------------------------------
step "GPU tests"
# On failure the failing tests' lines, or the log's end when there are none (a crash, a CUDA
# error before GoogleTest reports): `|| true`, so that set -e cannot end the script before die.
"$tests" --gtest_filter='Cuda*:*.Cuda*' >"$out/tests.txt" 2>&1 || {
  { grep -B2 -A20 "FAILED\|Failure" "$out/tests.txt" || tail -60 "$out/tests.txt"; } | head -200 >&2 || true
  die "GPU tests (full log: $out/tests.txt)"
}
grep -E "^\[==========\]|^\[  PASSED|^\[  SKIPPED \] [0-9]" "$out/tests.txt" || true
if grep -q "no CUDA device" "$out/tests.txt"; then die "GPU tests skipped although a device was found"; fi

# ---------------------------------------------------------------------------------------------
step "--backend reaches Options::backend"
for b in cpu cuda auto; do
  json=$("$cli" build "$bunny" --backend "$b" --json) || die "hlbvh build --backend $b"
  got=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["backend"])' "$json")
  want=$b
  [ "$b" = auto ] && want=cuda
  echo "--backend $b -> stats.backend $got"
  [ "$got" = "$want" ] || die "--backend $b built on $got, expected $want"
done

# ---------------------------------------------------------------------------------------------
step "timings (--repeat $repeat) and GPU == CPU"
# name|file|extra CLI arguments
cases=("bunny|$bunny|")
shopt -s nullglob
for f in "$root"/.meshes/*; do
  [ -f "$f" ] && cases+=("$(basename "$f")|$f|")
done
shopt -u nullglob
cases+=("bunny x$tile (tiled)|$bunny|--tile $tile")

results=$out/results.jsonl
: >"$results"
for c in "${cases[@]}"; do
  IFS='|' read -r name file extra <<<"$c"
  echo "-- $name"
  # shellcheck disable=SC2086  # $extra is a list of arguments
  "$cli" build "$file" $extra --backend cuda --repeat "$repeat" --json --out "$out/gpu.bvh" >"$out/gpu.json" ||
    die "hlbvh build $name --backend cuda"
  # shellcheck disable=SC2086
  "$cli" build "$file" $extra --backend cpu --repeat 1 --json --out "$out/cpu.bvh" >"$out/cpu.json" ||
    die "hlbvh build $name --backend cpu"
  same=no
  cmp -s "$out/cpu.bvh" "$out/gpu.bvh" && same=yes
  python3 - "$name" "$same" "$out/gpu.json" "$out/cpu.json" >>"$results" <<'EOF'
import json, sys
name, same, gpu, cpu = sys.argv[1], sys.argv[2], json.load(open(sys.argv[3])), json.load(open(sys.argv[4]))
print(json.dumps({"name": name, "same": same, "gpu": gpu, "cpu_build_ms": cpu["build_ms"]}))
EOF
  rm -f "$out/gpu.bvh" "$out/cpu.bvh"
done

# ---------------------------------------------------------------------------------------------
step "results (GPU: median of $repeat builds; upload/download are the host<->device copies of hlbvh::build)"
python3 - "$results" <<'EOF' | tee "$out/table.txt"
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
stages = []
for r in rows:
    for s in r["gpu"]["stages_ms"]:
        if s not in stages:
            stages.append(s)
short = {"upload": "upld", "prepare": "prep", "morton": "mort", "sort": "sort", "clusters": "clus",
         "emit_bottom": "emitB", "bounds_bottom": "bndB", "emit_top": "emitT", "bounds_top": "bndT",
         "finalize": "fin", "download": "dnld"}
head = ["mesh", "triangles"] + [short.get(s, s) for s in stages] + \
       ["total ms", "kernels ms", "Mtris/s", "Mtris/s kern", "B/tri", "CPU ms", "GPU==CPU"]
table = []
for r in rows:
    g = r["gpu"]
    st = g["stages_ms"]
    kern = sum(v for k, v in st.items() if k not in ("upload", "download"))
    tris = g["triangles"]
    table.append([r["name"], f"{tris:,}"] + [f"{st.get(s, 0):.3f}" for s in stages] +
                 [f"{g['build_ms']:.3f}", f"{kern:.3f}", f"{g['mtris_per_s']:.1f}",
                  f"{tris / kern / 1e3:.1f}" if kern > 0 else "-", f"{g['peak_bytes_per_triangle']:.1f}",
                  f"{r['cpu_build_ms']:.1f}", r["same"]])
width = [max(len(h), *(len(t[i]) for t in table)) for i, h in enumerate(head)]
print("  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(head, width))))
for t in table:
    print("  ".join(v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(t, width))))
print("(stage columns: " + ", ".join(f"{short.get(s, s)}={s}" for s in stages) + ")")
print("(each stage column is that stage's median over the runs, so they need not add up to total ms,"
      " the median build; kernels ms is the sum of the stage medians without the copies)")
EOF

# ---------------------------------------------------------------------------------------------
step "compute-sanitizer"
sanitizer=$(command -v compute-sanitizer || true)
[ -z "$sanitizer" ] && [ -x /usr/local/cuda/bin/compute-sanitizer ] && sanitizer=/usr/local/cuda/bin/compute-sanitizer
[ -n "$sanitizer" ] || die "compute-sanitizer not found"
# Each on the CLI building the bunny (a warm-up and one timed build: a few hundred launches);
# memcheck also on the 30-bit path with 64 bins and leaves of one (other kernels, larger frames),
# and on the tests that fail allocations on purpose and build on a user stream.
sanitize() {  # name, then the command
  local name=$1
  shift
  echo "-- $name"
  local rc=0
  timeout 120 "$sanitizer" --error-exitcode 99 "$@" >"$out/sanitizer-$name.txt" 2>&1 || rc=$?
  if [ "$rc" != 0 ]; then
    tail -40 "$out/sanitizer-$name.txt" >&2
    local why="exit $rc"
    [ "$rc" = 124 ] && why="timed out"
    failed+=("compute-sanitizer $name ($why; log sanitizer-$name.txt)")
  fi
  grep -E "ERROR SUMMARY|RACECHECK SUMMARY" "$out/sanitizer-$name.txt" || true
}
sanitize memcheck --tool memcheck "$cli" build "$bunny" --backend cuda
sanitize memcheck-30bit --tool memcheck "$cli" build "$bunny" --backend cuda --morton-bits 30 --sah-bins 64 \
  --max-leaf-size 1
sanitize memcheck-tests --tool memcheck "$tests" \
  --gtest_filter='CudaTest.OutOfMemoryThrowsAndFreesEverything:CudaTest.DeviceBoxesOnAUserStream'
sanitize racecheck --tool racecheck "$cli" build "$bunny" --backend cuda
sanitize synccheck --tool synccheck "$cli" build "$bunny" --backend cuda
sanitize initcheck --tool initcheck "$cli" build "$bunny" --backend cuda


if [ ${#failed[@]} -gt 0 ]; then die "${failed[*]}"; fi
if grep -q '"same": "no"' "$results"; then die "a GPU tree differs from the CPU tree (GPU==CPU: no above)"; fi
echo
echo "gpu-check: OK ($SECONDS s)"
