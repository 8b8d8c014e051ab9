#!/usr/bin/env python3
"""PPM (P6) to PNG with the standard library only (no image tools needed)."""
import struct
import sys
import zlib


def read_ppm(path):
    parts = open(path, "rb").read().split(maxsplit=4)
    return int(parts[1]), int(parts[2]), parts[4]


def grid(images, cols):
    """Tiles equally sized images, row by row."""
    w, h = images[0][0], images[0][1]
    rows = (len(images) + cols - 1) // cols
    out = bytearray(b"\xff" * (3 * w * cols * h * rows))
    for k, (_, _, pix) in enumerate(images):
        r, c = divmod(k, cols)
        for y in range(h):
            o = 3 * ((r * h + y) * w * cols + c * w)
            out[o:o + 3 * w] = pix[3 * w * y:3 * w * (y + 1)]
    return w * cols, h * rows, bytes(out)


def write_png(w, h, pix, dst):
    raw = b"".join(b"\x00" + pix[y * 3 * w:(y + 1) * 3 * w] for y in range(h))

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    open(dst, "wb").write(png)


if __name__ == "__main__":
    # ppm_to_png.py [--cols N] OUT.png IN.ppm [IN.ppm ...]: several inputs are tiled N (2) per row
    args = sys.argv[1:]
    cols = 2
    if args[:1] == ["--cols"]:
        cols, args = int(args[1]), args[2:]
    ims = [read_ppm(p) for p in args[1:]]
    write_png(*(grid(ims, cols) if len(ims) > 1 else ims[0]), args[0])
