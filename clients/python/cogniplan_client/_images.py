"""Small image codecs so that map files load with numpy alone: PNG (every colour type and bit
depth, not interlaced) and binary/ASCII PGM/PPM (P2, P3, P5, P6). Other formats (or interlaced
PNGs) are read through Pillow when it is installed.

Decoded images are ``uint8`` arrays of shape ``(H, W, C)``: C = 1 grey, 2 grey + alpha, 3 RGB,
4 RGBA (16-bit samples are scaled to 8 bits by taking the high byte, as Pillow and libpng do).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any, Union

import numpy as np

PathOrBytes = Union[str, Path, bytes, bytearray, memoryview]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class ImageError(ValueError):
    """An image that cannot be decoded; the message names the source."""


def _read(src: PathOrBytes) -> tuple[bytes, str]:
    if isinstance(src, (bytes, bytearray, memoryview)):
        return bytes(src), "<bytes>"
    p = Path(src)
    try:
        return p.read_bytes(), str(p)
    except OSError as e:
        raise ImageError(f"cannot read image {p}: {e.strerror or e}") from e


def read_image(src: PathOrBytes) -> np.ndarray:
    """Decodes an image file or its bytes to ``uint8`` ``(H, W, C)``."""
    data, label = _read(src)
    try:
        if data.startswith(PNG_SIGNATURE):
            return decode_png(data, label)
        if data[:2] in (b"P2", b"P3", b"P5", b"P6"):
            return decode_pnm(data, label)
    except _NeedPillow as e:
        return _pillow(data, label, str(e))
    return _pillow(data, label, "not a PNG or PGM/PPM image")


class _NeedPillow(Exception):
    pass


def _pillow(data: bytes, label: str, why: str) -> np.ndarray:
    try:
        from PIL import Image
    except ImportError:
        raise ImageError(
            f"{label}: {why}; install Pillow (pip install pillow) to read other image formats"
        ) from None
    import io

    try:
        img: Any = Image.open(io.BytesIO(data))
        img.load()
    except Exception as e:  # Pillow raises many types
        raise ImageError(f"{label}: cannot decode image: {e}") from e
    mode = img.mode
    if mode in ("1", "L", "P", "I", "I;16", "F"):
        if mode == "P":
            img = img.convert("RGBA")
        elif mode != "L":
            img = img.convert("L")
    elif mode not in ("LA", "RGB", "RGBA"):
        img = img.convert("RGBA")
    a = np.asarray(img, dtype=np.uint8)
    return a[:, :, None] if a.ndim == 2 else a


# ------------------------------------------------------------------------------------------ PNG

_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def decode_png(data: bytes, label: str = "<bytes>") -> np.ndarray:
    """Decodes a PNG to ``uint8`` ``(H, W, C)`` (palettes expand to RGB or RGBA); a broken one
    raises :class:`ImageError`."""
    try:
        return _decode_png(data, label)
    except (struct.error, IndexError) as e:
        raise ImageError(f"{label}: broken PNG: {e}") from e


def _decode_png(data: bytes, label: str) -> np.ndarray:
    pos = len(PNG_SIGNATURE)
    ihdr = None
    palette = None
    trns = None
    idat = []
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        ctype = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif ctype == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif ctype == b"tRNS":
            trns = body
        elif ctype == b"IDAT":
            idat.append(body)
        elif ctype == b"IEND":
            break
    if ihdr is None:
        raise ImageError(f"{label}: PNG without an IHDR chunk")
    width, height, depth, ctype_, _comp, _filt, interlace = ihdr
    if width == 0 or height == 0:
        raise ImageError(f"{label}: image has zero size ({width}x{height})")
    if ctype_ not in _CHANNELS:
        raise ImageError(f"{label}: unknown PNG colour type {ctype_}")
    if interlace:
        raise _NeedPillow("interlaced PNGs need Pillow")
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as e:
        raise ImageError(f"{label}: corrupt PNG data: {e}") from e
    chans = _CHANNELS[ctype_]
    bits = depth * chans
    bpp = max(1, bits // 8)
    stride = (width * bits + 7) // 8
    if len(raw) < height * (stride + 1):
        raise ImageError(f"{label}: truncated PNG data")
    rows = _unfilter(raw, height, stride, bpp, label)
    # Samples.
    if depth == 16:
        samples = rows.reshape(height, -1)[:, 0::2][:, : width * chans]
    elif depth == 8:
        samples = rows[:, : width * chans]
    else:
        bitsarr = np.unpackbits(rows, axis=1)[:, : width * depth]
        shifts = (depth - 1 - np.arange(depth)).astype(np.uint8)
        samples = (bitsarr.reshape(height, width, depth) << shifts).sum(axis=2).astype(np.uint8)
    samples = samples.reshape(height, width, chans)
    if ctype_ == 3:
        if palette is None:
            raise ImageError(f"{label}: palette PNG without a PLTE chunk")
        idx = samples[:, :, 0]
        if idx.max(initial=0) >= len(palette):
            raise ImageError(f"{label}: palette index out of range")
        rgb = palette[idx]
        if trns is not None:
            alpha = np.full(len(palette), 255, np.uint8)
            t = np.frombuffer(trns, dtype=np.uint8)[: len(palette)]
            alpha[: len(t)] = t
            return np.concatenate([rgb, alpha[idx][:, :, None]], axis=2)
        return np.asarray(rgb, dtype=np.uint8)
    if depth < 8 and ctype_ == 0:
        samples = (samples.astype(np.uint16) * 255 // ((1 << depth) - 1)).astype(np.uint8)
    return np.ascontiguousarray(samples)


def _unfilter(raw: bytes, height: int, stride: int, bpp: int, label: str) -> np.ndarray:
    buf = np.frombuffer(raw, dtype=np.uint8)[: height * (stride + 1)].reshape(height, stride + 1)
    filters = buf[:, 0]
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for y in range(height):
        f = int(filters[y])
        line = buf[y, 1:]
        if f == 0:
            cur = line.copy()
        elif f == 1:  # Sub: cumulative sums per byte lane
            cur = np.empty(stride, dtype=np.uint8)
            for c in range(bpp):
                cur[c::bpp] = np.cumsum(line[c::bpp], dtype=np.uint64) % 256
        elif f == 2:  # Up
            cur = line + prev
        elif f in (3, 4):  # Average, Paeth: sequential along the row
            cur = _sequential(f, line.tolist(), prev.tolist(), bpp)
        else:
            raise ImageError(f"{label}: unknown PNG filter type {f} in row {y}")
        out[y] = cur
        prev = out[y]
    return out


def _sequential(f: int, line: list[int], prev: list[int], bpp: int) -> np.ndarray:
    n = len(line)
    cur = [0] * n
    if f == 3:
        for i in range(n):
            a = cur[i - bpp] if i >= bpp else 0
            cur[i] = (line[i] + ((a + prev[i]) >> 1)) & 0xFF
    else:
        for i in range(n):
            if i >= bpp:
                a = cur[i - bpp]
                c = prev[i - bpp]
            else:
                a = c = 0
            b = prev[i]
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            if pa <= pb and pa <= pc:
                pr = a
            elif pb <= pc:
                pr = b
            else:
                pr = c
            cur[i] = (line[i] + pr) & 0xFF
    return np.array(cur, dtype=np.uint8)


def encode_png(pixels: np.ndarray, level: int = 6) -> bytes:
    """Encodes ``uint8`` ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA as a PNG
    (``level``: zlib's compression level, 0..9)."""
    a = np.asarray(pixels)
    if a.dtype != np.uint8:
        raise ValueError(f"PNG pixels must be uint8, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"PNG pixels must be HxW or HxWxC (C = 1..4), got shape {a.shape}")
    h, w, c = a.shape
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * c)], axis=1)

    def chunk(t: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + t + body + struct.pack(">I", zlib.crc32(t + body))

    return (
        PNG_SIGNATURE
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), level))
        + chunk(b"IEND", b"")
    )


# ------------------------------------------------------------------------------------ PGM / PPM


def decode_pnm(data: bytes, label: str = "<bytes>") -> np.ndarray:
    """Decodes P2/P5 (grey) and P3/P6 (RGB) Netpbm images to ``uint8`` ``(H, W, C)``."""
    magic = data[:2]
    pos = 2
    fields: list[int] = []
    while len(fields) < 3:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace() and data[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise ImageError(f"{label}: truncated Netpbm header")
        try:
            fields.append(int(data[start:pos]))
        except ValueError:
            raise ImageError(f"{label}: bad Netpbm header value {data[start:pos]!r}") from None
    width, height, maxval = fields
    if width == 0 or height == 0:
        raise ImageError(f"{label}: image has zero size ({width}x{height})")
    if not 0 < maxval < 65536:
        raise ImageError(f"{label}: Netpbm maxval {maxval} out of range")
    chans = 1 if magic in (b"P2", b"P5") else 3
    n = width * height * chans
    if magic in (b"P5", b"P6"):
        pos += 1  # exactly one whitespace byte after maxval
        size = 2 if maxval > 255 else 1
        body = data[pos : pos + n * size]
        if len(body) < n * size:
            raise ImageError(f"{label}: truncated Netpbm pixel data")
        vals = np.frombuffer(body, dtype=">u2" if size == 2 else np.uint8).astype(np.uint32)
    else:
        text = data[pos:]
        lines = [ln.split(b"#", 1)[0] for ln in text.splitlines()]
        toks = b" ".join(lines).split()
        if len(toks) < n:
            raise ImageError(f"{label}: truncated Netpbm pixel data")
        vals = np.array([int(t) for t in toks[:n]], dtype=np.uint32)
    if maxval != 255:
        vals = (vals * 255 + maxval // 2) // maxval
    return vals.astype(np.uint8).reshape(height, width, chans)
