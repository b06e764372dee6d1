#!/usr/bin/env python3
"""Writes the bad-input corpus tests/fixtures/bad/.

Every file is tiny and wrong in exactly one way; tests/bad_inputs.rs reads each one through the
library and through the `axlediag` binary and checks the error names the file, the channel or key,
and the expected vs actual value. Standard library only; run from the repository root:

    python3 tools/make_bad_inputs.py

The output is deterministic (no randomness, no time stamps), so re-running it leaves git clean.
"""

import math
import os
import struct

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "fixtures", "bad")
MODEL = os.path.join(ROOT, "models", "hypoid-9x43.toml")

PAPER_BENCH = [
    "acc_pinion", "acc_ring", "acc_diff", "torque_in", "torque_out_left", "torque_out_right",
    "mic_front", "mic_rear", "mic_left", "mic_right", "tacho",
]


def write(name, data):
    path = os.path.join(OUT, name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(path, mode, newline="" if mode == "w" else None) as f:
        f.write(data)


def raw_wav(tag, channels, rate, bits, data, data_len=None):
    """A minimal RIFF/WAVE file: 16-byte fmt chunk + data chunk (data_len may lie)."""
    if data_len is None:
        data_len = len(data)
    block_align = (channels * (bits // 8)) & 0xFFFF
    byte_rate = (block_align * rate) & 0xFFFFFFFF
    fmt = struct.pack("<HHIIHH", tag, channels, rate, byte_rate, block_align, bits)
    body = b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt + b"data" + struct.pack("<I", data_len)
    return b"RIFF" + struct.pack("<I", len(body) + len(data)) + body + data


def pcm16(frames):
    return b"".join(struct.pack("<" + "h" * len(f), *f) for f in frames)


def float32(frames):
    return b"".join(struct.pack("<" + "f" * len(f), *f) for f in frames)


def sidecar(channels, rate=None):
    """Channel-map TOML: channels = [(name, kind)]; tacho channels get 1 pulse/rev on the pinion."""
    out = [] if rate is None else [f"sample_rate_hz = {rate:.1f}", ""]
    for name, kind in channels:
        out += ["[[channel]]", f'name = "{name}"', f'kind = "{kind}"']
        if kind == "tacho":
            out += ["pulses_per_rev = 1", 'shaft = "pinion"']
        out.append("")
    return "\n".join(out)


def bench_frames(n, rate, tacho):
    """11-channel paper-bench frames (16-bit codes): a 9th-order mesh tone at 1311 rpm on the
    accelerometers and microphones, constant torque, and `tacho(i)` on the tacho channel."""
    frames = []
    for i in range(n):
        t = i / rate
        mesh = int(3000 * math.sin(2 * math.pi * 9 * 1311 / 60 * t))
        row = [mesh, mesh // 2, mesh // 3, 8000, 4000, 4000, mesh // 4, mesh // 4, mesh // 5,
               mesh // 5, tacho(i)]
        frames.append(row)
    return frames


def mdf4_file(groups):
    """A minimal sorted MDF 4.10 file: groups = [(rate_hz, [(name, unit, [f64 values])])], each
    one data group with an f64 time master, the first group's data block last in the file;
    returns the bytes and the offsets of the DG and DT blocks."""
    buf = bytearray(b"MDF     4.10    badinput" + bytes(4) + struct.pack("<H", 410) + bytes(34))

    def block(bid, links, data):
        while len(buf) % 8:
            buf.append(0)
        at = len(buf)
        buf.extend(bid + struct.pack("<IQQ", 0, 24 + 8 * len(links) + len(data), len(links)))
        buf.extend(b"".join(struct.pack("<Q", x) for x in links) + data)
        return at

    def text(s):
        data = s.encode() + b"\0"
        return block(b"##TX", [], data + bytes(-len(data) % 8))

    def channel(nxt, name, unit, cn_type, sync, offset):
        d = struct.pack("<BBBBIIIIBBH", cn_type, sync, 4, 0, offset, 64, 0, 0, 0, 0, 0) + bytes(48)
        return block(b"##CN", [nxt, 0, text(name), 0, 0, 0, text(unit), 0], d)

    hd = block(b"##HD", [0] * 6, bytes(32))
    dgs, dts, next_dg = [], [], 0
    for rate, chans in reversed(groups):
        n = len(chans[0][2])
        nxt = 0
        for k in range(len(chans) - 1, -1, -1):
            name, unit, _ = chans[k]
            nxt = channel(nxt, name, unit, 0, 0, 8 * (k + 1))
        first = channel(nxt, "time", "s", 2, 1, 0)
        cg = block(b"##CG", [0, first, 0, 0, 0, 0],
                   struct.pack("<QQHHIII", 0, n, 0, 0, 0, 8 * (len(chans) + 1), 0))
        records = b"".join(struct.pack("<d", i / rate) + b"".join(struct.pack("<d", c[2][i])
                                                                   for c in chans)
                           for i in range(n))
        next_dg = block(b"##DG", [next_dg, cg, 0, 0], bytes(8))
        dt = block(b"##DT", [], records)
        struct.pack_into("<Q", buf, next_dg + 24 + 16, dt)
        dgs.insert(0, next_dg)
        dts.insert(0, dt)
    struct.pack_into("<Q", buf, hd + 24, next_dg)
    return bytes(buf), dgs, dts


def tdms_segment(toc, objects, raw, next_offset=None):
    """A little-endian TDMS segment (version 4713): objects = [(path, (type code, count) or None,
    {name: f64})]; next_offset may lie."""
    def string(t):
        b = t.encode("utf-8")
        return struct.pack("<I", len(b)) + b
    meta = struct.pack("<I", len(objects))
    for path, index, props in objects:
        meta += string(path)
        meta += struct.pack("<I", 0xFFFFFFFF) if index is None else struct.pack("<IIIQ", 20, index[0], 1, index[1])
        meta += struct.pack("<I", len(props))
        for k, v in props.items():
            meta += string(k) + struct.pack("<Id", 10, v)
    if next_offset is None:
        next_offset = len(meta) + len(raw)
    return b"TDSm" + struct.pack("<IIQQ", toc, 4713, next_offset, len(meta)) + meta + raw


TDMS_META_NEW_RAW = (1 << 1) | (1 << 2) | (1 << 3)


def main():
    # --- WAV header and format ---
    good = raw_wav(1, 1, 4000, 16, bytes(8))
    write("truncated_header.wav", good[:20])
    # The header promises 1000 frames of 2 bytes; the file holds 4.
    write("data_longer_than_file.wav", raw_wav(1, 1, 4000, 16, bytes(8), data_len=2000))
    write("pcm8.wav", raw_wav(1, 1, 4000, 8, bytes([128] * 4)))
    write("float64.wav", raw_wav(3, 1, 4000, 64, bytes(16)))
    write("zero_channels.wav", raw_wav(1, 0, 4000, 16, bytes(4), data_len=4))
    write("zero_rate.wav", raw_wav(1, 1, 0, 16, bytes(4)))

    # --- non-finite samples: float WAV (2 channels, with sidecar) and CSV ---
    # The map has a tacho channel, so `analyze` gets as far as reading the samples.
    three = [("acc_pinion", "acceleration"), ("mic_front", "sound"), ("tacho", "tacho")]
    write("nan.wav",
          raw_wav(3, 3, 4000, 32, float32([[0.5, 0.25, 0.0], [-0.5, math.nan, 0.0]])))
    write("nan.toml", sidecar(three))
    write("inf.wav",
          raw_wav(3, 3, 4000, 32, float32([[0.5, 0.25, 0.0], [math.inf, 0.0, 0.0]])))
    write("inf.toml", sidecar(three))
    write("nan_cell.csv", "time_s,acc_x\n0.0,1.0\n0.001,2.0\n0.002,NaN\n0.003,1.0\n")
    write("inf_cell.csv", "time_s,acc_x\n0.0,1.0\n0.001,-inf\n0.002,2.0\n")

    # --- CSV structure ---
    write("ragged.csv", "time_s,acc_x,acc_y\n0.0,1.0,2.0\n0.001,1.0\n0.002,1.0,2.0\n")
    write("non_numeric.csv", "time_s,acc_x\n0.0,1.0\n0.001,abc\n0.002,1.0\n")
    # Steps of 1 ms, then one of 5 ms at line 5.
    write("non_uniform_time.csv",
          "time_s,acc_x\n0.000,1\n0.001,2\n0.002,3\n0.007,4\n0.008,5\n0.009,6\n")
    write("duplicate_header.csv", "time_s,acc_x,acc_x\n0.0,1,2\n0.001,1,2\n")

    # --- channel maps ---
    write("sidecar_missing_channel.csv", "time_s,acc_x\n0.0,1\n0.001,2\n0.002,3\n")
    write("sidecar_missing_channel.toml", sidecar([("acc_pinion", "acceleration")]))
    write("duplicate_map_names.csv", "time_s,acc_a,acc_b\n0.0,1,2\n0.001,1,2\n")
    write("duplicate_map_names.toml",
          sidecar([("acc_a", "acceleration"), ("acc_a", "acceleration")]))

    # --- analysis: a valid 11-channel bench recording (paper layout assumed, no sidecar) ---
    rate = 4000
    # Flat tacho: 0.5 s at 4 kHz, the tacho channel stuck at 0 V.
    write("flat_tacho.wav", raw_wav(1, 11, rate, 16, pcm16(bench_frames(2000, rate, lambda i: 0))))
    # A tacho pulse every 2 samples (0, 5 V, 0, 5 V, …): 120 000 rpm at 1 pulse/rev and 4 kHz,
    # above the 60 000 rpm that 4 samples per pulse allow.
    write("speed_too_high.wav",
          raw_wav(1, 11, rate, 16, pcm16(bench_frames(2000, rate, lambda i: 16000 * (i % 2)))))

    # --- plausibility: a rate or a time step no bench recording has ---
    # 195 MHz in the WAV header (once 112 449 972 rpm); a sidecar names the one channel.
    write("rate_195mhz.wav", raw_wav(1, 1, 195_000_000, 16, pcm16([[0], [100], [0], [-100]])))
    write("rate_195mhz.toml", sidecar([("acc_x", "acceleration")]))
    # A time step of 1e-300 s: 1e300 Hz (once 3e302 rpm).
    write("tiny_time_step.csv", "time_s,acc_x\n0,1.0\n1e-300,2.0\n2e-300,1.0\n3e-300,2.0\n")
    # A time cell of 1e308: its print resolution (1e308) once widened the step tolerance.
    write("huge_time_cell.csv", "time_s,acc_x\n0.0,1.0\n0.001,2.0\n0.002,1.0\n1e308,2.0\n")

    # --- TDMS ---
    acc = [("/'bench'/'acc_pinion'", (10, 4), {"wf_increment": 0.00025})]
    four = struct.pack("<4d", 0.5, -0.5, 0.25, 0.0)
    # The lead-in promises 4 values of 8 bytes; the file ends after 2.
    write("tdms_truncated.tdms", tdms_segment(TDMS_META_NEW_RAW, acc, four)[:-16])
    write("tdms_big_endian.tdms", tdms_segment(TDMS_META_NEW_RAW | (1 << 6), acc, four))
    daqmx = bytearray(tdms_segment(TDMS_META_NEW_RAW, acc, four))
    at = 28 + 4 + 4 + len("/'bench'/'acc_pinion'")
    daqmx[at:at + 4] = struct.pack("<I", 0x69120000)
    write("tdms_daqmx.tdms", bytes(daqmx))
    write("tdms_two_rates.tdms", tdms_segment(TDMS_META_NEW_RAW, [
        ("/'bench'/'acc_pinion'", (10, 2), {"wf_increment": 0.00025}),
        ("/'bench'/'acc_ring'", (10, 2), {"wf_increment": 0.0005}),
    ], four))

    # --- MDF4 ---
    vib = [math.sin(i / 3) for i in range(8)]
    mdf, dgs, dts = mdf4_file([(4000.0, [("acc_pinion", "m/s^2", vib)])])
    # The data block promises 8 records; the file ends after 6 of them.
    write("mdf4_truncated.mf4", mdf[:len(mdf) - 2 * 16])
    bad_id = bytearray(mdf)
    bad_id[dgs[0]:dgs[0] + 4] = b"##XX"
    write("mdf4_bad_block_id.mf4", bytes(bad_id))
    two, _, _ = mdf4_file([(4000.0, [("acc_pinion", "m/s^2", vib)]),
                           (2000.0, [("acc_ring", "m/s^2", vib)])])
    write("mdf4_two_rates.mf4", two)
    write("mdf4_two_rates.toml", sidecar([("acc_pinion", "acceleration"),
                                          ("acc_ring", "acceleration")]))

    # --- model files: the bundled model with one value out of range ---
    with open(MODEL, encoding="utf-8") as f:
        model = f.read()
    cases = [
        ("model/negative_inertia.toml", "j_pinion_kg_m2 = 0.0005", "j_pinion_kg_m2 = -0.0005"),
        ("model/zero_stiffness.toml", "k0_n_per_m = 2.0e8", "k0_n_per_m = 0.0"),
        ("model/unstable_step.toml", "step_us = 5.0", "step_us = 300.0"),
    ]
    for name, old, new in cases:
        assert model.count(old) == 1, f"{old!r} not found once in {MODEL}"
        write(name, model.replace(old, new))


if __name__ == "__main__":
    main()
