#!/usr/bin/env bash
# Make the Python environment PlanViz (github.com/MAPF-Competition/PlanViz, the League of Robot Runners'
# viewer, MIT) runs in, the peer of bench/planviz.py: a venv with PlanViz's requirements.txt (numpy, pandas,
# matplotlib, pillow, scipy, numba, at the versions it pins), apart from fleet's own. PlanViz is Python
# and Tk: nothing is compiled. It draws in a window, so the benchmark runs it under a virtual X display
# (Debian: apt-get install -y xvfb python3-tk).
#
# Give it PlanViz's source folder (a clone, or `git archive` of commit c03a1d6, with its script/ and
# requirements.txt) and the folder to make the venv in:
#
#   bash bench/peers/build_planviz.sh PLANVIZ_SRC VENV
#   export FLEET_PLANVIZ=PLANVIZ_SRC FLEET_PLANVIZ_PYTHON=VENV/bin/python
#
# Environment: PLANVIZ_PYTHON (the Python to make the venv with, one with tkinter; default python3).
set -euo pipefail

SRC=${1:-}
VENV=${2:-}
if [[ -z "$SRC" || -z "$VENV" || ! -f "$SRC/script/run.py" ]]; then
  echo "usage: bash bench/peers/build_planviz.sh PLANVIZ_SRC VENV: PLANVIZ_SRC is PlanViz's source folder" \
       "(with script/run.py), VENV the folder to make its virtual environment in" >&2
  exit 2
fi
"${PLANVIZ_PYTHON:-python3}" -c "import tkinter" || { echo "that Python has no tkinter (Debian: python3-tk)" >&2; exit 1; }
"${PLANVIZ_PYTHON:-python3}" -m venv "$VENV"
"$VENV/bin/pip" install -q -r "$SRC/requirements.txt"
echo "done: export FLEET_PLANVIZ=$SRC FLEET_PLANVIZ_PYTHON=$VENV/bin/python"
