"""Occupancy grids at the client interface: a numpy ``int8`` array plus its placement.

Conventions are those of the server (``proto/cogniplan/v1/planner.proto``) and of ROS
``nav_msgs/OccupancyGrid``: cells are row-major, row = y index, column = x index; ``origin`` is the
world position (metres) of cell (0, 0)'s corner; values are -1 unknown and 0..100 occupancy in
percent. The server classifies values with two thresholds: ``<= free_threshold`` (default 19) is
free, ``>= occupied_threshold`` (default 65) is occupied, anything between is unknown.

Loaders:

* :meth:`Grid.from_ros` -- the fields of a ``nav_msgs/OccupancyGrid`` message.
* :meth:`Grid.from_map_server_yaml` -- a ROS ``map_server`` map (YAML + image). As ROS does, the
  image's top row is the map's highest row (grid row ``y = height - 1 - r``); modes ``trinary``
  (default), ``scale`` (values between the thresholds become 1..99 as ROS 1 ``map_server``
  publishes them; pixels that are not fully opaque are unknown) and ``raw``; ``negate``,
  ``occupied_thresh`` and ``free_thresh`` are honoured. A non-zero origin yaw is refused (the server
  has no rotated maps).
* :meth:`Grid.from_png` -- a belief image as the server reads ``Grid.png``: 255 free, 127 unknown,
  0 occupied (grey values 0..99 occupied, 100..160 unknown, 161..255 free; colour pixels by
  luminance), image row ``r`` = grid row ``r`` (no flip, as the server's PNG input).

:class:`RawGrid` sends fields to the server as given (a PNG file's bytes as they are, or a ROS
message whose cell count may be wrong); the server validates them and answers ``InvalidArgument``
naming the field. Only what cannot be sent at all is refused here, with the same exception:
sizes and thresholds that are not whole numbers in their wire type's range, cells that are not
whole numbers, and (over gRPC, whose cells are bytes) cells outside -128..127.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from ._images import PathOrBytes, encode_png, read_image

__all__ = ["Grid", "RawGrid", "GridLike", "UNKNOWN", "FREE", "OCCUPIED"]

UNKNOWN = -1
FREE = 0
OCCUPIED = 100

#: Server defaults (``map::ros::Thresholds``), used when a grid's threshold is 0.
DEFAULT_FREE_THRESHOLD = 19
DEFAULT_OCCUPIED_THRESHOLD = 65


def _origin(o: Any) -> Tuple[float, float]:
    if hasattr(o, "x") and hasattr(o, "y"):
        return (float(o.x), float(o.y))
    seq = list(o)
    if len(seq) < 2:
        raise ValueError(f"origin must be (x, y), got {o!r}")
    return (float(seq[0]), float(seq[1]))


def integral_cells(a: np.ndarray, label: str) -> np.ndarray:
    """``a`` itself when its dtype is an integer one, as int64 when it holds floats without a
    fraction; ``ValueError`` naming ``label`` otherwise (bools, fractions, NaN, strings)."""
    if a.size and np.issubdtype(a.dtype, np.floating) and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
        return a.astype(np.int64)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer if a.size else np.number):
        raise ValueError(f"{label}: cells must be integers (-1 unknown, 0..=100), got dtype {a.dtype}")
    return a


def _as_cells(data: Any, label: str) -> np.ndarray:
    """int8 cells from int8 bytes or any integer array-like, checked to be -1 or 0..=100."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return np.frombuffer(bytes(data), dtype=np.int8)
    a = np.asarray(data)
    if a.size == 0:
        return a.astype(np.int8)
    a = integral_cells(a, label)
    lo, hi = int(a.min()), int(a.max())
    if lo < -1 or hi > 100:
        bad = a[(a < -1) | (a > 100)].flat[0]
        raise ValueError(f"{label}: value {int(bad)} is not -1 (unknown) or 0..=100")
    return a.astype(np.int8, copy=False)


#: The cell sizes (metres per cell) the server accepts; :class:`Grid` refuses others.
MIN_RESOLUTION = 0.001
MAX_RESOLUTION = 10.0


@dataclass
class Grid:
    """An occupancy grid: ``data`` is ``int8`` of shape ``(height, width)``, -1 unknown, 0..100."""

    data: np.ndarray
    resolution: float
    origin: Tuple[float, float] = (0.0, 0.0)
    #: Values >= this are occupied; 0 = the server's default (65).
    occupied_threshold: int = 0
    #: Values <= this are free; 0 = the server's default (19).
    free_threshold: int = 0

    def __post_init__(self) -> None:
        self.data = self.cells()
        self.resolution = float(self.resolution)
        if not (MIN_RESOLUTION <= self.resolution <= MAX_RESOLUTION):
            raise ValueError(
                f"Grid.resolution must be in {MIN_RESOLUTION}..={MAX_RESOLUTION} metres per cell "
                f"(the server's range), got {self.resolution}"
            )
        self.origin = _origin(self.origin)
        if not all(math.isfinite(v) for v in self.origin):
            raise ValueError(f"Grid.origin must be finite, got {self.origin}")
        self.occupied_threshold = int(self.occupied_threshold)
        self.free_threshold = int(self.free_threshold)

    def cells(self) -> np.ndarray:
        """``data`` checked again (-1 or 0..100, 2-D, not empty) as a contiguous ``int8`` array.

        The clients call this when they send a grid, so cells written into the array after the
        grid was made (``data`` may share memory with the caller's array, e.g. a mapping
        thread's buffer) or a reassigned ``data`` are checked as construction checks them."""
        a = _as_cells(self.data, "Grid.data")
        if a.ndim != 2:
            raise ValueError(f"Grid.data must be 2-D (height, width), got shape {a.shape}")
        if a.size == 0:
            raise ValueError(f"Grid.data has no cells (shape {a.shape})")
        return np.ascontiguousarray(a)

    # --------------------------------------------------------------------------- shape

    @property
    def width(self) -> int:
        """Cells per row (x)."""
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        """Rows (y)."""
        return int(self.data.shape[0])

    @property
    def shape(self) -> Tuple[int, int]:
        """``(height, width)``."""
        return (self.height, self.width)

    # ---------------------------------------------------------------------- loaders

    @classmethod
    def from_ros(
        cls,
        width: int,
        height: int,
        resolution: float,
        origin_xy: Any,
        data: Union[Sequence[int], bytes, np.ndarray],
        *,
        occupied_threshold: int = 0,
        free_threshold: int = 0,
    ) -> "Grid":
        """From ``nav_msgs/OccupancyGrid`` fields (``info.width``, ``info.height``,
        ``info.resolution``, ``(info.origin.position.x, .y)``, ``data``). ``data`` is row-major,
        as a sequence of ints or int8 bytes. Raises ``ValueError`` when the count is not
        ``width * height``; use :class:`RawGrid` to send such a message unchecked."""
        cells = _as_cells(data, "data").reshape(-1)
        if width <= 0 or height <= 0:
            raise ValueError(f"width and height must be >= 1, got {width}x{height}")
        if cells.size != width * height:
            raise ValueError(
                f"data has {cells.size} cells but width x height = {width} x {height} = {width * height}"
            )
        return cls(
            cells.reshape(height, width),
            resolution,
            _origin(origin_xy),
            occupied_threshold=occupied_threshold,
            free_threshold=free_threshold,
        )

    @classmethod
    def from_png(
        cls,
        src: PathOrBytes,
        resolution: float = 0.4,
        origin: Any = (0.0, 0.0),
    ) -> "Grid":
        """A belief image (path or bytes): 255 free, 127 unknown, 0 occupied, as the server reads
        ``Grid.png`` (grey 0..99 occupied, 100..160 unknown, > 160 free; colour by luminance;
        alpha ignored). Image row ``r`` is grid row ``r``. PNG and PGM/PPM load with numpy alone."""
        px = read_image(src)
        grey = _grey_luminance(px)
        data = np.full(grey.shape, UNKNOWN, dtype=np.int8)
        data[grey < 100] = OCCUPIED
        data[grey > 160] = FREE
        return cls(data, resolution, _origin(origin))

    @classmethod
    def from_map_server_yaml(cls, path: Union[str, Path]) -> "Grid":
        """A ROS ``map_server`` map: the YAML (``image``, ``resolution``, ``origin``, ``negate``,
        ``occupied_thresh``, ``free_thresh``, ``mode``) and the image it names (relative to the
        YAML's folder). The result holds what ``map_server`` would publish."""
        import yaml

        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as e:
            raise ValueError(f"cannot read map_server YAML {p}: {e.strerror or e}") from e
        try:
            meta = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise ValueError(f"{p}: malformed YAML: {e}") from e
        if not isinstance(meta, dict):
            raise ValueError(f"{p}: the document must be a mapping with keys image, resolution, origin")

        def num(key: str, default: Optional[float] = None) -> float:
            v = meta.get(key)
            if v is None:
                if default is None:
                    raise ValueError(f"{p}: missing required key `{key}`")
                return default
            try:
                return float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{p}: `{key}` must be a number (got {v!r})") from None

        image = meta.get("image")
        if not isinstance(image, str) or not image.strip():
            raise ValueError(f"{p}: `image` must be a non-empty path string (got {image!r})")
        resolution = num("resolution")
        origin = meta.get("origin")
        if not isinstance(origin, (list, tuple)) or len(origin) != 3:
            raise ValueError(f"{p}: `origin` must be a list [x, y, yaw] of 3 numbers (got {origin!r})")
        try:
            ox, oy, yaw = (float(v) for v in origin)
        except (TypeError, ValueError):
            raise ValueError(f"{p}: `origin` must be a list [x, y, yaw] of 3 numbers (got {origin!r})") from None
        if yaw != 0.0:
            raise ValueError(f"{p}: `origin` yaw is {yaw} but rotated maps are not supported (yaw must be 0)")
        negate_v = meta.get("negate", 0)
        if negate_v in (0, 1, True, False):
            negate = bool(negate_v)
        else:
            raise ValueError(f"{p}: `negate` must be 0, 1, true or false (got {negate_v!r})")
        occ_th = num("occupied_thresh", 0.65)
        free_th = num("free_thresh", 0.196)
        if not (0.0 <= free_th < occ_th <= 1.0):
            raise ValueError(
                f"{p}: thresholds must satisfy 0 <= free_thresh ({free_th}) < occupied_thresh ({occ_th}) <= 1"
            )
        mode = meta.get("mode", "trinary") or "trinary"
        if mode not in ("trinary", "scale", "raw"):
            raise ValueError(f"{p}: unknown `mode` {mode!r} (expected trinary, scale or raw)")

        img_path = Path(image.strip())
        if not img_path.is_absolute():
            img_path = p.parent / img_path
        px = read_image(img_path)
        chans = px.shape[2]
        colour = px[:, :, :3] if chans >= 3 else px[:, :, :1]
        alpha = px[:, :, chans - 1] if chans in (2, 4) else np.full(px.shape[:2], 255, np.uint8)
        v = colour.astype(np.float64).mean(axis=2)
        if negate:
            v = 255.0 - v
        if mode == "raw":
            raw = np.trunc(v)
            data = np.where((raw >= 0) & (raw <= 100), raw, UNKNOWN).astype(np.int8)
        else:
            occ = (255.0 - v) / 255.0
            data = np.full(v.shape, UNKNOWN, dtype=np.int8)
            if mode == "scale":
                ratio = (occ - free_th) / (occ_th - free_th)
                mid = np.rint(1 + 98 * ratio).clip(1, 99).astype(np.int8)
                between = (occ <= occ_th) & (occ >= free_th)
                data[between] = mid[between]
            data[occ > occ_th] = OCCUPIED
            data[occ < free_th] = FREE
            if mode == "scale":
                data[alpha < 255] = UNKNOWN
        return cls(np.flipud(data).copy(), resolution, (ox, oy))

    # ----------------------------------------------------------------------- cells

    def _thresholds(self) -> Tuple[int, int]:
        return (
            self.free_threshold or DEFAULT_FREE_THRESHOLD,
            self.occupied_threshold or DEFAULT_OCCUPIED_THRESHOLD,
        )

    def free_mask(self) -> np.ndarray:
        """Cells the server treats as free (0 <= value <= free threshold)."""
        f, _ = self._thresholds()
        return (self.data >= 0) & (self.data <= f)

    def occupied_mask(self) -> np.ndarray:
        """Cells the server treats as occupied (value >= occupied threshold)."""
        _, o = self._thresholds()
        return self.data >= o

    def unknown_mask(self) -> np.ndarray:
        """Cells the server treats as unknown (-1, or between the thresholds)."""
        return np.asarray(np.logical_not(self.free_mask() | self.occupied_mask()), dtype=bool)

    def cell_of(self, x: float, y: float) -> Tuple[int, int]:
        """The ``(column, row)`` holding world point ``(x, y)`` (may lie outside the grid)."""
        return (
            int(math.floor((x - self.origin[0]) / self.resolution)),
            int(math.floor((y - self.origin[1]) / self.resolution)),
        )

    def centre_of(self, col: int, row: int) -> Tuple[float, float]:
        """World position of a cell's centre."""
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def contains(self, col: int, row: int) -> bool:
        """Whether ``(column, row)`` is a cell of the grid."""
        return 0 <= col < self.width and 0 <= row < self.height

    # ----------------------------------------------------------------------- output

    def to_image(self) -> np.ndarray:
        """``uint8`` ``(H, W)`` in the belief convention: 255 free, 127 unknown, 0 occupied
        (image row ``r`` = grid row ``r``, as :meth:`from_png` reads it)."""
        cells = self.cells()
        free, occupied = self._thresholds()
        img = np.full(cells.shape, 127, dtype=np.uint8)
        img[(cells >= 0) & (cells <= free)] = 255
        img[cells >= occupied] = 0
        return img

    def to_png(self, path: Optional[Union[str, Path]] = None) -> bytes:
        """The belief PNG (see :meth:`to_image`); written to ``path`` when given."""
        b = encode_png(self.to_image())
        if path is not None:
            Path(path).write_bytes(b)
        return b

    def to_ros(self) -> Dict[str, Any]:
        """``nav_msgs/OccupancyGrid``-style fields: width, height, resolution, origin, data (list)."""
        return {
            "width": self.width,
            "height": self.height,
            "resolution": self.resolution,
            "origin": self.origin,
            "data": self.data.reshape(-1).tolist(),
        }

    def copy(self) -> "Grid":
        return Grid(self.data.copy(), self.resolution, self.origin, self.occupied_threshold, self.free_threshold)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Grid):
            return NotImplemented
        return (
            self.resolution == other.resolution
            and self.origin == other.origin
            and self.occupied_threshold == other.occupied_threshold
            and self.free_threshold == other.free_threshold
            and self.data.shape == other.data.shape
            and bool(np.array_equal(self.data, other.data))
        )

    def __repr__(self) -> str:
        return (
            f"Grid({self.width}x{self.height}, resolution={self.resolution}, origin={self.origin}, "
            f"free={int(self.free_mask().sum())}, occupied={int(self.occupied_mask().sum())}, "
            f"unknown={int(self.unknown_mask().sum())})"
        )


def _grey_luminance(px: np.ndarray) -> np.ndarray:
    """Grey values as the server computes them (``image_codec::luminance`` for colour)."""
    c = px.shape[2]
    if c >= 3:
        rgb = px[:, :, :3].astype(np.uint32)
        return ((2125 * rgb[:, :, 0] + 7154 * rgb[:, :, 1] + 721 * rgb[:, :, 2]) // 10_000).astype(np.uint8)
    return px[:, :, 0]


@dataclass
class RawGrid:
    """A grid passed to the server as given, for the server to check: either ROS-style ``data``
    (int8 bytes or a sequence of ints; the count need not match) or the bytes of a ``png`` image
    (width/height 0 = taken from the image). Only what cannot be sent is refused on the client
    (see the module docs)."""

    width: int = 0
    height: int = 0
    resolution: float = 0.4
    origin: Tuple[float, float] = (0.0, 0.0)
    data: Optional[Union[bytes, Sequence[int], np.ndarray]] = None
    png: Optional[bytes] = None
    occupied_threshold: int = 0
    free_threshold: int = 0

    @classmethod
    def from_png_file(cls, path: Union[str, Path], resolution: float = 0.4, origin: Any = (0.0, 0.0)) -> "RawGrid":
        """A PNG file's bytes, for the server to decode."""
        return cls(resolution=resolution, origin=_origin(origin), png=Path(path).read_bytes())


GridLike = Union[Grid, RawGrid]
