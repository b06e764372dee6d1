#!/usr/bin/env python3
"""What calling `analyze` from Python costs over the library call itself.

A 60 s, 11-channel, 4 kHz recording (the paper bench's layout, made by the virtual bench at
2000 rpm and 200 N·m, the operating point of benches/features.rs) is analysed with
`analyze`'s defaults (10 s blocks) in turns: `axlediag.analyze` from Python (the library call,
the result turned into dicts and arrays, the `Features` wrapper) and `_analyze_rust_seconds`,
the same library call timed inside Rust. Both in one process, interleaved, so they see the
same machine load. Printed: wall-clock medians and minima, the median of the round-by-round
ratios, and the process CPU time of each call (all threads): on a machine busy with other
work, CPU time is what the load does not inflate.

Build the extension in release first (`cd python && maturin develop --release`):

    python3 tools/python_overhead.py [rounds]
"""

import os
import statistics
import sys
import time

import axlediag

rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 15
rec, _ = axlediag.synth(speed_rpm=2000.0, torque_nm=200.0, cycle="constant", duration_s=60.0)
print(f"{rec}; load average {os.getloadavg()[0]:.2f} (2 cores: {os.cpu_count()})")

# Warm-up: thread pool, FFT plans, allocator pages.
axlediag.analyze(rec)
axlediag._axlediag._analyze_rust_seconds(rec, 1)

py_s, rust_s, py_cpu, rust_cpu = [], [], [], []
for _ in range(rounds):
    c0, t0 = time.process_time(), time.perf_counter()
    feats = axlediag.analyze(rec)
    py_s.append(time.perf_counter() - t0)
    del feats
    py_cpu.append(time.process_time() - c0)
    c0 = time.process_time()
    rust_s.append(axlediag._axlediag._analyze_rust_seconds(rec, 1)[0])
    rust_cpu.append(time.process_time() - c0)


def pct(a, b):
    return f"{100 * (a / b - 1):+.1f} %"


med = statistics.median
print(f"rounds {rounds}; load average {os.getloadavg()[0]:.2f}")
print(f"Rust call:   wall median {1e3 * med(rust_s):6.1f} ms, min {1e3 * min(rust_s):6.1f} ms; "
      f"CPU median {1e3 * med(rust_cpu):6.1f} ms")
print(f"from Python: wall median {1e3 * med(py_s):6.1f} ms, min {1e3 * min(py_s):6.1f} ms; "
      f"CPU median {1e3 * med(py_cpu):6.1f} ms")
print(
    f"overhead: wall median {pct(med(py_s), med(rust_s))}, min {pct(min(py_s), min(rust_s))}, "
    f"median of paired ratios {pct(med(p / r for p, r in zip(py_s, rust_s)), 1.0)}; "
    f"CPU median {pct(med(py_cpu), med(rust_cpu))}"
)
