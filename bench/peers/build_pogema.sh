#!/usr/bin/env bash
# Make POGEMA's virtual environment (github.com/AIRI-Institute/pogema, MIT), the peer of bench/env.py: a
# venv with pogema 1.4.0 from the package index (`pip install pogema==1.4.0`), apart from fleet's own, since
# POGEMA pins its own versions (pydantic 1 among them).
#
# Give it the folder to make the venv in (it must not hold anything else); bench/env.py finds the venv at
# $POGEMA_VENV, else at ~/.cache/fleet/pogema-venv (it makes that one itself when it is missing).
#
#   bash bench/peers/build_pogema.sh VENV
#   export POGEMA_VENV=VENV
#
# Needs python3 with venv (Debian: apt-get install -y python3-venv) and the package index. Environment:
# POGEMA_PYTHON (the Python to make the venv with; default python3).
set -euo pipefail

VENV=${1:-}
if [[ -z "$VENV" ]]; then
  echo "usage: bash bench/peers/build_pogema.sh VENV: VENV is the folder to make POGEMA's virtual environment in" >&2
  exit 2
fi
if [[ -e "$VENV" && ! -x "$VENV/bin/python" ]] && [[ -n "$(ls -A "$VENV" 2> /dev/null)" ]]; then
  echo "$VENV holds something that is not a virtual environment; give an empty or new folder" >&2
  exit 2
fi
PY=${POGEMA_PYTHON:-python3}
[[ -x "$VENV/bin/python" ]] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q pogema==1.4.0
"$VENV/bin/python" -c 'import pogema; print("pogema", pogema.__version__)'
echo "made $VENV; run the benchmark with: export POGEMA_VENV=$(cd "$VENV" && pwd)"
