#!/usr/bin/env python3
"""Compare two output folders of axlediag file by file, masking what records elapsed time.

Used to check that a refactor leaves outputs identical:

    tools/compare_outputs.py out-before/ out-after/

JSON files are compared as parsed values with every key that records elapsed time masked
(`elapsed_s`, `build_s`, `real_time_factor`, keys ending in `_elapsed_s`); text files
(CSV, Markdown, HTML, SVG, TOML, terminal captures `*.txt`) are compared line by line after
masking `<number> s` durations on lines that say "elapsed", "took" or "in"; everything else
(PNG, WAV, SQLite) byte for byte. Exits 1 and lists the differing files when any differ.
"""
import json
import re
import sys
from pathlib import Path

TIME_KEYS = {"elapsed_s", "build_s", "real_time_factor", "wall_s"}
TEXT_SUFFIXES = {".csv", ".md", ".html", ".svg", ".toml", ".txt", ".jsonl"}
# A duration on a line that reports how long something took.
DURATION = re.compile(r"\b\d+(\.\d+)?\s*(s|ms|µs)\b")
TIMING_LINE = re.compile(r"elapsed|took|\bin \d|real-time|files/s|per second", re.IGNORECASE)


def mask_json(v):
    if isinstance(v, dict):
        return {
            k: ("<time>" if k in TIME_KEYS or k.endswith("_elapsed_s") else mask_json(x))
            for k, x in v.items()
        }
    if isinstance(v, list):
        return [mask_json(x) for x in v]
    return v


def mask_text(text):
    out = []
    for line in text.splitlines():
        if TIMING_LINE.search(line):
            line = DURATION.sub("<time>", line)
        out.append(line)
    return out


def same(a: Path, b: Path) -> bool:
    if a.suffix == ".json":
        try:
            return mask_json(json.loads(a.read_text())) == mask_json(json.loads(b.read_text()))
        except (ValueError, UnicodeDecodeError):
            return a.read_bytes() == b.read_bytes()
    if a.suffix in TEXT_SUFFIXES:
        try:
            return mask_text(a.read_text()) == mask_text(b.read_text())
        except UnicodeDecodeError:
            return a.read_bytes() == b.read_bytes()
    return a.read_bytes() == b.read_bytes()


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    left, right = Path(sys.argv[1]), Path(sys.argv[2])
    files_l = {p.relative_to(left) for p in left.rglob("*") if p.is_file()}
    files_r = {p.relative_to(right) for p in right.rglob("*") if p.is_file()}
    problems = []
    for p in sorted(files_l - files_r):
        problems.append(f"only in {left}: {p}")
    for p in sorted(files_r - files_l):
        problems.append(f"only in {right}: {p}")
    for p in sorted(files_l & files_r):
        if not same(left / p, right / p):
            problems.append(f"differs: {p}")
    checked = len(files_l & files_r)
    for line in problems:
        print(line)
    print(f"{checked} file(s) compared, {len(problems)} difference(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
