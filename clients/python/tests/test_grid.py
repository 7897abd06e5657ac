"""Grid loaders and the image codecs (no server needed)."""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from cogniplan_client import Grid
from cogniplan_client.grid import MAX_RESOLUTION, MIN_RESOLUTION
from cogniplan_client._images import decode_png, decode_pnm, encode_png, read_image


def _png(pixels: np.ndarray, ctype: int, filters: list[int], depth: int = 8, palette: bytes | None = None,
         trns: bytes | None = None, width: int | None = None) -> bytes:
    """A hand-made PNG with chosen per-row filters (the reference encoder for the decoder tests)."""
    a = np.asarray(pixels, dtype=np.uint8)
    h = a.shape[0]
    rows = a.reshape(h, -1).astype(np.int32)
    bpp = max(1, {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[ctype] * depth // 8)
    out = bytearray()
    prev = np.zeros(rows.shape[1], np.int32)
    for y in range(h):
        f = filters[y % len(filters)]
        cur = rows[y]
        left = np.concatenate([np.zeros(bpp, np.int32), cur[:-bpp]])
        upleft = np.concatenate([np.zeros(bpp, np.int32), prev[:-bpp]])
        if f == 0:
            enc = cur
        elif f == 1:
            enc = cur - left
        elif f == 2:
            enc = cur - prev
        elif f == 3:
            enc = cur - (left + prev) // 2
        else:
            p = left + prev - upleft
            pa, pb, pc = abs(p - left), abs(p - prev), abs(p - upleft)
            pred = np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, prev, upleft))
            enc = cur - pred
        out.append(f)
        out += (enc % 256).astype(np.uint8).tobytes()
        prev = cur

    def chunk(t: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + t + body + struct.pack(">I", zlib.crc32(t + body))

    width = width or a.shape[1]
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, h, depth, ctype, 0, 0, 0))
    if palette is not None:
        data += chunk(b"PLTE", palette)
    if trns is not None:
        data += chunk(b"tRNS", trns)
    return data + chunk(b"IDAT", zlib.compress(bytes(out))) + chunk(b"IEND", b"")


RNG = np.random.default_rng(7)


@pytest.mark.parametrize("filters", [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4]])
@pytest.mark.parametrize("ctype,chans", [(0, 1), (2, 3), (4, 2), (6, 4)])
def test_png_decoder_handles_every_filter_and_colour_type(filters: list[int], ctype: int, chans: int) -> None:
    px = RNG.integers(0, 256, size=(9, 13, chans), dtype=np.uint8)
    got = decode_png(_png(px, ctype, filters))
    assert got.shape == (9, 13, chans)
    assert np.array_equal(got, px)


def test_png_palette_low_bit_depth_and_16_bit() -> None:
    pal = bytes([0, 0, 0, 127, 127, 127, 255, 255, 255, 10, 20, 30])
    idx = RNG.integers(0, 4, size=(5, 8), dtype=np.uint8)
    packed = np.packbits(np.unpackbits(idx[:, :, None], axis=2)[:, :, 6:].reshape(5, -1), axis=1)
    got = decode_png(_png(packed, 3, [0, 1], depth=2, palette=pal, width=8))
    assert np.array_equal(got, np.frombuffer(pal, np.uint8).reshape(-1, 3)[idx])
    got = decode_png(_png(idx[:, :, None], 3, [2], palette=pal, trns=bytes([0, 255])))
    assert got.shape == (5, 8, 4) and np.array_equal(got[:, :, 3], np.where(idx == 0, 0, 255))
    # 1-bit grey scales to 0/255.
    bits = RNG.integers(0, 2, size=(4, 16), dtype=np.uint8)
    got = decode_png(_png(np.packbits(bits, axis=1), 0, [0], depth=1, width=16))
    assert np.array_equal(got[:, :, 0], bits * 255)
    # 16-bit grey keeps the high byte.
    v16 = RNG.integers(0, 65536, size=(3, 5), dtype=np.uint16)
    got = decode_png(_png(v16.astype(">u2").view(np.uint8).reshape(3, 10), 0, [0, 4], depth=16, width=5))
    assert np.array_equal(got[:, :, 0], (v16 >> 8).astype(np.uint8))


def test_png_encoder_round_trips() -> None:
    for shape in [(7, 5), (7, 5, 3), (7, 5, 4)]:
        px = RNG.integers(0, 256, size=shape, dtype=np.uint8)
        got = decode_png(encode_png(px))
        assert np.array_equal(got.reshape(px.shape), px)


def test_pillow_agrees_where_installed(tmp_path: Path) -> None:
    Image = pytest.importorskip("PIL.Image")
    for mode, shape in [("L", (11, 17)), ("RGB", (11, 17, 3)), ("RGBA", (11, 17, 4)), ("LA", (11, 17, 2))]:
        px = RNG.integers(0, 256, size=shape, dtype=np.uint8)
        p = tmp_path / f"{mode}.png"
        Image.fromarray(px, mode=mode).save(p, optimize=True)
        assert np.array_equal(read_image(p).reshape(px.shape), px), mode
    p = tmp_path / "p.png"
    Image.fromarray(RNG.integers(0, 256, size=(6, 6, 3), dtype=np.uint8)).convert("P").save(p)
    assert np.array_equal(read_image(p)[:, :, :3], np.asarray(Image.open(p).convert("RGB")))


def test_pnm_binary_and_ascii() -> None:
    px = RNG.integers(0, 256, size=(4, 6), dtype=np.uint8)
    p5 = b"P5\n# made by a test\n6 4\n255\n" + px.tobytes()
    assert np.array_equal(decode_pnm(p5)[:, :, 0], px)
    p2 = b"P2\n# c\n3 2\n255\n255 1 127\n208 130 99\n"
    assert decode_pnm(p2)[:, :, 0].tolist() == [[255, 1, 127], [208, 130, 99]]
    p6 = b"P6 2 1 255 " + bytes([1, 2, 3, 4, 5, 6])
    assert decode_pnm(p6).tolist() == [[[1, 2, 3], [4, 5, 6]]]
    p5_16 = b"P5 2 1 65535\n" + np.array([65535, 0], ">u2").tobytes()
    assert decode_pnm(p5_16)[:, :, 0].tolist() == [[255, 0]]


# ------------------------------------------------------------------------------------ Grid


def test_from_ros_keeps_row_major_order_and_checks_counts() -> None:
    g = Grid.from_ros(3, 2, 0.05, (1.0, -2.0), [0, 100, -1, 50, 0, 0])
    assert g.shape == (2, 3) and g.width == 3 and g.height == 2
    assert g.data.dtype == np.int8
    assert g.data.tolist() == [[0, 100, -1], [50, 0, 0]]
    assert g.origin == (1.0, -2.0) and g.resolution == 0.05
    assert g.free_mask().tolist() == [[True, False, False], [False, True, True]]
    assert g.occupied_mask().tolist() == [[False, True, False], [False, False, False]]
    assert g.unknown_mask().tolist() == [[False, False, True], [True, False, False]]
    # int8 bytes as rospy / ROS 2 may hand them over
    b = Grid.from_ros(2, 1, 0.1, (0, 0), np.array([-1, 100], np.int8).tobytes())
    assert b.data.tolist() == [[-1, 100]]
    with pytest.raises(ValueError, match="has 5 cells but width x height = 3 x 2 = 6"):
        Grid.from_ros(3, 2, 0.05, (0, 0), [0] * 5)
    with pytest.raises(ValueError, match="value 101"):
        Grid.from_ros(2, 1, 0.05, (0, 0), [0, 101])
    for bad in (0.0, -0.05, 1e-9, 0.000999, 10.001, 1e6, math.nan, math.inf):
        with pytest.raises(ValueError, match="resolution must be in 0.001..=10.0"):
            Grid(np.zeros((2, 2), np.int8), bad)
    for edge in (MIN_RESOLUTION, MAX_RESOLUTION):
        assert Grid(np.zeros((2, 2), np.int8), edge).resolution == edge


def test_cell_helpers() -> None:
    g = Grid(np.zeros((4, 5), np.int8), 0.5, (10.0, 20.0))
    assert g.cell_of(10.1, 20.1) == (0, 0)
    assert g.cell_of(12.4, 21.9) == (4, 3)
    assert g.centre_of(4, 3) == (12.25, 21.75)
    assert g.contains(4, 3) and not g.contains(5, 0) and not g.contains(-1, 0)


def test_from_png_reads_the_belief_convention_like_the_server(tmp_path: Path) -> None:
    grey = np.array([[0, 99, 100, 127, 160, 161, 255]], np.uint8)
    p = tmp_path / "b.png"
    p.write_bytes(encode_png(grey))
    g = Grid.from_png(p, resolution=0.4, origin=(1, 2))
    assert g.data.tolist() == [[100, 100, -1, -1, -1, 0, 0]]
    assert g.origin == (1.0, 2.0) and g.resolution == 0.4
    # colour by the server's luminance weights; rows are not flipped
    rgb = np.array([[[255, 255, 255], [0, 0, 0]], [[127, 127, 127], [255, 0, 0]]], np.uint8)
    g = Grid.from_png(encode_png(rgb))
    assert g.data.tolist() == [[0, 100], [-1, 100]]
    # round trip through the belief PNG writer
    g2 = Grid.from_png(g.to_png())
    assert g2 == g


def _write_map(tmp_path: Path, img: np.ndarray, **meta: object) -> Path:
    (tmp_path / "m.png").write_bytes(encode_png(img))
    lines = ["image: m.png"] + [f"{k}: {v}" for k, v in meta.items()]
    y = tmp_path / "m.yaml"
    y.write_text("\n".join(lines) + "\n")
    return y


def test_map_server_trinary_flips_rows(tmp_path: Path) -> None:
    # map_saver values: 254 free, 0 occupied, 205 unknown; image row 0 is the map's top.
    img = np.array([[254, 0, 205], [254, 254, 0]], np.uint8)
    y = _write_map(tmp_path, img, resolution=0.05, origin="[-1.5, 2.0, 0.0]", negate=0,
                   occupied_thresh=0.65, free_thresh=0.196)
    g = Grid.from_map_server_yaml(y)
    assert g.origin == (-1.5, 2.0) and g.resolution == 0.05
    assert g.data.tolist() == [[0, 0, 100], [0, 100, -1]]


def test_map_server_negate_scale_raw_and_defaults(tmp_path: Path) -> None:
    img = np.array([[254, 0, 205]], np.uint8)
    g = Grid.from_map_server_yaml(_write_map(tmp_path, img, resolution=0.1, origin="[0, 0, 0]", negate=1))
    assert g.data.tolist() == [[100, 0, 100]]  # negated: dark is free; 205 -> p = 0.80 occupied
    # scale: between the thresholds 1 + 98 * ratio, as ROS 1 map_server; alpha < 255 unknown
    rgba = np.array([[[128, 128, 128, 255], [128, 128, 128, 0], [0, 0, 0, 255]]], np.uint8)
    g = Grid.from_map_server_yaml(_write_map(tmp_path, rgba, resolution=0.1, origin="[0, 0, 0]", mode="scale"))
    p = (255 - 128) / 255
    assert g.data.tolist() == [[int(np.rint(1 + 98 * (p - 0.196) / (0.65 - 0.196))), -1, 100]]
    # raw: the pixel is the value; > 100 unknown
    g = Grid.from_map_server_yaml(
        _write_map(tmp_path, np.array([[0, 50, 100, 101, 255]], np.uint8), resolution=0.1, origin="[0, 0, 0]", mode="raw")
    )
    assert g.data.tolist() == [[0, 50, 100, -1, -1]]


def test_map_server_pgm_and_errors(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n255\n" + bytes([254, 0, 205, 254]))
    y = tmp_path / "m.yaml"
    y.write_text("image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    assert Grid.from_map_server_yaml(y).data.tolist() == [[-1, 0], [0, 100]]
    y.write_text("image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.5]\n")
    with pytest.raises(ValueError, match="yaw"):
        Grid.from_map_server_yaml(y)
    y.write_text("image: m.pgm\norigin: [0.0, 0.0, 0.0]\n")
    with pytest.raises(ValueError, match="resolution"):
        Grid.from_map_server_yaml(y)
    y.write_text("image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nmode: fancy\n")
    with pytest.raises(ValueError, match="mode"):
        Grid.from_map_server_yaml(y)
    y.write_text("image: missing.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    with pytest.raises(ValueError, match="missing.pgm"):
        Grid.from_map_server_yaml(y)
