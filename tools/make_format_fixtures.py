#!/usr/bin/env python3
"""Writes the format fixtures tests/fixtures/formats/ and their expected values (expected.json).

Peers (the versions that wrote and read the committed files):
    npTDMS 1.14.0, pyuff 2.5.8, asammdf 8.8.35, numpy 2.4.6, Python 3.11.7
    pip install npTDMS==1.14.0 pyuff==2.5.8 asammdf==8.8.35

TDMS:
    tdms_contiguous.tdms   npTDMS TdmsWriter: one group, 4 numeric channels of 4 types plus a string
                           channel, units, wf_increment, wf_start_time; two segments
    tdms_types.tdms        npTDMS TdmsWriter: one channel per numeric type i8..u64, f32, f64, with
                           each type's extremes
    tdms_interleaved.tdms  written here byte by byte (npTDMS writes contiguous data only):
                           interleaved raw data, 3 types, 2 chunks, then a last segment whose length
                           the writer never set (0xFFFFFFFFFFFFFFFF) and whose last chunk is cut short
    tdms_segments.tdms     written here byte by byte: 5 segments — new object list, "same raw data
                           index as before" (0x00000000) without kTocNewObjList, a new object list
                           in another order with new indexes, metadata only (a property changes),
                           raw data only (repeats the layout)
    tdms_serial.tdms       npTDMS TdmsWriter: the axle serial as a root (file) property `UUT Serial`
                           (and an `axle` property that is not a serial), one group `eol` with a
                           0.5 s drive at 2000 rpm: acc_pinion (f32, the mesh order 9) and a
                           1-per-revolution tacho (u8), wf_start_time; long enough for `monitor`
UFF 58:
    uff_ascii.uff          pyuff: dataset 151 then three datasets 58, function type 1, ASCII
    uff_binary.uff         pyuff: the same three datasets as 58b (binary, little-endian)

ASAM MDF4 (expected values in expected_mdf4.json, as asammdf reads each file):
    mdf4_plain.mf4         asammdf: one group at 2000 Hz, f64, f32, i16 and u8 channels with units,
                           a start time; one DT block
    mdf4_deflate.mf4       asammdf: the same, saved with compression=1 in 1 KiB fragments (HL, DL,
                           DZ blocks, deflate)
    mdf4_transposed.mf4    asammdf: the same, compression=2 (DZ, transposed deflate)
    mdf4_two_rates.mf4     asammdf: a 100 Hz group (oil temperature, mean torque) and a 4000 Hz group
                           (two accelerometers, tacho) in 1 KiB fragments (DL of DT blocks)
    mdf4_conversions.mf4   asammdf: linear, rational, table with and without interpolation and range
                           conversions on integer and float raw values, and a value-to-text channel
    mdf4_unsorted.mf4      written here byte by byte (asammdf writes sorted files only): one data group
                           with 1-byte record IDs holding a 1000 Hz group (u32 tick master with a linear
                           conversion; a 4-bit and a 12-bit field sharing two bytes, a 24-bit integer
                           with a rational conversion, big-endian f64 and i16, a half float), a 100 Hz
                           group with a virtual master and a UTF-8 channel of variable length, and that
                           channel's signal data records, interleaved
    mdf4_serial.mf4        asammdf: a header comment whose common_properties hold a DAQ tree with the
                           hardware's `serial` and the axle's `serial_number`; one 64-sample group

expected.json holds, for each TDMS and UFF file, what the peer reads: per channel the name, unit, rate in Hz
(1 / wf_increment, 1 / abscissa increment), start time and every value. Run from the repository
root; the output is deterministic but for the write times that asammdf puts in each MDF4 file's
history block and pyuff in dataset 151 (the values never change):

    python3 tools/make_format_fixtures.py

With file names, only those fixtures are written (the ones without expected values:
tdms_serial.tdms, mdf4_serial.mf4), e.g. `python3 tools/make_format_fixtures.py tdms_serial.tdms`.
"""

import datetime
import json
import math
import os
import struct
import sys

import asammdf
import numpy as np
import nptdms
import pyuff
from asammdf import MDF, Signal
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "fixtures", "formats")
PEERS = {"npTDMS": nptdms.__version__, "pyuff": pyuff.__version__, "asammdf": asammdf.__version__,
         "numpy": np.__version__, "python": sys.version.split()[0]}
START = np.datetime64("2024-05-01T08:30:00.250", "us")


def path(name):
    return os.path.join(OUT, name)


def tone(n, rate, freq, amp, phase=0.0):
    return [amp * math.sin(2 * math.pi * freq * i / rate + phase) for i in range(n)]


# ---------------------------------------------------------------- TDMS via npTDMS


def write_contiguous():
    rate = 2000.0
    n = 200
    acc = np.array(tone(n, rate, 90.0, 3.5), dtype=np.float64)
    torque = np.array([150.0 + x for x in tone(n, rate, 7.0, 4.0)], dtype=np.float32)
    mic = np.array([int(round(x)) for x in tone(n, rate, 210.0, 12000.0)], dtype=np.int16)
    tacho = np.array([5 if (i % 40) < 4 else 0 for i in range(n)], dtype=np.uint8)
    common = {"wf_increment": 1.0 / rate, "wf_start_time": START, "wf_start_offset": 0.0}
    chans = [
        ("acc_pinion", acc, "m/s^2"),
        ("torque_in", torque, "N*m"),
        ("mic_front", mic, "Pa"),
        ("tacho", tacho, "V"),
    ]
    with TdmsWriter(path("tdms_contiguous.tdms")) as w:
        for half in (slice(0, n // 2), slice(n // 2, n)):
            objs = [RootObject({"name": "bench run", "axle": "AX-0042"}),
                    GroupObject("bench", {"rig": "hypoid 9x43"})]
            for name, data, unit in chans:
                props = dict(common, unit_string=unit, NI_ChannelName=name)
                objs.append(ChannelObject("bench", name, data[half], props))
            objs.append(ChannelObject("bench", "comment", np.array(["ok"] * 3), {}))
            w.write_segment(objs)


def write_serial_tdms():
    rate = 4000.0
    n = 2000
    rev_s = 60.0 / 2000.0
    t = np.arange(n) / rate
    acc = (2.0 * np.sin(2 * math.pi * 9.0 * t / rev_s)
           + 0.4 * np.sin(2 * math.pi * 18.0 * t / rev_s + 0.7)).astype(np.float32)
    tacho = np.array([5 if (ti % rev_s) < 0.1 * rev_s else 0 for ti in t], dtype=np.uint8)
    common = {"wf_increment": 1.0 / rate, "wf_start_time": START, "wf_start_offset": 0.0}
    with TdmsWriter(path("tdms_serial.tdms")) as w:
        w.write_segment([
            RootObject({"name": "end-of-line test", "axle": "rear", "UUT Serial": "AX-0107"}),
            GroupObject("eol", {}),
            ChannelObject("eol", "acc_pinion", acc, dict(common, unit_string="m/s^2")),
            ChannelObject("eol", "tacho", tacho, dict(common, unit_string="V")),
        ])


def write_types():
    rate = 1000.0
    kinds = [
        ("i8", np.int8), ("i16", np.int16), ("i32", np.int32), ("i64", np.int64),
        ("u8", np.uint8), ("u16", np.uint16), ("u32", np.uint32), ("u64", np.uint64),
        ("f32", np.float32), ("f64", np.float64),
    ]
    objs = [RootObject({}), GroupObject("types", {})]
    for label, t in kinds:
        if np.issubdtype(t, np.integer):
            info = np.iinfo(t)
            values = [info.min, info.max, 0, 1, info.min + 1, info.max - 1, 7, 3]
        else:
            info = np.finfo(t)
            values = [float(info.min), float(info.max), 0.0, 1.0, -0.5, float(info.tiny), 1e-3, 3.25]
        data = np.array(values, dtype=t)
        objs.append(ChannelObject("types", f"acc_{label}", data,
                                  {"wf_increment": 1.0 / rate, "unit_string": "m/s^2"}))
    with TdmsWriter(path("tdms_types.tdms")) as w:
        w.write_segment(objs)


# ---------------------------------------------------------------- TDMS byte by byte

TOC_META, TOC_NEW_LIST, TOC_RAW, TOC_INTERLEAVED = 1 << 1, 1 << 2, 1 << 3, 1 << 5
TYPES = {"i16": (2, "<h", 2), "i32": (3, "<i", 4), "f32": (9, "<f", 4), "f64": (10, "<d", 8)}


def tdms_string(s):
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def tdms_prop(name, value):
    out = tdms_string(name)
    if isinstance(value, str):
        return out + struct.pack("<I", 0x20) + tdms_string(value)
    if isinstance(value, tuple):  # timestamp (seconds since 1904, fraction of 2^-64 s)
        seconds, fraction = value
        return out + struct.pack("<IQq", 0x44, fraction, seconds)
    return out + struct.pack("<Id", 10, value)


def tdms_object(obj_path, index, props):
    """index: None = no data (0xFFFFFFFF), 'same' = 0x00000000, else (type, count)."""
    out = tdms_string(obj_path)
    if index is None:
        out += struct.pack("<I", 0xFFFFFFFF)
    elif index == "same":
        out += struct.pack("<I", 0)
    else:
        code = TYPES[index[0]][0]
        out += struct.pack("<IIIQ", 20, code, 1, index[1])
    out += struct.pack("<I", len(props))
    for k, v in props:
        out += tdms_prop(k, v)
    return out


def tdms_segment(toc, objects, raw, length_unknown=False):
    meta = b""
    if toc & TOC_META:
        meta = struct.pack("<I", len(objects)) + b"".join(tdms_object(*o) for o in objects)
    next_offset = 0xFFFFFFFFFFFFFFFF if length_unknown else len(meta) + len(raw)
    lead = b"TDSm" + struct.pack("<IIQQ", toc, 4713, next_offset, len(meta))
    return lead + meta + raw


def pack(kind, values):
    fmt = TYPES[kind][1]
    return b"".join(struct.pack(fmt, v) for v in values)


# 2024-05-01T08:30:00.25Z as TDMS seconds since 1904-01-01 and a fraction of 2^-64 s.
TDMS_START = (1_714_552_200 + 2_082_844_800, 1 << 62)


def write_interleaved():
    rate = 4000.0
    names = [("acc_ring", "f32", "m/s^2"), ("mic_rear", "i32", "Pa"), ("torque_out_left", "f64", "N*m")]
    per_chunk = 16
    objs = [("/", None, []), ("/'rig'", None, [])]
    for name, kind, unit in names:
        objs.append((f"/'rig'/'{name}'", (kind, per_chunk),
                     [("unit_string", unit), ("wf_increment", 1.0 / rate),
                      ("wf_start_time", TDMS_START)]))
    frames = 2 * per_chunk + per_chunk + 5  # 2 chunks, 1 chunk, then 5 frames of a cut chunk

    def value(c, i):
        if c == 0:
            return 0.5 * math.sin(2 * math.pi * 300 * i / rate)
        if c == 1:
            return (i * 37) % 1000 - 500
        return 80.0 + 0.125 * i

    def frames_bytes(lo, hi):
        out = b""
        for i in range(lo, hi):
            for c, (_, kind, _) in enumerate(names):
                out += pack(kind, [value(c, i)])
        return out

    seg0 = tdms_segment(TOC_META | TOC_NEW_LIST | TOC_RAW | TOC_INTERLEAVED, objs,
                        frames_bytes(0, 2 * per_chunk))
    # Raw data only, as before; the writer stopped inside the second chunk.
    seg1 = tdms_segment(TOC_RAW | TOC_INTERLEAVED, [], frames_bytes(2 * per_chunk, frames),
                        length_unknown=True)
    with open(path("tdms_interleaved.tdms"), "wb") as f:
        f.write(seg0 + seg1)


def write_segments():
    rate = 5000.0
    acc = "/'bench'/'acc_pinion'"
    tacho = "/'bench'/'tacho'"
    n_total = 210
    acc_v = tone(n_total, rate, 120.0, 2.0)
    tacho_v = [3000 if (i % 25) < 3 else 0 for i in range(n_total)]
    acc_props = [("unit_string", "m/s^2"), ("wf_increment", 1.0 / rate), ("wf_start_time", TDMS_START)]
    tacho_props = [("unit_string", "V"), ("wf_increment", 1.0 / rate)]
    segs = []
    at = 0

    def contiguous(chunks, first, counts):
        nonlocal at
        out = b""
        for _ in range(chunks):
            for name, kind, k in first:
                vals = (acc_v if name == acc else tacho_v)[at:at + k]
                out += pack(kind, vals)
            at += counts
        return out

    # 0: new object list, 2 chunks of 50 values each.
    objs = [("/", None, [("title", "segments")]), ("/'bench'", None, []),
            (acc, ("f64", 50), acc_props), (tacho, ("i16", 50), tacho_props)]
    segs.append(tdms_segment(TOC_META | TOC_NEW_LIST | TOC_RAW, objs,
                             contiguous(2, [(acc, "f64", 50), (tacho, "i16", 50)], 50)))
    # 1: the same list (no kTocNewObjList), both indexes "as in the previous segment".
    objs = [(acc, "same", []), (tacho, "same", [])]
    segs.append(tdms_segment(TOC_META | TOC_RAW, objs,
                             contiguous(1, [(acc, "f64", 50), (tacho, "i16", 50)], 50)))
    # 2: a new list in the other order, new indexes of 20 values.
    objs = [(tacho, ("i16", 20), []), (acc, ("f64", 20), [])]
    segs.append(tdms_segment(TOC_META | TOC_NEW_LIST | TOC_RAW, objs,
                             contiguous(1, [(tacho, "i16", 20), (acc, "f64", 20)], 20)))
    # 3: metadata only: the tacho gets an NI_ChannelName.
    objs = [(tacho, "same", [("NI_ChannelName", "Tacho 1")])]
    segs.append(tdms_segment(TOC_META, objs, b""))
    # 4: raw data only: the layout of segment 2, two chunks.
    segs.append(tdms_segment(TOC_RAW, [],
                             contiguous(2, [(tacho, "i16", 20), (acc, "f64", 20)], 20)))
    assert at == n_total, at
    with open(path("tdms_segments.tdms"), "wb") as f:
        f.write(b"".join(segs))


def expected_tdms(name):
    f = TdmsFile.read(path(name))
    channels = []
    for g in f.groups():
        for c in g.channels():
            p = c.properties
            data = c[:]
            numeric = np.issubdtype(data.dtype, np.number)
            start = p.get("wf_start_time")
            channels.append({
                "group": g.name,
                "name": c.name,
                "unit": p.get("unit_string", ""),
                "ni_channel_name": p.get("NI_ChannelName"),
                "rate_hz": 1.0 / p["wf_increment"] if "wf_increment" in p else None,
                "start_time": None if start is None else str(np.datetime64(start, "ms")) + "Z",
                "numeric": bool(numeric),
                "values": [float(v) for v in data] if numeric else [str(v) for v in data],
            })
    return {"peer": f"npTDMS {nptdms.__version__}", "channels": channels}


# ---------------------------------------------------------------- UFF 58 via pyuff


def uff_sets(binary):
    rate = 2048.0
    n = 128
    x = np.arange(n) / rate
    chans = [
        ("acc_pinion", 101, 3, "m/s^2", np.array(tone(n, rate, 100.0, 1.5))),
        ("acc_ring", 102, 3, "m/s^2", np.array(tone(n, rate, 250.0, 0.75, 0.3))),
        ("mic_front", 201, 0, "Pa", np.array(tone(n, rate, 400.0, 0.02))),
    ]
    sets = []
    for name, node, direction, unit, data in chans:
        sets.append(pyuff.prepare_58(
            binary=binary, id1=name, id2="bench run", id3="01-MAY-24 08:30:00", id4="NONE",
            id5="NONE", func_type=1, rsp_node=node, rsp_dir=direction, ref_node=0, ref_dir=0,
            abscissa_spacing=1, abscissa_spec_data_type=17, abscissa_axis_units_lab="s",
            ordinate_spec_data_type=12, ordinate_axis_units_lab=unit, orddenom_spec_data_type=0,
            z_axis_spec_data_type=0, data=data, x=x))
    return sets


def write_uff(name, binary):
    p = path(name)
    if os.path.exists(p):
        os.remove(p)
    u = pyuff.UFF(p)
    sets = []
    if not binary:
        sets.append(pyuff.prepare_151(model_name="axle bench", description="time responses",
                                      db_app="pyuff", program="make_format_fixtures.py",
                                      date_db_created="01-May-24", time_db_created="08:30:00",
                                      date_db_saved="01-May-24", time_db_saved="08:30:00",
                                      date_db_written="01-May-24", time_db_written="08:30:00"))
    sets += uff_sets(binary)
    # "add" into the new file: pyuff 2.5.8 in "overwrite" mode reopens a binary file with "wb"
    # after writing its text header, which loses the header.
    u.write_sets(sets, mode="add")


def expected_uff(name):
    u = pyuff.UFF(path(name))
    channels = []
    for d in u.read_sets():
        if d["type"] != 58:
            continue
        channels.append({
            "name": d["id1"].strip(),
            "node": int(d["rsp_node"]),
            "dir": int(d["rsp_dir"]),
            "function_type": int(d["func_type"]),
            "unit": d["ordinate_axis_units_lab"].strip(),
            "abscissa_inc": float(d["abscissa_inc"]),
            "values": [float(v) for v in d["data"]],
        })
    return {"peer": f"pyuff {pyuff.__version__}", "channels": channels}


# ---------------------------------------------------------------- MDF4 via asammdf

# 2024-05-01T08:30:00.25Z
MDF_START = datetime.datetime(2024, 5, 1, 8, 30, 0, 250000, tzinfo=datetime.timezone.utc)


def new_mdf():
    m = MDF(version="4.10")
    m.header.start_time = MDF_START
    return m


def bench_signals(n, rate):
    t = np.arange(n) / rate
    return [
        Signal(np.array(tone(n, rate, 90.0, 3.5)), t, name="acc_pinion", unit="m/s^2"),
        Signal(np.array([150.0 + x for x in tone(n, rate, 7.0, 4.0)], dtype=np.float32), t,
               name="torque_in", unit="N*m"),
        Signal(np.array([int(round(x)) for x in tone(n, rate, 210.0, 12000.0)], dtype=np.int16), t,
               name="mic_front", unit="Pa"),
        Signal(np.array([5 if (i % 40) < 4 else 0 for i in range(n)], dtype=np.uint8), t,
               name="tacho", unit="V"),
    ]


def write_mdf_bench():
    m = new_mdf()
    m.append(bench_signals(200, 2000.0), acq_name="bench", comment="bench run")
    m.save(path("mdf4_plain.mf4"), overwrite=True, compression=0)
    m = new_mdf()
    m.configure(write_fragment_size=1024)
    m.append(bench_signals(200, 2000.0), acq_name="bench", comment="bench run")
    m.save(path("mdf4_deflate.mf4"), overwrite=True, compression=1)
    m.save(path("mdf4_transposed.mf4"), overwrite=True, compression=2)


def write_mdf_two_rates():
    m = new_mdf()
    m.configure(write_fragment_size=1024)
    slow = 100.0
    ts = np.arange(10) / slow
    m.append([Signal(np.linspace(60.0, 61.0, 10, dtype=np.float32), ts, name="oil_temp", unit="degC"),
              Signal(np.linspace(150.0, 152.0, 10), ts, name="torque_mean", unit="N*m")],
             acq_name="slow", comment="1 s means")
    fast = 4000.0
    n = 240
    tf = np.arange(n) / fast
    m.append([Signal(np.array(tone(n, fast, 300.0, 2.0)), tf, name="acc_pinion", unit="m/s^2"),
              Signal(np.array(tone(n, fast, 600.0, 1.0, 0.4), dtype=np.float32), tf,
                     name="acc_ring", unit="m/s^2"),
              Signal(np.array([5 if (i % 50) < 5 else 0 for i in range(n)], dtype=np.uint8), tf,
                     name="tacho", unit="V")],
             acq_name="vib", comment="vibration")
    m.save(path("mdf4_two_rates.mf4"), overwrite=True, compression=0)


def write_mdf_conversions():
    m = new_mdf()
    rate = 1000.0
    n = 64
    t = np.arange(n) / rate
    i = np.arange(n)
    m.append([
        Signal((i * 37 % 2000 - 1000).astype(np.int16), t, name="acc_lin", unit="m/s^2",
               conversion={"a": 0.01, "b": 0.5}),
        # Raw values below 46341: asammdf 8.8.35 squares int32 raw values in int32.
        Signal((i * 500).astype(np.int32), t, name="acc_rat", unit="m/s^2",
               conversion={"P1": 0.001, "P2": 2.0, "P3": 1.0, "P4": 0.0, "P5": 0.01, "P6": 4.0}),
        Signal((i * 40).astype(np.uint16), t, name="torque_tabi", unit="N*m",
               conversion={"raw_0": 0, "phys_0": 0.0, "raw_1": 1000, "phys_1": 50.0,
                           "raw_2": 2000, "phys_2": 75.0, "interpolation": True}),
        Signal((i % 41).astype(np.uint8), t, name="torque_tab", unit="N*m",
               conversion={"raw_0": 0, "phys_0": 0.0, "raw_1": 10, "phys_1": 100.0,
                           "raw_2": 20, "phys_2": 150.0, "raw_3": 30, "phys_3": 160.0}),
        Signal(i * 0.0625 - 0.5, t, name="mic_rtab", unit="Pa",
               conversion={"lower_0": 0.0, "upper_0": 1.0, "phys_0": 1.0,
                           "lower_1": 1.0, "upper_1": 2.0, "phys_1": 2.0,
                           "lower_2": 2.0, "upper_2": 3.0, "phys_2": 3.0, "default": -1.0}),
        Signal((i * 3).astype(np.uint32), t, name="tacho_u32", unit="V"),
        Signal((i * 123456789 - 4000000000).astype(np.int64), t, name="acc_i64", unit="m/s^2"),
        Signal((i % 2).astype(np.uint8), t, name="status",
               conversion={"val_0": 0, "text_0": b"off", "val_1": 1, "text_1": b"on",
                           "default": b"?"}),
    ], acq_name="conversions", comment="conversions")
    m.save(path("mdf4_conversions.mf4"), overwrite=True, compression=0)


# ---------------------------------------------------------------- MDF4 byte by byte


class Mdf4Bytes:
    """Blocks laid out one after the other, 8-byte aligned; links patched by name."""

    def __init__(self):
        ident = b"MDF     4.10    crafted " + bytes(4) + struct.pack("<H", 410) + bytes(34)
        self.buf = bytearray(ident)
        self.hd = self.block(b"##HD", [0] * 6, bytes(32))

    def block(self, bid, links, data):
        while len(self.buf) % 8:
            self.buf.append(0)
        at = len(self.buf)
        self.buf += bid + struct.pack("<IQQ", 0, 24 + 8 * len(links) + len(data), len(links))
        self.buf += b"".join(struct.pack("<Q", x) for x in links) + data
        return at

    def link(self, at, i, value):
        struct.pack_into("<Q", self.buf, at + 24 + 8 * i, value)

    def text(self, s, bid=b"##TX"):
        if not s:
            return 0
        data = s.encode("utf-8") + b"\0"
        data += bytes(-len(data) % 8)
        return self.block(bid, [], data)

    def conversion(self, cc_type, values, unit=""):
        data = struct.pack("<BBHHHdd", cc_type, 0, 0, 0, len(values), 0.0, 0.0)
        data += b"".join(struct.pack("<d", v) for v in values)
        return self.block(b"##CC", [0, self.text(unit), 0, 0], data)

    def channel(self, name, unit, cn_type, sync, data_type, bit_offset, byte_offset, bits,
                conversion=0, data=0):
        d = struct.pack("<BBBBIIIIBBH", cn_type, sync, data_type, bit_offset, byte_offset, bits,
                        0, 0, 0, 0, 0) + bytes(48)
        return self.block(b"##CN", [0, 0, self.text(name), 0, conversion, data, self.text(unit), 0],
                          d)

    def chain(self, blocks, next_index=0):
        for a, b in zip(blocks, blocks[1:]):
            self.link(a, next_index, b)
        return blocks[0] if blocks else 0


def write_mdf_unsorted():
    b = Mdf4Bytes()
    start_ns = int(MDF_START.timestamp() * 1e9)
    struct.pack_into("<Q", b.buf, b.hd + 24 + 48, start_ns)
    fh_md = b.text("<FHcomment><TX>crafted</TX><tool_id>make_format_fixtures.py</tool_id>"
                   "<tool_vendor>axlediag</tool_vendor><tool_version>1</tool_version></FHcomment>",
                   b"##MD")
    fh = b.block(b"##FH", [0, fh_md], struct.pack("<QhhB3x", start_ns, 0, 0, 0))
    b.link(b.hd, 1, fh)
    # Group 1 (record ID 1), 1000 Hz: record of 21 bytes.
    n1 = 40
    ch1 = [
        b.channel("time", "s", 2, 1, 0, 0, 0, 32, conversion=b.conversion(1, [0.0, 1e-6])),
        b.channel("tacho_bits", "V", 0, 0, 0, 0, 4, 4),
        # No channel unit: the conversion's unit applies.
        b.channel("acc_bits", "", 0, 0, 2, 4, 4, 12,
                  conversion=b.conversion(1, [0.0, 0.001], unit="m/s^2")),
        b.channel("acc_u24", "m/s^2", 0, 0, 0, 0, 6, 24,
                  conversion=b.conversion(2, [0.0, 1.0, 0.0, 0.0, 0.0, 1000.0])),
        b.channel("acc_be", "m/s^2", 0, 0, 5, 0, 9, 64),
        b.channel("mic_f16", "Pa", 0, 0, 4, 0, 17, 16),
        b.channel("torque_be", "N*m", 0, 0, 3, 0, 19, 16),
    ]
    # Group 2 (record ID 2), 100 Hz: virtual time master, u16 torque, an 8-byte offset into the
    # signal data of a UTF-8 channel of variable length (group 3, record ID 3).
    n2 = 4
    notes = ["start", "drive", "coast", "end of run"]
    vlsd_cg = b.block(b"##CG", [0] * 6, struct.pack("<QQHHIII", 3, n2, 1, 0, 0,
                                                    sum(4 + len(s) for s in notes), 0))
    ch2 = [
        b.channel("t", "s", 3, 1, 0, 0, 0, 0, conversion=b.conversion(1, [0.0, 0.01])),
        b.channel("torque_out", "N*m", 0, 0, 0, 0, 0, 16),
        b.channel("note", "", 1, 0, 7, 0, 2, 64, data=vlsd_cg),
    ]
    cg1 = b.block(b"##CG", [0, b.chain(ch1), b.text("vib"), 0, 0, 0],
                  struct.pack("<QQHHIII", 1, n1, 0, 0, 0, 21, 0))
    cg2 = b.block(b"##CG", [0, b.chain(ch2), b.text("slow"), 0, 0, 0],
                  struct.pack("<QQHHIII", 2, n2, 0, 0, 0, 10, 0))
    b.chain([cg1, cg2, vlsd_cg])
    values = {"tacho_bits": [], "acc_bits": [], "acc_u24": [], "acc_be": [], "mic_f16": [],
              "torque_be": []}

    def record1(i):
        nib = i % 16
        bits12 = (i * 397) % 4096 - 2048
        u24 = (i * 70001) % (1 << 24)
        be = 0.75 * math.sin(2 * math.pi * 125.0 * i / 1000.0)
        f16 = i * 0.25 - 3.0
        tq = -300 + 17 * i
        two = (nib | ((bits12 & 0xFFF) << 4)).to_bytes(2, "little")
        return (struct.pack("<BI", 1, 5000 + 1000 * i) + two + u24.to_bytes(3, "little")
                + struct.pack(">d", be) + struct.pack("<e", f16) + struct.pack(">h", tq))

    data = bytearray()
    offsets = []
    at = 0
    for s in notes:
        offsets.append(at)
        at += 4 + len(s.encode())
    k = 0
    for i in range(n1):
        data += record1(i)
        if i % 10 == 9:
            note = notes[k].encode()
            data += struct.pack("<BI", 3, len(note)) + note
            data += struct.pack("<BHQ", 2, 140 + 3 * k, offsets[k])
            k += 1
    dt = b.block(b"##DT", [], bytes(data))
    dg = b.block(b"##DG", [0, cg1, dt, 0], struct.pack("<B7x", 1))
    b.link(b.hd, 0, dg)
    with open(path("mdf4_unsorted.mf4"), "wb") as f:
        f.write(bytes(b.buf))


def write_mdf_serial():
    m = new_mdf()
    m.header.comment = ('<HDcomment><TX>end-of-line test</TX><common_properties>'
                        '<tree name="DAQ"><e name="serial">NI-4711</e></tree>'
                        '<e name="serial_number">AX-0213</e></common_properties></HDcomment>')
    m.append(bench_signals(64, 2000.0), acq_name="bench", comment="bench run")
    m.save(path("mdf4_serial.mf4"), overwrite=True, compression=0)


def expected_mdf(name):
    m = MDF(path(name))
    start = m.header.start_time.astimezone(datetime.timezone.utc)
    groups = []
    for gi, grp in enumerate(m.groups):
        if grp.channel_group.flags & 1:  # variable-length signal data, not a group of its own
            continue
        master = m.masters_db.get(gi)
        t = m.get_master(gi)
        n = len(t)
        channels = []
        for ci, ch in enumerate(grp.channels):
            if ci == master:
                continue
            sig = m.get(group=gi, index=ci)
            numeric = sig.samples.dtype.kind in "iuf"
            channels.append({
                "name": ch.name,
                "unit": sig.unit,
                "numeric": bool(numeric),
                "values": [float(v) for v in sig.samples] if numeric
                else [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
                      for v in sig.samples],
            })
        groups.append({
            "index": gi,
            "acq_name": grp.channel_group.acq_name,
            "samples": n,
            "t0_s": float(t[0]) if n else None,
            "rate_hz": (n - 1) / float(t[-1] - t[0]) if n > 1 else None,
            "start_time": (start + datetime.timedelta(seconds=float(t[0]) if n else 0.0))
            .isoformat(timespec="milliseconds").replace("+00:00", "Z"),
            "channels": channels,
        })
    m.close()
    return {"peer": f"asammdf {asammdf.__version__}", "groups": groups}


MDF4_FILES = ["mdf4_plain.mf4", "mdf4_deflate.mf4", "mdf4_transposed.mf4", "mdf4_two_rates.mf4",
              "mdf4_conversions.mf4", "mdf4_unsorted.mf4"]


# Fixtures without expected values, written alone when named on the command line.
ALONE = {"tdms_serial.tdms": write_serial_tdms, "mdf4_serial.mf4": write_mdf_serial}


def main():
    os.makedirs(OUT, exist_ok=True)
    if len(sys.argv) > 1:
        for n in sys.argv[1:]:
            ALONE[n]()
            print(f"{n}: {os.path.getsize(path(n))} bytes")
        return
    for write in ALONE.values():
        write()
    write_contiguous()
    write_types()
    write_interleaved()
    write_segments()
    write_uff("uff_ascii.uff", binary=0)
    write_uff("uff_binary.uff", binary=1)
    expected = {"peers": PEERS, "files": {}}
    for n in ["tdms_contiguous.tdms", "tdms_types.tdms", "tdms_interleaved.tdms",
              "tdms_segments.tdms"]:
        expected["files"][n] = expected_tdms(n)
    for n in ["uff_ascii.uff", "uff_binary.uff"]:
        expected["files"][n] = expected_uff(n)
    with open(path("expected.json"), "w", encoding="utf-8") as f:
        json.dump(expected, f, indent=1, sort_keys=True)
        f.write("\n")
    write_mdf_bench()
    write_mdf_two_rates()
    write_mdf_conversions()
    write_mdf_unsorted()
    mdf = {"peers": PEERS, "files": {}}
    for n in MDF4_FILES:
        mdf["files"][n] = expected_mdf(n)
    with open(path("expected_mdf4.json"), "w", encoding="utf-8") as f:
        json.dump(mdf, f, indent=1, sort_keys=True)
        f.write("\n")
    for n in sorted(os.listdir(OUT)):
        print(f"{n}: {os.path.getsize(path(n))} bytes")


if __name__ == "__main__":
    main()
