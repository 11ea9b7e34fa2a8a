#!/usr/bin/env bash
# Build lacam3 (Okumura 2024, "Engineering LaCAM*"; github.com/Kei18/lacam3, MIT) as a peer for
# bench/oneshot.py and bench/lacam.py.
#
# None of its code enters this repository. The script fetches nothing: give it a lacam3 source folder
# (a clone, or `git archive` of a snapshot) and, where that folder lacks its argparse submodule
# (third_party/argparse: a snapshot has only the empty submodule folder), a source folder of
# github.com/p-ranav/argparse (header-only, MIT) to put there. It builds in LACAM3_SRC/build.
#
#   bash bench/peers/build_lacam3.sh LACAM3_SRC [ARGPARSE_SRC]
#   export FLEET_LACAM3=LACAM3_SRC/build/main
#
# Needs cmake and a C++17 compiler (Debian: apt-get install -y cmake g++). Environment: LACAM3_JOBS
# (make -j, default 2), LACAM3_BUILD_TIMEOUT (seconds for cmake and make each; default 1800).
set -euo pipefail

SRC=${1:-}
ARGPARSE=${2:-}
if [[ -z "$SRC" || ! -f "$SRC/CMakeLists.txt" || ! -d "$SRC/lacam3" ]]; then
  echo "usage: bash bench/peers/build_lacam3.sh LACAM3_SRC [ARGPARSE_SRC]: LACAM3_SRC is a lacam3 source folder" \
       "(with CMakeLists.txt and lacam3/); got '${SRC}'" >&2
  exit 2
fi
if [[ ! -f "$SRC/third_party/argparse/CMakeLists.txt" ]]; then
  if [[ -z "$ARGPARSE" || ! -f "$ARGPARSE/include/argparse/argparse.hpp" ]]; then
    echo "$SRC/third_party/argparse is empty (a snapshot without its submodule): give ARGPARSE_SRC," \
         "a p-ranav/argparse source folder (with include/argparse/argparse.hpp); got '${ARGPARSE}'" >&2
    exit 2
  fi
  mkdir -p "$SRC/third_party/argparse"
  cp -r "$ARGPARSE"/. "$SRC/third_party/argparse/"
fi
for tool in cmake make c++; do
  command -v "$tool" > /dev/null || { echo "$tool is missing (Debian: apt-get install -y cmake g++ make)" >&2; exit 2; }
done
JOBS=${LACAM3_JOBS:-2}
LIMIT=${LACAM3_BUILD_TIMEOUT:-1800}
timeout "$LIMIT" cmake -S "$SRC" -B "$SRC/build" -DCMAKE_BUILD_TYPE=Release > "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
timeout "$LIMIT" nice -n 19 make -C "$SRC/build" -j "$JOBS" main >> "$SRC/build.log" 2>&1 \
  || { tail -20 "$SRC/build.log" >&2; exit 1; }
echo "built $SRC/build/main; run the benchmarks with: export FLEET_LACAM3=$SRC/build/main"
