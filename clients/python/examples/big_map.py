"""Time planning on a SLAM-size map over each transport.

A gmapping-style map (default 4000 x 4000 cells at 0.05 m, -100..100 m): a 60 x 40 m explored
building with rooms in the middle, the rest unknown. Each transport plans ``--repeat`` times from
the same pose and prints the wall time of each call and the server's own total for each.

    python examples/big_map.py --target 127.0.0.1:50051 --http http://127.0.0.1:8080
    python examples/big_map.py --size 2000 --predictions 4   # needs the generator model
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import cogniplan_client as cc
from cogniplan_client.grid import FREE, OCCUPIED, UNKNOWN


def building(n: int, resolution: float) -> cc.Grid:
    """An n x n grid, unknown but for a 60 x 40 m building (walls every 8 m, doors) in the middle."""
    a = np.full((n, n), UNKNOWN, np.int8)
    c = n // 2
    hx, hy = int(30 / resolution), int(20 / resolution)
    y0, y1, x0, x1 = max(c - hy, 0), min(c + hy, n), max(c - hx, 0), min(c + hx, n)
    a[y0:y1, x0:x1] = FREE
    wall = max(1, int(0.2 / resolution))
    door = int(1.0 / resolution)
    for x in range(x0, x1, max(1, int(8 / resolution))):
        a[y0:y1, x : x + wall] = OCCUPIED
        a[c - door : c + door, x : x + wall] = FREE
    a[y0 : y0 + wall, x0:x1] = OCCUPIED
    a[y1 - wall : y1, x0:x1] = OCCUPIED
    return cc.Grid(a, resolution, origin=(-n * resolution / 2, -n * resolution / 2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="127.0.0.1:50051", help="gRPC host:port ('' to skip)")
    ap.add_argument("--http", default="http://127.0.0.1:8080", help="HTTP base URL ('' to skip)")
    ap.add_argument("--size", type=int, default=4000, help="cells per side (default 4000)")
    ap.add_argument("--resolution", type=float, default=0.05, help="metres per cell (default 0.05)")
    ap.add_argument("--predictions", type=int, default=0, help="n_predictions (0: none)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    grid = building(a.size, a.resolution)
    pose = (1.0, 1.0)  # in a room near the middle of the building
    clients = []
    if a.target:
        clients.append(("grpc", cc.Client(a.target)))
    if a.http:
        clients.append(("http", cc.HttpClient(a.http)))
    for name, c in clients:
        with c:
            times, totals = [], []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                r = c.plan(grid, pose, n_predictions=a.predictions)
                times.append(time.perf_counter() - t0)
                totals.append(r.timings.total_ms)
            print(f"{name} {a.size}x{a.size} at {a.resolution} m: {r.status}, plan "
                  + " ".join(f"{t:.2f}" for t in times)
                  + " s (server total " + " ".join(f"{t:.0f}" for t in totals) + " ms)")


if __name__ == "__main__":
    main()
