#!/usr/bin/env bash
# The Python package's tests, as .ci/run runs them: builds and installs the package the way a
# user does (`pip install ./crates/fingertrack-python`: pip fetches maturin from PyPI and builds
# the abi3 wheel) into a virtual environment under target/, then runs its pytest suite, which
# compares the arrays with the JSON Lines of the `fingertrack` command line (built here first).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -p fingertrack
VENV=target/python-venv
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check pytest==9.2.0 numpy==2.4.6 matplotlib==3.11.2  # matplotlib: docs/python.md's example
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps ./crates/fingertrack-python
FINGERTRACK_BIN="$PWD/target/release/fingertrack" "$VENV/bin/python" -m pytest -q -p no:cacheprovider crates/fingertrack-python/tests "$@"
