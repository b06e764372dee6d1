#!/usr/bin/env bash
# Renders a diagnosis report in headless Chromium and checks the screenshot is a real page.
#   tools/report_screenshot.sh [axlediag binary] [output folder]
# Used by .ci/run; needs `chromium` (Debian package) and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/debug/axlediag}
out=${2:-target/report-check}
rm -rf "$out"
mkdir -p "$out"
"$bin" diagnose data/light_2304rpm_76nm_dcf.wav --out "$out" --cache "$out/cache"
page="file://$(realpath "$out/report.html")"
# The page must open from disk with no server and no network.
chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --disable-dev-shm-usage \
  --window-size=1200,5200 --screenshot="$out/report.png" "$page" 2>"$out/chromium.log" \
  || { cat "$out/chromium.log"; exit 1; }
python3 tools/check_png.py "$out/report.png"
echo "report screenshot: $out/report.png"
