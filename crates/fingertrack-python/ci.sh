#!/usr/bin/env bash
# The Python package's tests, as .ci/run runs them: builds and installs the package the way a
# user does (`pip install ./crates/fingertrack-python`: pip fetches maturin from PyPI and builds
# the abi3 wheel) into target/python-ci (pip --target, no virtual environment needed), then runs
# its pytest suite, which compares the arrays with the JSON Lines of the `fingertrack` command
# line (built here first). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -p fingertrack
PY=target/python-ci
pip() { python3 -m pip install --quiet --disable-pip-version-check --no-warn-script-location --no-warn-conflicts --root-user-action=ignore --upgrade --target "$PY" "$@"; }
# Test dependencies (matplotlib: docs/python.md's example).
pip pytest==9.2.0 numpy==2.4.6 matplotlib==3.11.2
# The package itself, rebuilt every time, in its own target directory (maturin's build flags
# differ from cargo's: sharing target/release would make each rebuild the other's crates).
CARGO_TARGET_DIR="$PWD/target/python-build" pip --no-deps --force-reinstall ./crates/fingertrack-python
export PYTHONPATH="$PWD/$PY" PYTHONDONTWRITEBYTECODE=1
FINGERTRACK_BIN="$PWD/target/release/fingertrack" python3 -m pytest -q -p no:cacheprovider crates/fingertrack-python/tests "$@"
