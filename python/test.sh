#!/usr/bin/env bash
# The Python module's tests: a virtualenv with the pinned packages
# (requirements-dev.txt, from PyPI), the module built into it by maturin
# with the workspace's dev profile (reusing `cargo build`'s artifacts), then
# pytest, and mypy --strict over the package and examples/python (its
# annotations and _native.pyi are part of its API). The tests run the `testbed` binary too:
# `cargo build` first (the README's commands do). The venv is python/venv.sh's,
# in target/python-venv.
set -euo pipefail
cd "$(dirname "$0")"
venv=${EXO_TESTBED_VENV:-../target/python-venv}
./venv.sh
export VIRTUAL_ENV
VIRTUAL_ENV=$(cd "$venv" && pwd)
# The module is an abi3 build (_native.abi3.so); a version-tagged one left
# from an older build (_native.cpython-3XX-….so) would be imported before it.
rm -f exo_testbed/_native.cpython-*.so
PATH="$VIRTUAL_ENV/bin:$PATH" maturin develop -q
# -rs: every skipped test says why (the live Rerun tests without the SDK).
"$venv/bin/python" -m pytest -q -rs tests "$@"
"$venv/bin/python" -m mypy --strict exo_testbed ../examples/python
