#!/usr/bin/env bash
# Runs the three whole-product commands on the bundled data and keeps everything they write and
# print, so two builds can be compared with tools/compare_outputs.py:
#
#   tools/reference_outputs.sh target/release/axlediag /tmp/before
#   (change the code, rebuild)
#   tools/reference_outputs.sh target/release/axlediag /tmp/after
#   tools/compare_outputs.py /tmp/before /tmp/after
#
# The signature cache goes to <out>/cache (built afresh), so both runs compute everything.
set -euo pipefail
bin=$(realpath "$1")
out=$(realpath -m "$2")
cd "$(dirname "$0")/.."
rm -rf "$out"
mkdir -p "$out"
export AXLEDIAG_CACHE="$out/cache"
"$bin" diagnose data/ --out "$out/diagnose" > "$out/diagnose.txt" 2>&1 || true
"$bin" diagnose data/severe_2304rpm_76nm_dcf.wav --out "$out/diagnose-one" > "$out/diagnose-one.txt" 2>&1 || true
"$bin" analyze data/ --out "$out/analyze" > "$out/analyze.txt" 2>&1 || true
"$bin" compare data/moderate_2304rpm_76nm_dcf.wav --backlash-mm 0.1 --out "$out/compare" > "$out/compare.txt" 2>&1 || true
"$bin" paper --out "$out/paper" > "$out/paper.txt" 2>&1 || true
# The cache files name the library key; they are compared too (same key → same bytes).
echo "wrote $out"
