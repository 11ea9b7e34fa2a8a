#!/usr/bin/env bash
# Build the 2026 League of Robot Runners Start-Kit (github.com/MAPF-Competition/Start-Kit, tag v3.1.0; MIT)
# as the peer of bench/lorr.py --start-kit, which runs its default planner (`lifelong -i P -o OUT -s TICKS`).
#
# None of its code enters this repository. The script fetches nothing: give it a source folder of that tag
# (a clone checked out at v3.1.0, or `git archive v3.1.0 | tar -x -C SK`). It builds SK/build/lifelong
# unchanged. The kit links pybind11's embedded interpreter: the script makes a virtual environment
# SK/build/venv with pybind11 (`pip install pybind11`, from the package index) unless PYBIND11_PYTHON names
# a Python that has it.
#
#   bash bench/peers/build_startkit.sh SK
#   export FLEET_STARTKIT=SK/build/lifelong
#
# Needs cmake, a C++17 compiler, Boost and Python's headers (Debian: apt-get install -y cmake g++
# libboost-all-dev python3-dev python3-venv). Environment: STARTKIT_JOBS (make -j, default 2),
# STARTKIT_BUILD_TIMEOUT (seconds for cmake and make each; default 1800), PYBIND11_PYTHON.
set -euo pipefail

SRC=${1:-}
if [[ -z "$SRC" || ! -f "$SRC/CMakeLists.txt" || ! -f "$SRC/src/Simulator.cpp" || ! -d "$SRC/default_planner" ]]; then
  echo "usage: bash bench/peers/build_startkit.sh SK: SK is a Start-Kit v3.1.0 source folder" \
       "(with CMakeLists.txt, src/Simulator.cpp, default_planner/); got '${SRC}'" >&2
  exit 2
fi
for tool in cmake make c++; do
  command -v "$tool" > /dev/null || { echo "$tool is missing (Debian: apt-get install -y cmake g++ make)" >&2; exit 2; }
done
mkdir -p "$SRC/build"
PY=${PYBIND11_PYTHON:-}
if [[ -z "$PY" ]]; then
  PY="$SRC/build/venv/bin/python"
  if [[ ! -x "$PY" ]] || ! "$PY" -c 'import pybind11' 2> /dev/null; then
    python3 -m venv "$SRC/build/venv" && "$SRC/build/venv/bin/pip" install -q pybind11 \
      || { echo "could not make $SRC/build/venv with pybind11 (set PYBIND11_PYTHON to a Python that has it)" >&2; exit 1; }
  fi
fi
PYBIND11_DIR=$("$PY" -c 'import pybind11; print(pybind11.get_cmake_dir())') \
  || { echo "$PY cannot import pybind11" >&2; exit 2; }
JOBS=${STARTKIT_JOBS:-2}
LIMIT=${STARTKIT_BUILD_TIMEOUT:-1800}
timeout "$LIMIT" cmake -S "$SRC" -B "$SRC/build" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTS=OFF \
  -Dpybind11_DIR="$PYBIND11_DIR" -DPYTHON_EXECUTABLE="$PY" > "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
timeout "$LIMIT" nice -n 19 make -C "$SRC/build" -j "$JOBS" lifelong >> "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
echo "built $SRC/build/lifelong; run the benchmarks with: export FLEET_STARTKIT=$(cd "$SRC" && pwd)/build/lifelong"
