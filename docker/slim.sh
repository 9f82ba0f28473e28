#!/bin/sh
# Removes from the virtual environment at $1 what the stack never loads, for the Docker image's
# second stage (Dockerfile). Each step says what goes and about how much it weighed (du, MB); the
# last step imports what the stack and the ground tools in the image use, so a removal that went
# too far fails the build, not a container.
set -eu
venv=$1
site=$(echo "$venv"/lib/python3*/site-packages)

# lxml (12) serves pymavlink's code generator only; then the installers (pip 14, setuptools 7):
# nothing is installed into the image after this.
"$venv/bin/python" -m pip uninstall -y -q lxml
"$venv/bin/python" -m pip uninstall -y -q pip setuptools 2>/dev/null || true

# The libraries' own test suites (numpy 17, scipy 32, numba 16), numba's GPU target (6), numpy's
# build helpers (2; not f2py: scipy.linalg imports it).
find "$site/numpy" "$site/scipy" "$site/numba" -type d -name tests -prune -exec rm -rf {} +
rm -rf "$site/numba/cuda" "$site/numpy/distutils"

# scipy's subpackages that neither scipy.optimize (the trim) nor scipy.stats (Monte Carlo
# reports) imports (22): file formats, signal processing, clustering, ODR, sample data.
for p in io signal odr datasets misc cluster fftpack differentiate; do rm -rf "$site/scipy/$p"; done

# pymavlink's other dialects (88 with their bytecode, for MAVLink 1 and 2) and their XML: the
# stack speaks ardupilotmega, a module that holds common and minimal in itself, and mavutil (the
# ground tools' client) starts in "all", its default.
for v in v10 v20; do
  find "$site/pymavlink/dialects/$v" -maxdepth 1 \( -name '*.py' ! -name __init__.py ! -name ardupilotmega.py \
       ! -name all.py -o -name '*.xml' \) -delete
  rm -rf "$site/pymavlink/dialects/$v/__pycache__"
done
rm -rf "$site/pymavlink/message_definitions"

# Symbol tables of the compiled libraries (llvmlite 19 of its 173, numpy's, scipy's and numba's
# extensions 11): the code is needed, not the names. Not the libraries bundled in *.libs: their
# headers were rewritten by the wheels' repair tool, and strip breaks them.
find "$site" -name '*.so*' -type f ! -path '*.libs/*' -exec strip --strip-unneeded {} +

# C headers and Cython declarations, for building against these libraries, not running them.
find "$site" \( -name '*.pxd' -o -name '*.pyi' -o -name '*.h' -o -name '*.c' \) -delete
find "$site" -type d -name include -path '*numpy*' -prune -exec rm -rf {} +

"$venv/bin/python" -m compileall -q "$site/pymavlink/dialects"
"$venv/bin/python" -c "import scipy.optimize, scipy.stats, numba, pymavlink.mavutil; \
from pymavlink.dialects.v10 import ardupilotmega, all; from pymavlink.dialects.v20 import ardupilotmega, all; \
import sitl.simulator, autopilot.process, gcs_tools.__main__, analysis.montecarlo"
