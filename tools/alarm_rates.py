#!/usr/bin/env python3
"""How often `axlediag monitor` alarms on held-out recordings (docs/monitor.md, "How often it alarms").

Usage:
  alarm_rates.py synthetic WORK [--bin B] [--axles 3] [--recordings 16] [--seed 100]
  alarm_rates.py spectraquest SRC WORK [--bin B] [--segment-s S] [--alone]

synthetic: three `synth --endurance --wear light` runs (light wear held constant: healthy axles)
at three operating points — 2304 rpm / 153 N·m drive-coast-float, 1311 rpm / 284 N·m
drive-coast-float, 3000 rpm / 100 N·m constant drive — interleaved into one folder, each axle's
recordings at the three points 20 min apart (the start times in the sidecars are shifted), then
`monitor --analysis-only`. Prints the recordings judged after their operating point's baseline
and how many of them raised an alarm.

spectraquest: the SpectraQuest gearbox set ({h,b}30hz{0..90}.csv.gz; 4 accelerometers, no tacho,
no torque, 12.8 kHz assumed, mesh = 32 × input shaft). Two splits: reference = the healthy files
at 0, 20, 40, 60, 80 % load, held out = the healthy files at 10 … 90 %; and the reverse. Each
reference is monitored once with the held-out healthy files and once with the ten broken-tooth
files, in separate histories (the reference is the baseline: `--baseline` = its size); with
`--alone`, each held-out file is monitored alone after the reference, in a history of its own
(no file is judged after another held-out one: no persistence, no alarm already raised). With
`--segment-s S` every file is first cut into S-second pieces (each a recording). The files are
copied into WORK (never into the repository); their modification times set the order.

Standard library only; needs the axlediag binary (default target/release/axlediag).
"""
import argparse
import gzip
import os
import re
import shutil
import sqlite3
import subprocess
import sys
from datetime import datetime, timedelta, timezone

T0 = 1_767_592_800  # 2026-01-05T06:00:00Z

POINTS = [
    ["--speed-rpm", "2304", "--torque-nm", "153"],
    ["--speed-rpm", "1311", "--torque-nm", "284"],
    ["--speed-rpm", "3000", "--torque-nm", "100", "--cycle", "constant"],
]


def judged_and_alarmed(db):
    c = sqlite3.connect(db)
    judged = c.execute(
        "SELECT COUNT(*) FROM recordings WHERE status = 'ok' AND operating_point_id IS NOT NULL "
        "AND id NOT IN (SELECT recording_id FROM baselines)"
    ).fetchone()[0]
    alarmed = c.execute(
        "SELECT COUNT(DISTINCT a.recording_id) FROM alarms a WHERE a.recording_id NOT IN "
        "(SELECT recording_id FROM baselines)"
    ).fetchone()[0]
    kinds = c.execute("SELECT kind, COUNT(*) FROM alarms GROUP BY kind ORDER BY kind").fetchall()
    return judged, alarmed, kinds


def shift_start_time(text, minutes):
    def sh(m):
        t = datetime.strptime(m.group(1), "%Y-%m-%dT%H:%M:%SZ") + timedelta(minutes=minutes)
        return 'start_time = "' + t.strftime("%Y-%m-%dT%H:%M:%SZ") + '"'

    return re.sub(r'start_time = "([^"]+)"', sh, text)


def synthetic(a):
    os.makedirs(a.work, exist_ok=True)
    merged = os.path.join(a.work, "merged")
    shutil.rmtree(merged, ignore_errors=True)
    os.makedirs(merged)
    for k, point in enumerate(POINTS):
        d = os.path.join(a.work, f"point{k}")
        shutil.rmtree(d, ignore_errors=True)
        subprocess.run(
            [a.bin, "synth", "--endurance", "--wear", "light", "--axles", str(a.axles),
             "--recordings", str(a.recordings), "--seed", str(a.seed + 100 * k), "--out", d]
            + point,
            check=True, stdout=subprocess.DEVNULL,
        )
        for f in sorted(os.listdir(d)):
            if not f.endswith(".wav"):
                continue
            stem = f[:-4]
            serial, i = stem.rsplit("_", 1)
            new = f"{serial}_p{k}_{i}"
            shutil.copy(os.path.join(d, f), os.path.join(merged, new + ".wav"))
            side = open(os.path.join(d, stem + ".toml")).read()
            open(os.path.join(merged, new + ".toml"), "w").write(shift_start_time(side, 20 * k))
    db = os.path.join(a.work, "history.sqlite")
    for ext in ("", "-wal", "-shm"):
        if os.path.exists(db + ext):
            os.remove(db + ext)
    subprocess.run(
        [a.bin, "monitor", merged, "--db", db, "--analysis-only", "--settle-s", "0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    judged, alarmed, kinds = judged_and_alarmed(db)
    print(f"synthetic: {a.axles} axle(s) x 3 points x {a.recordings} recordings: "
          f"{alarmed} of {judged} judged recordings alarm ({100 * alarmed / max(judged, 1):.1f} %); "
          f"alarms by kind {kinds}")


def pieces(src, name, segment_s, rate_hz=12800.0):
    """(file name, lines) of `name` whole, or cut into `segment_s` pieces."""
    with gzip.open(os.path.join(src, name), "rt") as f:
        head = f.readline()
        rows = f.readlines()
    if not segment_s:
        return [(name, None)]
    n = int(round(segment_s * rate_hz))
    stem = name[: -len(".csv.gz")]
    return [(f"{stem}_s{i}.csv.gz", [head] + rows[i * n:(i + 1) * n]) for i in range(len(rows) // n)]


def spectraquest(a):
    os.makedirs(a.work, exist_ok=True)
    map_path = os.path.join(a.work, "gfd.toml")
    with open(map_path, "w") as f:
        for ch in ("a1", "a2", "a3", "a4"):
            f.write(f'[[channel]]\nname = "{ch}"\nkind = "acceleration"\nunit = "arb"\n\n')
    model = os.path.join(a.work, "gfd-model.toml")
    # The bundled model with the first stage's teeth (32/80, README of the set); only the teeth
    # counts are used by `--analysis-only`.
    text = open(os.path.join(os.path.dirname(__file__), "..", "models", "hypoid-9x43.toml")).read()
    text = re.sub(r"(?m)^z_pinion = 9\b.*$", "z_pinion = 32", text)
    text = re.sub(r"(?m)^z_gear = 43\b.*$", "z_gear = 80", text)
    text = re.sub(r'(?m)^radii = "projected"', 'radii = "pitch"', text)
    open(model, "w").write(text)
    even, odd = [0, 20, 40, 60, 80], [10, 30, 50, 70, 90]
    total = {"healthy": [0, 0], "broken": [0, 0]}

    def history(d, ref, test):
        """Monitors the reference then `test` (file names) in folder `d`."""
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        i = n_ref = 0
        for name in [f"h30hz{l}.csv.gz" for l in ref] + test:
            for piece, lines in pieces(a.src, name, a.segment_s):
                to = os.path.join(d, piece)
                if lines is None:
                    shutil.copy(os.path.join(a.src, name), to)
                else:
                    with gzip.open(to, "wt") as g:
                        g.writelines(lines)
                os.utime(to, (T0 + 60 * i, T0 + 60 * i))
                i += 1
                n_ref += name not in test
        db = d + ".sqlite"
        for ext in ("", "-wal", "-shm"):
            if os.path.exists(db + ext):
                os.remove(db + ext)
        subprocess.run(
            [a.bin, "monitor", d, "--db", db, "--analysis-only", "--settle-s", "0",
             "--channels", map_path, "--rate-hz", "12800", "--speed-rpm", "1790",
             "--model", model, "--baseline", str(n_ref)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        shutil.rmtree(d)
        return n_ref, judged_and_alarmed(db)

    for ref, held in ((even, odd), (odd, even)):
        for label, test in (("healthy", [f"h30hz{l}.csv.gz" for l in held]),
                            ("broken", [f"b30hz{l}.csv.gz" for l in range(0, 100, 10)])):
            runs = [[t] for t in test] if a.alone else [test]
            x = n = 0
            kinds = {}
            for k, t in enumerate(runs):
                n_ref, (judged, alarmed, ks) = history(
                    os.path.join(a.work, f"ref{ref[0]}-{label}-{k}"), ref, t)
                x += alarmed
                n += judged
                for kind, c in ks:
                    kinds[kind] = kinds.get(kind, 0) + c
            total[label][0] += x
            total[label][1] += n
            print(f"reference h{ref} ({n_ref} recordings), {label}: {x} of {n} alarm; "
                  f"alarms by kind {sorted(kinds.items())}")
    for label, (x, n) in total.items():
        print(f"{label}: {x} of {n} held-out recordings alarm ({100 * x / max(n, 1):.1f} %)")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    s = sub.add_parser("synthetic")
    s.add_argument("work")
    s.add_argument("--axles", type=int, default=3)
    s.add_argument("--recordings", type=int, default=16)
    s.add_argument("--seed", type=int, default=100)
    r = sub.add_parser("spectraquest")
    r.add_argument("src")
    r.add_argument("work")
    r.add_argument("--segment-s", type=float, default=0.0)
    r.add_argument("--alone", action="store_true")
    for q in (s, r):
        q.add_argument("--bin", default="target/release/axlediag")
    a = p.parse_args()
    if a.what == "synthetic":
        synthetic(a)
    else:
        spectraquest(a)


if __name__ == "__main__":
    sys.exit(main())
