#!/usr/bin/env bash
# Installs everything envmotion's build, tests and examples need, from Debian 12 packages (root or sudo).
# Used by the README's first command and by .ci/run.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends \
  cmake make ninja-build g++-12 clang-14 libclang-rt-14-dev python3 pkg-config \
  libeigen3-dev libxsimd-dev doctest-dev libbenchmark-dev nlohmann-json3-dev libopenni2-dev \
  mono-mcs mono-runtime chromium \
  python3-numpy python3-torch python3-pytest python3-dev pybind11-dev python3-pybind11 libopenblas0-pthread \
  clang-format-14 g++-12-aarch64-linux-gnu
# (the Python side, docs/python.md: Debian's /usr/bin/python3 with numpy + torch for envmotion.train and
# its parity tests, pytest for tests/python, pybind11 + the Python headers for the envmotion_python module;
# OpenBLAS as libblas.so.3: Debian's torch calls the system BLAS, and the reference one made the
# PyTorch trainer 10x slower: 830 vs 8,500 frames/s at H = 256)
# (clang-format-14: ctest clang_format; g++-12-aarch64-linux-gnu: the arm64 NEON build check, ctest arm64_build)
# node + npm for the three.js outside-reader checks (the machine may already have a newer node).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  $SUDO apt-get install -y --no-install-recommends nodejs npm
fi
# three.js for view.html (docs/viewer.md), pinned with its hash in tools/viewer/package-lock.json, and
# bundled with the parts the page uses into tools/viewer/dist/three-viewer.js (the CLI inlines it into each page).
# chromium (above) is the browser the viewer test loads the pages in.
_viewer="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/viewer"
npm ci --no-audit --no-fund --prefix "$_viewer"
npm run --silent --prefix "$_viewer" bundle
