#!/usr/bin/env python3
"""Plans one step on a belief map stored as a PNG (255 free, 127 unknown, 0 occupied).

    python plan_png.py --map belief.png --pose 12.2,8.6 [--resolution 0.4] [--planner nearest]
                       [--target 127.0.0.1:50051 | --http http://127.0.0.1:8080] [--out plan.png]

The pose is in metres in the map's frame (origin = the world position of pixel (0, 0)'s corner,
image row r = grid row r). Without --pose the robot is put on the free cell nearest the image
centre. --out writes the belief with the path (orange) and the waypoint (red).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from cogniplan_client import Client, CogniplanError, Grid, HttpClient
from cogniplan_client._images import encode_png


def pair(s: str) -> "tuple[float, float]":
    x, y = (float(v) for v in s.split(","))
    return x, y


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", required=True, help="belief PNG")
    ap.add_argument("--pose", type=pair, help="robot position X,Y in metres")
    ap.add_argument("--resolution", type=float, default=0.4, help="metres per pixel (default 0.4)")
    ap.add_argument("--origin", type=pair, default=(0.0, 0.0), help="world X,Y of pixel (0,0)'s corner")
    ap.add_argument("--planner", default="", help="nearest or utility (default: the server's default)")
    ap.add_argument("--target", default="127.0.0.1:50051", help="gRPC host:port")
    ap.add_argument("--http", help="use the HTTP API at this URL instead of gRPC")
    ap.add_argument("--out", help="write a picture of the decision here (PNG)")
    a = ap.parse_args()

    grid = Grid.from_png(a.map, resolution=a.resolution, origin=a.origin)
    print(grid)
    if a.pose is None:
        ys, xs = np.nonzero(grid.free_mask())
        if len(xs) == 0:
            print("the map has no free cell to put the robot on", file=sys.stderr)
            return 1
        i = int(np.argmin((xs - grid.width / 2) ** 2 + (ys - grid.height / 2) ** 2))
        a.pose = grid.centre_of(int(xs[i]), int(ys[i]))
    client = HttpClient(a.http) if a.http else Client(a.target)
    try:
        r = client.plan(grid, a.pose, planner=a.planner, graph=True)
    except CogniplanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    finally:
        client.close()

    print(f"planner {r.planner}: {r.status}")
    if r.moving:
        assert r.waypoint is not None
        print(f"  robot    ({a.pose[0]:.2f}, {a.pose[1]:.2f}) m, cell {grid.cell_of(*a.pose)}")
        print(f"  waypoint ({r.waypoint[0]:.2f}, {r.waypoint[1]:.2f}) m, cell {r.waypoint_cell}")
        print(f"  path     {len(r.path)} points, {np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum():.2f} m")
    if r.graph is not None:
        print(f"  graph    {r.graph.n_nodes} nodes, {len(r.graph.edges())} edges")
    t = r.timings
    print(f"  timings  total {t.total_ms:.2f} ms (validate {t.validate_ms:.2f}, graph {t.graph_ms:.2f}, plan {t.plan_ms:.2f})")
    if a.out:
        img = np.repeat(grid.to_image()[:, :, None], 3, axis=2)
        for x, y in r.path:
            c, rw = grid.cell_of(x, y)
            if grid.contains(c, rw):
                img[rw, c] = (255, 150, 0)
        if r.waypoint_cell is not None:
            img[r.waypoint_cell[1], r.waypoint_cell[0]] = (220, 0, 0)
        with open(a.out, "wb") as f:
            f.write(encode_png(img))
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
