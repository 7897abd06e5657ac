#!/usr/bin/env python3
"""Converts a 24/32-bit TrueColor XWD screen dump (``xwd -root``) to PNG, with numpy and Pillow.

    xwd2png.py IN.xwd OUT.png [--crop X,Y,W,H]
"""

from __future__ import annotations

import argparse
import struct
import sys

import numpy as np
from PIL import Image


def read_xwd(data: bytes) -> np.ndarray:
    """The image of an XWD dump as an (H, W, 3) uint8 array."""
    for endian in (">", "<"):
        head = struct.unpack(endian + "25I", data[:100])
        if 100 <= head[0] < 4096 and head[1] == 7:
            break
    else:
        raise ValueError("not an XWD (version 7) file")
    header_size, _, fmt, _, width, height, _, byte_order = head[:8]
    bpp, bytes_per_line = head[11], head[12]
    red, green, blue = head[14:17]
    ncolors = head[19]
    if fmt != 2 or bpp not in (24, 32):
        raise ValueError(f"only ZPixmap with 24 or 32 bits per pixel is supported (format {fmt}, {bpp} bpp)")
    off = header_size + 12 * ncolors
    step = bpp // 8
    rows = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=off).reshape(height, bytes_per_line)
    px = rows[:, : width * step].reshape(height, width, step).astype(np.uint32)
    order = range(step) if byte_order == 0 else range(step - 1, -1, -1)  # 0 = LSBFirst
    value = sum(px[:, :, i] << (8 * k) for k, i in enumerate(order))

    def channel(mask: int) -> np.ndarray:
        shift = (mask & -mask).bit_length() - 1
        return ((value & mask) >> shift).astype(np.uint8)

    return np.dstack([channel(red), channel(green), channel(blue)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("xwd")
    ap.add_argument("png")
    ap.add_argument("--crop", help="X,Y,W,H")
    a = ap.parse_args()
    with open(a.xwd, "rb") as f:
        img = read_xwd(f.read())
    if a.crop:
        x, y, w, h = (int(v) for v in a.crop.split(","))
        img = img[y : y + h, x : x + w]
    Image.fromarray(img).save(a.png, optimize=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
