"""The bridge's PNG grids (scripts/grid_wire.py) against the real server: a map sent as a PNG
classified by the bridge gets the same decision as the same map sent as JSON cells classified by
the server, for the default and for other thresholds; bad cells are refused before sending."""
import os
import random
import sys
from types import SimpleNamespace

import pytest
import requests

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts"))
from grid_wire import BadCells, belief_png, check_thresholds, grid_json  # noqa: E402

SERVER = os.environ.get("COGNIPLAN_HTTP", "http://127.0.0.1:8080")


def _msg(w, h, data, res=0.4, ox=-3.0, oy=1.5):
    info = SimpleNamespace(width=w, height=h, resolution=res,
                           origin=SimpleNamespace(position=SimpleNamespace(x=ox, y=oy)))
    return SimpleNamespace(info=info, data=data)


def _rooms(w, h, seed):
    """A walled map with inner walls, free cells, unknown patches and values between the
    thresholds (ROS map_server's scale mode publishes 1..99)."""
    rnd = random.Random(seed)
    data = []
    for y in range(h):
        for x in range(w):
            if x in (0, w - 1) or y in (0, h - 1) or (x == w // 2 and y % 12 > 5):
                v = rnd.choice([100, 100, 90, 70, 65])
            elif x > 2 * w // 3 and y < h // 2:
                v = -1
            elif x < 14 and y < 14:
                v = 0  # the robot's first edge must be known free
            else:
                v = rnd.choice([0] * 20 + [5, 19, 20, 40, 64, -1])
            data.append(v)
    return data


def _plan(grid, pose, task="explore", goal=None):
    req = {"grid": grid, "pose": {"x": pose[0], "y": pose[1], "yaw": 0.0}, "task": task, "planner": ""}
    if goal is not None:
        req["goal"] = {"x": goal[0], "y": goal[1]}
    r = requests.post(SERVER + "/v1/plan", json=req, timeout=30)
    return r.status_code, r.json()


def _decision(code, body):
    if code != 200:
        return code, body.get("error"), body.get("field")
    return code, body["status"], body.get("waypoint"), body["path"]


@pytest.mark.parametrize("seed,thresholds", [(1, (19, 65)), (2, (19, 65)), (3, (40, 41)), (4, (4, 90))])
def test_png_grid_decides_as_json_cells(seed, thresholds):
    w, h = 41, 33
    data = _rooms(w, h, seed)
    free_max, occ_min = thresholds
    m = _msg(w, h, tuple(data))
    png = grid_json(m, free_max, occ_min)
    assert "data" not in png and len(png["png_base64"]) < 4 * w * h
    cells = {"width": w, "height": h, "resolution": 0.4, "origin": {"x": -3.0, "y": 1.5}, "data": data,
             "free_threshold": free_max, "occupied_threshold": occ_min}
    x, y = 3, 3  # the robot, in the free corner
    pose = (-3.0 + (x + 0.5) * 0.4, 1.5 + (y + 0.5) * 0.4)
    a = _decision(*_plan(png, pose))
    b = _decision(*_plan(cells, pose))
    assert a == b
    assert a[0] == 200, a
    # Navigation too, to a goal in the unknown part (rows above the robot: no flip).
    goal = (-3.0 + (w - 4 + 0.5) * 0.4, 1.5 + (5 + 0.5) * 0.4)
    a = _decision(*_plan(png, pose, "navigate", goal))
    b = _decision(*_plan(cells, pose, "navigate", goal))
    assert a == b
    assert a[0] == 200 and a[1] == "MOVING", a


def test_png_keeps_rows_and_classes():
    import zlib
    data = [-1, 0, 19, 20, 64, 65, 100, 50]
    png = belief_png(4, 2, data)
    idat = png[png.index(b"IDAT") + 4:png.index(b"IEND") - 8]
    rows = zlib.decompress(idat)
    assert rows == bytes([0, 127, 255, 255, 127]) + bytes([0, 127, 0, 0, 127])


@pytest.mark.parametrize("data,where", [([0, 0, 101, 0], "(0, 1) holds 101"), ([0, -2, 0, 0], "(1, 0) holds -2"),
                                        (bytes([0, 0, 0, 200]), "(1, 1) holds -56"),
                                        ([0, 0, 0, 300], "cell 3 holds 300")])
def test_bad_cells_are_named(data, where):
    with pytest.raises(BadCells) as e:
        belief_png(2, 2, data)
    assert where in str(e.value)


def test_cell_count_and_thresholds_are_checked():
    with pytest.raises(ValueError, match="has 3 cells but width x height = 2 x 2"):
        belief_png(2, 2, [0, 0, 0])
    check_thresholds(19, 65)
    for bad in ((65, 65), (70, 65), (-1, 65), (19, 101), ("19", 65)):
        with pytest.raises(ValueError):
            check_thresholds(*bad)


def test_prediction_pngs_read_as_the_arrays():
    """The server's extras.png layouts and P(free), read as the bridge reads them, hold the
    values of the JSON arrays of the same request (P(free) as percent, as the bridge publishes)."""
    import base64
    from grid_wire import LAYOUT_CELLS, PERCENT, grid_cells, read_grey_png
    w, h = 41, 33
    grid = grid_json(_msg(w, h, tuple(_rooms(w, h, 5))))
    pose = (-3.0 + 3.5 * 0.4, 1.5 + 3.5 * 0.4)
    req = {"grid": grid, "pose": {"x": pose[0], "y": pose[1]}, "n_predictions": 4,
           "extras": {"predictions": True, "probability": True}}
    r = requests.post(SERVER + "/v1/plan", json=req, timeout=60)
    if r.status_code == 503:
        pytest.skip("the server has no generator model: %s" % r.text[:200])
    arrays = r.json()["prediction"]
    req["extras"]["png"] = True
    pngs = requests.post(SERVER + "/v1/plan", json=req, timeout=60).json()["prediction"]
    assert len(pngs["layouts"]) == len(arrays["layouts"]) == 4
    for a, b in zip(arrays["layouts"], pngs["layouts"]):
        assert b["data"] == []
        bw, bh, cells = grid_cells(base64.b64decode(b["png_base64"]), LAYOUT_CELLS)
        assert (bw, bh) == (w, h) and list(cells) == a["data"]
    p = base64.b64decode(pngs["probability"]["png_base64"])
    _, _, percent = grid_cells(p, PERCENT)
    want = [int(round(v * 100)) for v in arrays["probability"]["p_free"]]
    assert max(abs(x - y) for x, y in zip(percent, want)) <= 1
    # The unknown corner was predicted (free or occupied in the layouts, P(free) not 50 %).
    corner = [y * w + x for y in range(h // 2) for x in range(2 * w // 3 + 1, w - 1)]
    assert any(arrays["layouts"][0]["data"][i] != -1 for i in corner)
    assert any(percent[i] != 50 for i in corner)
    # Anything but an unfiltered 8-bit grey PNG is refused, not misread.
    with pytest.raises(ValueError, match="not a PNG"):
        read_grey_png(b"GIF89a" + p)
    with pytest.raises(ValueError, match="filtered rows"):
        import zlib
        i = p.index(b"IDAT")
        n = int.from_bytes(p[i - 4:i], "big")
        rows = bytearray(zlib.decompress(p[i + 4:i + 4 + n]))
        rows[0] = 2
        body = zlib.compress(bytes(rows))
        chunk = len(body).to_bytes(4, "big") + b"IDAT" + body + zlib.crc32(b"IDAT" + body).to_bytes(4, "big")
        read_grey_png(p[:i - 4] + chunk + p[i + 8 + n:])


def test_broken_pngs_and_threshold_defaults():
    from grid_wire import read_grey_png
    good = belief_png(3, 2, [0, -1, 100, 0, 0, 0])
    assert read_grey_png(good) == (3, 2, bytes([255, 127, 0, 255, 255, 255]))
    for broken in (good[:20], good[:40], good[:-20], good[:8] + b"\x00\x00\x00\x0dIHDR"):
        with pytest.raises(ValueError):
            read_grey_png(broken)
    # 0 is the server's default, as on the server.
    assert check_thresholds(0, 0) == (19, 65)
    assert check_thresholds(10, 0) == (10, 65)
    with pytest.raises(ValueError):
        check_thresholds(0, 10)
    with pytest.raises(ValueError):
        check_thresholds(True, 65)
