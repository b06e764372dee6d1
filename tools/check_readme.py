#!/usr/bin/env python3
"""Checks that the README's quoted output of the main job is what the program prints.

Runs `axlediag diagnose data/` (the binary built by `cargo build --release`) into a temporary
folder and compares every row the README quotes from it, except the calibration line's timing
(the first run identifies the axle; a rerun reads it from the cache). Standard library only.
Usage, from the repository root:  python3 tools/check_readme.py
Exit 0 when every quoted row is printed as quoted, 1 otherwise (the differing rows are shown).
"""
import re
import subprocess
import sys
import tempfile

readme = open("README.md", encoding="utf-8").read()
start = readme.index("```\nrecording ")
block = readme[start + 4 : readme.index("```", start + 4)].splitlines()
with tempfile.TemporaryDirectory() as out:
    run = subprocess.run(
        ["target/release/axlediag", "diagnose", "data/", "--out", out],
        capture_output=True,
        text=True,
    )
printed = run.stdout.splitlines()
calibration = re.compile(r" identified (in [0-9.]+ s|\(cached\)) → .*$")
bad = []
checked = 0
for row in block:
    if not row.strip() or row.startswith("…"):
        continue
    checked += 1
    if row.split()[0].startswith("calibration_"):
        want = calibration.sub("", row)
        ok = any(calibration.sub("", p) == want for p in printed)
    else:
        ok = row in printed
    if not ok:
        bad.append(row)
if bad:
    print("README rows the program does not print:")
    print("\n".join(bad))
    print("\nprinted:")
    print("\n".join(printed))
    sys.exit(1)
print(f"README: all {checked} quoted lines of `diagnose data/` match the program's output")
