#!/usr/bin/env bash
# The virtualenv the Python module's tests run in (python/test.sh's), with
# the pinned packages of requirements-dev.txt from PyPI: made if missing,
# brought to the pins if not. Kept in target/python-venv, or
# $EXO_TESTBED_VENV. `.ci/run` makes it while cargo builds.
set -euo pipefail
cd "$(dirname "$0")"
venv=${EXO_TESTBED_VENV:-../target/python-venv}
if [ ! -x "$venv/bin/python" ]; then
  mkdir -p "$(dirname "$venv")"
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r requirements-dev.txt
