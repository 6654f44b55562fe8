#!/usr/bin/env bash
# Builds everything and runs the whole test suite: the C++ tests, then the Python package's
# (built by pip through the same CMake project into a venv under build/, CUDA off).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j "$(nproc)"

# The Python package needs venv and the Python headers (Debian: python3-venv, python3-dev).
venv=build/venv
if ! python3 -c 'import ensurepip, os, sysconfig; assert os.path.exists(sysconfig.get_paths()["include"] + "/Python.h")' 2>/dev/null; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends python3-venv python3-dev >/dev/null
fi
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
# The build requirements live in the venv (--no-build-isolation): nanobind keeps one path, so the
# build tree of pyproject.toml (build/pip/) is reused from one run to the next, and ccache keys
# relative to the checkout (CCACHE_BASEDIR) let a fresh clone reuse the objects of an earlier one.
"$venv/bin/python" -m pip install -q --disable-pip-version-check numpy pytest hypothesis nanobind scikit-build-core
CCACHE_BASEDIR="$PWD" HLBVH_PIP_CUDA=0 \
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps ./
# From python/tests, so `import hlbvh` is the installed package, not the sources in python/.
(cd python/tests && "../../$venv/bin/python" -m pytest -q -p no:cacheprovider .)
