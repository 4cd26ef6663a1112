#!/usr/bin/env python3
"""Rewrite the gallery's PNGs (8-bit RGB, as plotters writes them) as 8-bit palette PNGs: the 256
most frequent colours, every other pixel mapped to the nearest of them (the antialiased edges of
dots and letters), compressed at zlib level 9. A snapshot picture has 24 colour levels, so the
dots keep their colours exactly. Python's standard library only.
Usage: python3 docs/gallery/shrink_png.py FILE.png ..."""
import struct
import sys
import zlib
from collections import Counter


def chunks(data):
    i = 8
    while i < len(data):
        n = struct.unpack('>I', data[i:i + 4])[0]
        yield data[i + 4:i + 8], data[i + 8:i + 8 + n]
        i += 12 + n


def read_rgb(path):
    data = open(path, 'rb').read()
    assert data[:8] == b'\x89PNG\r\n\x1a\n', f'{path}: not a PNG'
    idat = b''
    for kind, body in chunks(data):
        if kind == b'IHDR':
            w, h, depth, colour, _, _, interlace = struct.unpack('>IIBBBBB', body)
        elif kind == b'IDAT':
            idat += body
    if (depth, colour, interlace) != (8, 2, 0):
        raise SystemExit(f'{path}: not an 8-bit RGB PNG (already shrunk?)')
    raw = zlib.decompress(idat)
    stride = 3 * w
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - 3] if x >= 3 else 0
            b = prev[x]
            c = prev[x - 3] if x >= 3 else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, rows


def chunk(kind, body):
    return struct.pack('>I', len(body)) + kind + body + struct.pack('>I', zlib.crc32(kind + body))


def shrink(path):
    w, h, rows = read_rgb(path)
    pixels = [r[x:x + 3] for r in rows for x in range(0, len(r), 3)]
    palette = [c for c, _ in Counter(pixels).most_common(256)]
    index = {c: i for i, c in enumerate(palette)}
    nearest = {}

    def lookup(c):
        if c in index:
            return index[c]
        if c not in nearest:
            nearest[c] = min(range(len(palette)),
                             key=lambda i: sum((p - q) ** 2 for p, q in zip(palette[i], c)))
        return nearest[c]

    raw = bytearray()
    for y in range(h):
        raw.append(0)
        raw.extend(lookup(pixels[y * w + x]) for x in range(w))
    out = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 3, 0, 0, 0))
    out += chunk(b'PLTE', b''.join(palette)) + chunk(b'IDAT', zlib.compress(bytes(raw), 9))
    out += chunk(b'IEND', b'')
    open(path, 'wb').write(out)


for p in sys.argv[1:]:
    shrink(p)
