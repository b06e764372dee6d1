#!/usr/bin/env bash
# Peak memory of a block-wise `analyze` of a 1-hour, 11-channel, 4 kHz float WAV (634 MB of samples).
# Issues 3, 4 and 7 ask for < 300 MB. Usage: bash tools/memory_1h.sh [seconds]   (default 3600)
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-3600}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo build --release --quiet
cargo run --release --quiet --example long_recording -- "$tmp/hour.wav" "$secs"
ls -l "$tmp/hour.wav"
/usr/bin/time -v target/release/axlediag analyze "$tmp/hour.wav" --no-plots --out "$tmp/out" 2>"$tmp/time.txt" | tail -3
grep -E "Maximum resident set size|Elapsed \(wall clock\)|User time" "$tmp/time.txt"
