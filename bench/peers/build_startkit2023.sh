#!/usr/bin/env bash
# Build the 2023 League of Robot Runners Start-Kit (github.com/MAPF-Competition/Start-Kit, tag v1.1.5, also
# tagged 2023-archive; MIT), patched so that it replays an output file, as bench/lorr.py --replay runs it.
#
# None of its code enters this repository. The script fetches nothing: give it a source folder of that tag
# (a clone checked out at v1.1.5, or `git archive v1.1.5 | tar -x -C SK23`). It applies startkit2023.patch
# (beside this script) there and builds SK23/build/lifelong. As shipped, v1.1.5's --evaluationMode checks
# nothing: its DummyPlanner reads the key "Planner Paths" (the files have "plannerPaths") and declares
# plan(int), which does not override the simulator's plan(int, std::vector<Action>&), so the kit's own
# planner runs instead and nothing is written. The patch fixes those two lines and adds --evaluationOutput
# FILE, which saves the replay with the kit's own saveResults.
#
#   bash bench/peers/build_startkit2023.sh SK23
#   export FLEET_STARTKIT2023=SK23/build/lifelong
#
# Needs cmake, a C++17 compiler and Boost (Debian: apt-get install -y cmake g++ libboost-all-dev). Environment:
# STARTKIT_JOBS (make -j, default 2), STARTKIT_BUILD_TIMEOUT (seconds for cmake and make each; default 1800).
set -euo pipefail

SRC=${1:-}
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [[ -z "$SRC" || ! -f "$SRC/src/Evaluation.cpp" || ! -f "$SRC/inc/Evaluation.h" || ! -f "$SRC/src/driver.cpp" ]]; then
  echo "usage: bash bench/peers/build_startkit2023.sh SK23: SK23 is a Start-Kit v1.1.5 source folder" \
       "(with src/Evaluation.cpp, inc/Evaluation.h, src/driver.cpp); got '${SRC}'" >&2
  exit 2
fi
for tool in cmake make c++ patch; do
  command -v "$tool" > /dev/null || { echo "$tool is missing (Debian: apt-get install -y cmake g++ make patch)" >&2; exit 2; }
done
if grep -q '"plannerPaths"' "$SRC/src/Evaluation.cpp"; then
  echo "$SRC: already patched"
elif ! patch -p1 -d "$SRC" --dry-run < "$HERE/startkit2023.patch" > /dev/null; then
  echo "$SRC: startkit2023.patch does not apply (is it the v1.1.5 source, unchanged?)" >&2
  exit 1
else
  patch -p1 -d "$SRC" < "$HERE/startkit2023.patch"
fi
JOBS=${STARTKIT_JOBS:-2}
LIMIT=${STARTKIT_BUILD_TIMEOUT:-1800}
mkdir -p "$SRC/build"
timeout "$LIMIT" cmake -S "$SRC" -B "$SRC/build" -DCMAKE_BUILD_TYPE=Release > "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
timeout "$LIMIT" nice -n 19 make -C "$SRC/build" -j "$JOBS" lifelong >> "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
echo "built $SRC/build/lifelong; run the benchmarks with: export FLEET_STARTKIT2023=$(cd "$SRC" && pwd)/build/lifelong"
