#!/usr/bin/env bash
# Build the 2024 League of Robot Runners Start-Kit (github.com/MAPF-Competition/Start-Kit, tag v2.1.2, the
# last 2024 release; MIT), whose default planner and scheduler are the peer on the 2024 Test Round problems
# (`lifelong -i P -o OUT -s STEPS`, steps from simulation_time.json).
#
# None of its code enters this repository. The script fetches nothing: give it a source folder of that tag
# (a clone checked out at v2.1.2, or `git archive v2.1.2 | tar -x -C SK24`). It builds SK24/build/lifelong,
# the C++ track only, as the kit's compile.sh does (-DPYTHON=false), so pybind11 is not needed.
#
# It applies startkit2024.patch first. v2.1.2 parses --evaluationMode but never uses it; the patch adds a replay:
# `lifelong -i P -o OUT -s STEPS -m true -e FILE` runs the kit's own simulator and task manager on FILE's
# actualPaths and actualSchedule (another planner's output) and writes what they make of it, which
# bench/lorr2024.py --check compares with FILE field by field. Without -m the kit's default planner and
# scheduler run, unchanged.
#
#   bash bench/peers/build_startkit2024.sh SK24
#   export FLEET_STARTKIT2024=SK24/build/lifelong
#
# Needs cmake, a C++17 compiler and Boost (Debian: apt-get install -y cmake g++ libboost-all-dev). Environment:
# STARTKIT_JOBS (make -j, default 2), STARTKIT_BUILD_TIMEOUT (seconds for cmake and make each; default 1800).
set -euo pipefail

SRC=${1:-}
if [[ -z "$SRC" || ! -f "$SRC/CMakeLists.txt" || ! -f "$SRC/src/TaskManager.cpp" \
      || ! -f "$SRC/default_planner/scheduler.cpp" ]]; then
  echo "usage: bash bench/peers/build_startkit2024.sh SK24: SK24 is a Start-Kit v2.1.2 source folder" \
       "(with CMakeLists.txt, src/TaskManager.cpp, default_planner/scheduler.cpp); got '${SRC}'" >&2
  exit 2
fi
if [[ -f "$SRC/version.txt" && "$(tr -d '[:space:]' < "$SRC/version.txt")" != 2.1.* ]]; then
  echo "$SRC: version.txt says $(cat "$SRC/version.txt"), not 2.1.x (the 2024 kit)" >&2
  exit 2
fi
for tool in cmake make c++ patch; do
  command -v "$tool" > /dev/null || { echo "$tool is missing (Debian: apt-get install -y cmake g++ make patch)" >&2; exit 2; }
done
HERE=$(cd "$(dirname "$0")" && pwd)
if grep -q 'ReplayEntry' "$SRC/src/Evaluation.cpp"; then
  echo "$SRC: already patched"
elif ! patch -p1 -d "$SRC" --dry-run < "$HERE/startkit2024.patch" > /dev/null; then
  echo "$SRC: startkit2024.patch does not apply (is it the v2.1.2 source, unchanged?)" >&2
  exit 1
else
  patch -p1 -d "$SRC" < "$HERE/startkit2024.patch"
fi
JOBS=${STARTKIT_JOBS:-2}
LIMIT=${STARTKIT_BUILD_TIMEOUT:-1800}
mkdir -p "$SRC/build"
timeout "$LIMIT" cmake -S "$SRC" -B "$SRC/build" -DPYTHON=false -DCMAKE_BUILD_TYPE=Release > "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
timeout "$LIMIT" nice -n 19 make -C "$SRC/build" -j "$JOBS" lifelong >> "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
echo "built $SRC/build/lifelong; run the benchmarks with: export FLEET_STARTKIT2024=$(cd "$SRC" && pwd)/build/lifelong"
