#!/usr/bin/env python3
"""Compares built-in exploration planners by travel distance over a few seeded maps.

    python compare_planners.py [--target 127.0.0.1:50051] [--planners nearest,utility]
                               [--map-kind room] [--seeds 1000000:5] [--json results.json]

Each planner explores the same maps (the server's simulator, one session per episode, every
step decided by ``Simulator.Step(planner=...)``). Prints one row per episode and the mean +- std
travel distance per planner; --json writes the rows.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from cogniplan_client import Client, HttpClient


def seeds(s: str) -> "list[int]":
    if ":" in s:
        first, count = (int(v) for v in s.split(":"))
        return list(range(first, first + count))
    return [int(v) for v in s.split(",")]


def run(client, kind: str, seed: int, planner: str) -> dict:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    r = client.simulator.reset(kind, seed=seed)
    st = r.state
    try:
        while not st.done:
            st = client.simulator.step(r.session, planner=planner)
    finally:
        client.simulator.close(r.session)
    return {
        "map_kind": kind,
        "seed": seed,
        "planner": planner,
        "status": st.status,
        "steps": st.steps,
        "travel_m": st.travel_m,
        "explored_rate": st.explored_rate,
        "seconds": time.perf_counter() - t0,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="127.0.0.1:50051", help="gRPC host:port, or http://host:port")
    ap.add_argument("--planners", default="nearest,utility")
    ap.add_argument("--map-kind", default="room", choices=["room", "tunnel", "outdoor"])
    ap.add_argument("--seeds", type=seeds, default=seeds("1000000:5"), help="FIRST:COUNT or a,b,c")
    ap.add_argument("--json", help="write the per-episode rows here")
    a = ap.parse_args()

    client = HttpClient(a.target) if a.target.startswith("http") else Client(a.target)
    planners = [p.strip() for p in a.planners.split(",") if p.strip()]
    rows = []
    try:
        print(f"{'seed':>8}  {'planner':<8} {'status':<22} {'steps':>5} {'travel m':>9} {'explored':>8}")
        for seed in a.seeds:
            for p in planners:
                row = run(client, a.map_kind, seed, p)
                rows.append(row)
                print(
                    f"{seed:>8}  {p:<8} {row['status']:<22} {row['steps']:>5} "
                    f"{row['travel_m']:>9.1f} {row['explored_rate']:>8.1%}"
                )
    finally:
        client.close()
    print()
    means = {}
    for p in planners:
        d = [r["travel_m"] for r in rows if r["planner"] == p]
        done = sum(r["status"] == "EXPLORATION_COMPLETE" for r in rows if r["planner"] == p)
        means[p] = statistics.fmean(d)
        sd = statistics.stdev(d) if len(d) > 1 else 0.0
        print(f"{p:<8} travel {means[p]:8.1f} +- {sd:6.1f} m over {len(d)} maps, {done}/{len(d)} complete")
    if len(means) > 1:
        best = min(means, key=means.__getitem__)
        worst = max(means, key=means.__getitem__)
        gap = 100.0 * (means[worst] - means[best]) / means[worst]
        print(f"shortest on average: {best} ({gap:.1f}% shorter than {worst})")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
