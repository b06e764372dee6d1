#!/usr/bin/env bash
# Peak resident memory and wall time of every command on a 1-hour, 11-channel, 4 kHz float WAV
# (634 MB of samples), each measured by /usr/bin/time -v, one after the other:
#   analyze, diagnose --no-report (library built into a fresh cache), diagnose with its report
#   (library from that cache), monitor of two such files (a second one 10 s shorter, so that it is
#   not a duplicate), synth of the same duration, simulate of min(seconds, 60) s.
# The target is < 300 MB for each (docs/benchmarks.md has the figures).
# Usage: bash tools/memory_1h.sh [seconds]   (default 3600; synth of 3600 s takes ~6 min)
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-3600}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-1}" cargo build --release --quiet --bin axlediag --example long_recording
bin=target/release/axlediag
target/release/examples/long_recording "$tmp/hour.wav" "$secs" >/dev/null
mkdir -p "$tmp/folder"
cp "$tmp/hour.wav" "$tmp/folder/a.wav"
cp "$tmp/hour.toml" "$tmp/folder/a.toml"
target/release/examples/long_recording "$tmp/folder/b.wav" "$((secs > 20 ? secs - 10 : secs))" >/dev/null
ls -l "$tmp/hour.wav"
sim_s=$((secs < 60 ? secs : 60))

measure() {
  local name=$1
  shift
  /usr/bin/time -v -o "$tmp/$name.time" "$@" >"$tmp/$name.out" 2>&1 || {
    echo "$name failed:"
    tail -5 "$tmp/$name.out"
  }
  local kb wall
  kb=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$tmp/$name.time")
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$tmp/$name.time")
  printf '%-22s %6d MB  %s\n' "$name" "$((kb / 1024))" "$wall"
}

printf '%-22s %9s  %s\n' command "peak RSS" "wall (h:mm:ss or m:ss)"
measure analyze $bin analyze "$tmp/hour.wav" --no-plots --out "$tmp/analyze"
measure diagnose-no-report $bin diagnose "$tmp/hour.wav" --no-report --cache "$tmp/cache" --out "$tmp/d1"
measure diagnose $bin diagnose "$tmp/hour.wav" --cache "$tmp/cache" --out "$tmp/d2"
measure monitor-2-files $bin monitor "$tmp/folder" --db "$tmp/history.sqlite" --cache "$tmp/cache"
measure "simulate-${sim_s}s" $bin simulate --duration-s "$sim_s" --no-lyapunov --out "$tmp/sim"
measure "synth-${secs}s" $bin synth --duration-s "$secs" --cycle drive-coast-float --out "$tmp/synth"
