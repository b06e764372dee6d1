#!/usr/bin/env python3
"""Checks that a PNG screenshot shows a rendered page, not a blank or an error page.

Usage: check_png.py shot.png [min_ink_fraction]

Decodes the PNG with the standard library only (zlib; 8-bit RGB/RGBA, no interlace), then
requires (1) at least `min_ink_fraction` (default 0.02) of the pixels to be non-white, and
(2) coloured pixels (the verdict box and the plot lines), not only greys.
Exit 0 when both hold; prints the figures either way.
"""
import struct
import sys
import zlib


def read_png(path):
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise SystemExit(f"{path}: not a PNG")
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or ctype not in (2, 6) or interlace:
                raise SystemExit(f"{path}: unsupported PNG (depth {depth}, type {ctype})")
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    i = 0
    for _ in range(h):
        f = raw[i]
        line = bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[x] = (line[x] + pr) & 255
        rows.append(line)
        prev = line
    return w, h, bpp, rows


def main():
    path = sys.argv[1]
    min_ink = float(sys.argv[2]) if len(sys.argv) > 2 else 0.02
    w, h, bpp, rows = read_png(path)
    ink = coloured = total = 0
    for line in rows[::2]:
        for x in range(0, w * bpp, bpp * 2):
            r, g, b = line[x], line[x + 1], line[x + 2]
            total += 1
            if min(r, g, b) < 235:
                ink += 1
            if max(r, g, b) - min(r, g, b) > 40:
                coloured += 1
    print(f"{path}: {w}x{h}, ink {ink / total:.3f}, coloured {coloured / total:.4f}")
    if ink / total < min_ink or coloured / total < 0.001:
        raise SystemExit("screenshot looks blank or uncoloured")


if __name__ == "__main__":
    main()
