#!/usr/bin/env python3
"""Compare two output folders of axlediag file by file, masking what records elapsed time.

Used to check that a refactor leaves outputs identical:

    tools/compare_outputs.py out-before/ out-after/

JSON files are compared as parsed values with every key that records elapsed time masked
(`elapsed_s`, `build_s`, `real_time_factor`, keys ending in `_elapsed_s`); text files
(CSV, Markdown, HTML, SVG, TOML, terminal captures `*.txt`) are compared line by line after
masking `<number> s` durations on lines that say "elapsed", "took" or "in"; everything else
(PNG, WAV, SQLite) byte for byte. The two folders' own paths are masked wherever they appear.

Numbers (in JSON and in text) count as equal within a relative 1e-12, or one unit of their
last printed digit: the signature libraries are built in parallel and the same binary differs
from run to run at that level (≈1e-15 relative in the order amplitudes), so bit-equality would
flag the run, not the change. Exits 1 and lists the differing files when any differ.
"""
import json
import re
import sys
from pathlib import Path

# payload_hash: a cache file's hash of its own payload bytes, which carry the run-to-run last bits.
TIME_KEYS = {"elapsed_s", "build_s", "real_time_factor", "wall_s", "payload_hash"}
TEXT_SUFFIXES = {".csv", ".md", ".html", ".svg", ".toml", ".txt", ".jsonl"}
# A duration on a line that reports how long something took.
DURATION = re.compile(r"\b\d+(\.\d+)?\s*(s|ms|µs)\b")
TIMING_LINE = re.compile(r"elapsed|took|\bin \d|real-time|files/s|per second", re.IGNORECASE)


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
ROOTS = []


def close(a: float, b: float, printed: str = "") -> bool:
    if a == b:
        return True
    if abs(a - b) <= 1e-12 * max(abs(a), abs(b)):
        return True
    if printed:
        mant = printed.split("e")[0].split("E")[0]
        exp = int(printed.lower().split("e")[1]) if "e" in printed.lower() else 0
        decimals = len(mant.split(".")[1]) if "." in mant else 0
        return abs(a - b) <= 1.0001 * 10.0 ** (exp - decimals)
    return False


def same_value(x, y) -> bool:
    if isinstance(x, dict) and isinstance(y, dict):
        return x.keys() == y.keys() and all(same_value(x[k], y[k]) for k in x)
    if isinstance(x, list) and isinstance(y, list):
        return len(x) == len(y) and all(same_value(u, v) for u, v in zip(x, y))
    if isinstance(x, (int, float)) and isinstance(y, (int, float)) and not isinstance(x, bool):
        return close(float(x), float(y))
    if isinstance(x, str) and isinstance(y, str):
        return unroot(x) == unroot(y)
    return x == y


def unroot(s: str) -> str:
    for r in ROOTS:
        s = s.replace(r, "<out>")
    return s


def same_line(a: str, b: str) -> bool:
    a, b = unroot(a), unroot(b)
    if a == b:
        return True
    ta, tb = NUMBER.split(a), NUMBER.split(b)
    na, nb = NUMBER.findall(a), NUMBER.findall(b)
    if ta != tb or len(na) != len(nb):
        return False
    return all(close(float(u), float(v), u) for u, v in zip(na, nb))


def mask_json(v):
    if isinstance(v, dict):
        return {
            k: ("<time>" if k in TIME_KEYS or k.endswith(("_elapsed_s", "_build_s")) else mask_json(x))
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
            return same_value(mask_json(json.loads(a.read_text())), mask_json(json.loads(b.read_text())))
        except (ValueError, UnicodeDecodeError):
            return a.read_bytes() == b.read_bytes()
    if a.suffix in TEXT_SUFFIXES:
        try:
            la, lb = mask_text(a.read_text()), mask_text(b.read_text())
            return len(la) == len(lb) and all(same_line(x, y) for x, y in zip(la, lb))
        except UnicodeDecodeError:
            return a.read_bytes() == b.read_bytes()
    return a.read_bytes() == b.read_bytes()


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    left, right = Path(sys.argv[1]), Path(sys.argv[2])
    ROOTS.extend([str(left.resolve()), str(right.resolve())])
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
