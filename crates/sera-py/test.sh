#!/usr/bin/env bash
# Builds the `sera` wheel (maturin), installs it into a fresh virtual environment and runs
# the Python tests against the release binary (`cargo build --release` first).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${SERA_PY_VENV:-$root/target/py-venv}"
rm -rf "$venv" "$root/target/wheels"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check "maturin>=1.5,<2" numpy pytest pybullet
# The library crates' build is shared with the workspace's (same target directory).
(cd "$here" && CARGO_TARGET_DIR="$root/target" "$venv/bin/maturin" build --release --quiet --out "$root/target/wheels")
"$venv/bin/pip" install --quiet --disable-pip-version-check "$root"/target/wheels/sera-*.whl
cd "$root/target" && SERA_BIN="$root/target/release/sera" "$venv/bin/python" -m pytest -q "$here/tests"
