#!/usr/bin/env bash
# Reports in a browser: installs Debian's Chromium, writes the report.html of a
# run and of a sweep with `vbi report`, and runs tests/tests/report.rs with
# VBI_CHROMIUM set (each page loads headless without a console message, every
# figure decoded); saves a screenshot of the run report in target/ci-report/.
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

echo "== report: the browser tests"
cargo test -q -p vbi-tests --test report

echo "== report: screenshot of a run report"
cargo build -q -p orchestrator
D="$TARGET/ci-report"
rm -rf "$D" && mkdir -p "$D"
"$TARGET/debug/vbi" run scenarios/quickstart-rough.toml --out "$D/run" --transport inproc >/dev/null
"$TARGET/debug/vbi" report "$D/run"
PROFILE=$(mktemp -d)
"$VBI_CHROMIUM" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$PROFILE" --hide-scrollbars --window-size=1200,2600 \
  --screenshot="$D/report.png" "file://$D/run/report.html" 2>/dev/null
rm -rf "$PROFILE"
ls -l "$D/report.png"
echo "== report: done (VBI_CHROMIUM=$VBI_CHROMIUM)"
