"""A nav_msgs/OccupancyGrid as the server's JSON grid, with its cells as a belief PNG.

A gmapping map is 4000 x 4000 cells: as a JSON list of numbers that is 64 MB that Python encodes
and the server parses on every plan (2.2 to 3.6 s a pose change, measured). As a PNG it is about
95 kB (the measured map), encoded once per map message. The standard library only (zlib, struct,
base64).

The cells are classified here, with the server's rule and defaults (a threshold of 0 is the
default, as on the server): -1 unknown, 0..free_max free,
occupied_min..100 occupied, anything between unknown. The PNG is the server's belief image (255
free, 127 unknown, 0 occupied), image row r = grid row r, as the server reads `png_base64`.
"""
import array
import base64
import struct
import zlib

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FREE, UNKNOWN, OCCUPIED = 255, 127, 0
BAD = 1  # a byte no valid cell becomes: marks values outside -1 and 0..100
#: The server's default thresholds (map::ros::Thresholds).
DEFAULT_FREE_MAX = 19
DEFAULT_OCCUPIED_MIN = 65


class BadCells(ValueError):
    """A cell value that is neither -1 nor 0..100."""


def check_thresholds(free_max, occupied_min):
    """The thresholds as the server takes them: 0 is the default (19 and 65), others must be
    integers in 1..100 with free_max < occupied_min; ValueError otherwise."""
    for v in (free_max, occupied_min):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError("~free_threshold and ~occupied_threshold must be integers, not %r and %r"
                             % (free_max, occupied_min))
    f, o = free_max or DEFAULT_FREE_MAX, occupied_min or DEFAULT_OCCUPIED_MIN
    if not (1 <= f < o <= 100):
        raise ValueError("~free_threshold (%d%s) must be below ~occupied_threshold (%d%s), both in 1..100 "
                         "(0: the default)" % (free_max, " = %d" % f if not free_max else "",
                                               occupied_min, " = %d" % o if not occupied_min else ""))
    return f, o


def _table(free_max, occupied_min):
    t = bytearray(256)
    for b in range(256):
        v = b - 256 if b > 127 else b  # the int8 value of byte b
        if v == -1:
            t[b] = UNKNOWN
        elif v < -1 or v > 100:
            t[b] = BAD
        elif v <= free_max:
            t[b] = FREE
        elif v >= occupied_min:
            t[b] = OCCUPIED
        else:
            t[b] = UNKNOWN
    return bytes(t)


def _int8_bytes(data):
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data)
    try:
        return array.array("b", data).tobytes()
    except OverflowError as e:  # a value beyond -128..127 in a list built by hand
        bad = next(i for i, v in enumerate(data) if not -128 <= v <= 127)
        raise BadCells("cell %d holds %r, not -1 (unknown) or 0..100" % (bad, data[bad])) from e


def belief_png(width, height, data, free_max=DEFAULT_FREE_MAX, occupied_min=DEFAULT_OCCUPIED_MIN, level=1):
    """The PNG bytes of an OccupancyGrid's cells (row-major, `width` x `height`); BadCells names the
    first cell that is not -1 or 0..100, ValueError a cell count that does not match."""
    raw = _int8_bytes(data)
    if width <= 0 or height <= 0 or len(raw) != width * height:
        raise ValueError("the map has %d cells but width x height = %d x %d" % (len(raw), width, height))
    pixels = raw.translate(_table(free_max, occupied_min))
    bad = pixels.find(BAD)
    if bad >= 0:
        v = raw[bad] - 256 if raw[bad] > 127 else raw[bad]
        raise BadCells("the map's cell (%d, %d) holds %d, not -1 (unknown) or 0..100" % (bad % width, bad // width, v))
    rows = b"".join(b"\x00" + pixels[y * width:(y + 1) * width] for y in range(height))

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    return (PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows, level)) + chunk(b"IEND", b""))


def grid_json(msg, free_max=DEFAULT_FREE_MAX, occupied_min=DEFAULT_OCCUPIED_MIN):
    """The server's `grid` object for a nav_msgs/OccupancyGrid message."""
    info = msg.info
    png = belief_png(info.width, info.height, msg.data, free_max, occupied_min)
    return {
        "width": info.width, "height": info.height, "resolution": info.resolution,
        "origin": {"x": info.origin.position.x, "y": info.origin.position.y},
        "png_base64": base64.b64encode(png).decode("ascii"),
    }


def read_grey_png(png):
    """(width, height, pixels) of an 8-bit grey, non-interlaced PNG with unfiltered rows, as the
    server writes layouts and P(free) with extras.png; ValueError for any other or broken PNG."""
    try:
        return _read_grey_png(png)
    except (struct.error, zlib.error, IndexError) as e:
        raise ValueError("a broken PNG: %s" % e) from e


def _read_grey_png(png):
    if png[:8] != PNG_SIGNATURE:
        raise ValueError("not a PNG")
    pos, idat, head = 8, [], None
    while pos + 8 <= len(png):
        n, kind = struct.unpack(">I4s", png[pos:pos + 8])
        if pos + 12 + n > len(png):
            raise ValueError("a broken PNG: its %r chunk runs past the end" % kind)
        body = png[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            head = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + n
    if head is None or head[2:] != (8, 0, 0, 0, 0):
        raise ValueError("expected an 8-bit grey, non-interlaced PNG, got IHDR %r" % (head,))
    w, h = head[0], head[1]
    rows = zlib.decompress(b"".join(idat))
    if len(rows) != h * (w + 1):
        raise ValueError("the PNG's data is %d bytes, not %d rows of %d" % (len(rows), h, w + 1))
    if any(rows[y * (w + 1)] != 0 for y in range(h)):
        raise ValueError("the PNG has filtered rows (the server writes unfiltered ones)")
    return w, h, b"".join(rows[y * (w + 1) + 1:(y + 1) * (w + 1)] for y in range(h))


def _signed(values):
    return bytes(v & 0xFF for v in values)


#: Layout pixels (255 free, 127 unknown, < 100 occupied) -> OccupancyGrid bytes (0, -1, 100).
LAYOUT_CELLS = _signed([100 if v < 100 else (0 if v > 160 else -1) for v in range(256)])
#: P(free) pixels (round(255 p)) -> OccupancyGrid values round(100 p).
PERCENT = _signed([int(round(v * 100.0 / 255.0)) for v in range(256)])


def grid_cells(png, table):
    """(width, height, int8 cells as an array) of a server PNG through a 256-entry table."""
    w, h, px = read_grey_png(png)
    return w, h, array.array("b", px.translate(table))
