#!/usr/bin/env bash
# Reports in a browser: installs Debian's Chromium, writes the report.html of a
# run and of a sweep with `vbi report`, and runs tests/tests/report.rs with
# VBI_CHROMIUM set (each page loads headless without a console message, every
# figure decoded); saves screenshots of both in target/ci-report/
# (VBI_UPDATE_DOCS=1 copies them to docs/report-run.png, docs/report-sweep.png).
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
if ! command -v chromium >/dev/null; then
  $SUDO apt-get update -qq || true
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi
export VBI_CHROMIUM="$(command -v chromium)"
"$VBI_CHROMIUM" --version

echo "== report: the browser tests (vbi and the slave processes its sweeps start)"
cargo build -q -p orchestrator -p vehicle-proc -p bridge-proc --bins
cargo test -q -p vbi-tests --test report

echo "== report: screenshots of a run and a sweep report"
cargo build -q -p orchestrator
D="$TARGET/ci-report"
rm -rf "$D" && mkdir -p "$D"
"$TARGET/debug/vbi" run scenarios/quickstart-rough.toml --out "$D/run" --transport inproc >/dev/null
"$TARGET/debug/vbi" report "$D/run"
"$TARGET/debug/vbi" sweep scenarios/sweep-quickstart.toml --out "$D/sweep" --jobs 2 >/dev/null
"$TARGET/debug/vbi" report "$D/sweep"
shot() { # page, png
  local profile; profile=$(mktemp -d)
  "$VBI_CHROMIUM" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars --window-size=1200,2600 \
    --screenshot="$2" "file://$1" 2>/dev/null
  rm -rf "$profile"
  [ -s "$2" ] || { echo "report: no screenshot of $1"; exit 1; }
}
shot "$D/run/report.html" "$D/report-run.png"
shot "$D/sweep/report.html" "$D/report-sweep.png"
ls -l "$D"/report-*.png
# VBI_UPDATE_DOCS=1 refreshes the screenshots committed under docs/.
if [ "${VBI_UPDATE_DOCS:-0}" = 1 ]; then cp "$D"/report-run.png "$D"/report-sweep.png docs/; fi
echo "== report: done (VBI_CHROMIUM=$VBI_CHROMIUM)"
