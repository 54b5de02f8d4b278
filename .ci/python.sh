#!/usr/bin/env bash
# The Python package (vbi-bridge, import vbi_bridge): builds the abi3 wheel once
# in release (maturin, from PyPI) with the slave binaries inside, installs it
# into a fresh venv with pytest, and runs python/tests — results equal to the
# `vbi` CLI bit for bit, the docs/python.md example included.
# Leaves the venv in target/py-venv (VBI_PYTHON for tests/tests/python.rs).
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
started=$SECONDS

echo "== python: slave binaries and the CLI to compare with (release)"
cargo build --release -p vehicle-proc -p bridge-proc -p orchestrator
BIN=python/pysrc/vbi_bridge/bin
rm -rf "$BIN" && mkdir -p "$BIN"
for b in vehicle-proc bridge-proc; do
  cp "$TARGET/release/$b" "$BIN/$b"
  strip --strip-debug "$BIN/$b" 2>/dev/null || true
  chmod 755 "$BIN/$b"
done

echo "== python: maturin (build venv) and the wheel"
python3 -m venv "$TARGET/py-build-venv"
"$TARGET/py-build-venv/bin/pip" install -q --upgrade pip
"$TARGET/py-build-venv/bin/pip" install -q "maturin>=1.9,<2"
rm -rf "$TARGET/wheels"
"$TARGET/py-build-venv/bin/maturin" build --release -m python/Cargo.toml --out "$TARGET/wheels"
WHEEL=$(ls "$TARGET"/wheels/vbi_bridge-*.whl)
echo "wheel: $WHEEL ($(du -h "$WHEEL" | cut -f1))"
python3 -m zipfile -l "$WHEEL" | grep -E "bin/(vehicle|bridge)-proc|_native" 

echo "== python: fresh venv, pip install of the wheel"
rm -rf "$TARGET/py-venv"
python3 -m venv "$TARGET/py-venv"
PY="$TARGET/py-venv/bin/python"
"$PY" -m pip install -q --upgrade pip
"$PY" -m pip install -q "$WHEEL" pytest
"$PY" -c "import vbi_bridge as v; print('vbi_bridge', v.__version__, v.slave_binaries())"

echo "== python: pytest (NumPy structured arrays; pandas absent)"
VBI_BIN="$TARGET/release/vbi" "$PY" -m pytest -q python/tests -p no:cacheprovider

echo "== python: the same tests with pandas installed (DataFrames)"
"$PY" -m pip install -q pandas
VBI_BIN="$TARGET/release/vbi" "$PY" -m pytest -q python/tests -p no:cacheprovider

echo "== python: done in $((SECONDS - started)) s (VBI_PYTHON=$PY)"
