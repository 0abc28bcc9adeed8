#!/usr/bin/env bash
# The Python bindings' tests: a fresh virtual environment in target/python-venv, the package
# built from python/ by pip (maturin, numpy from the package registry), then pytest. Needs the
# command line's release build (`cargo build --release`; `cargo test --release` makes it too),
# which the tests compare with.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "./python[ray]" pytest matplotlib
cargo build --release --quiet
"$venv/bin/python" -m pytest -q python/tests
