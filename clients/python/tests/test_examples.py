"""The examples run against a real server."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cogniplan_client as cc

from .conftest import Server

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(*args: str) -> str:
    p = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"{args} exited {p.returncode}\n{p.stdout}\n{p.stderr}"
    return p.stdout


def test_plan_png(server: Server, tmp_path: Path) -> None:
    with cc.Client(server.grpc) as c:
        r = c.simulator.reset("room", seed=5)
        o = c.simulator.observe(r.session, belief=True)
        c.simulator.close(r.session)
    assert o.belief is not None
    belief = tmp_path / "belief.png"
    o.belief.to_png(belief)
    x, y = o.belief.centre_of(*o.state.robot)
    out = run(str(EXAMPLES / "plan_png.py"), "--map", str(belief), "--pose", f"{x},{y}",
              "--target", server.grpc, "--out", str(tmp_path / "plan.png"))
    assert "MOVING" in out and "waypoint" in out
    assert cc.Grid.from_png(tmp_path / "plan.png").shape == o.belief.shape
    out = run(str(EXAMPLES / "plan_png.py"), "--map", str(belief), "--pose", f"{x},{y}",
              "--http", server.http, "--planner", "nearest")
    assert "planner nearest: MOVING" in out


def test_run_episode(server: Server, tmp_path: Path) -> None:
    out = run(str(EXAMPLES / "run_episode.py"), "--target", server.grpc, "--map-kind", "tunnel",
              "--seed", "1000000", "--out", str(tmp_path / "ep.png"))
    assert "EXPLORATION_COMPLETE" in out, out
    assert (tmp_path / "ep.png").stat().st_size > 0


def test_compare_planners(server: Server, tmp_path: Path) -> None:
    out = run(str(EXAMPLES / "compare_planners.py"), "--target", server.grpc, "--map-kind", "tunnel",
              "--seeds", "1000000:2", "--json", str(tmp_path / "rows.json"))
    assert "shortest on average" in out
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert len(rows) == 4 and {r["planner"] for r in rows} == {"nearest", "utility"}
    assert all(r["status"] == "EXPLORATION_COMPLETE" for r in rows)


def test_big_map(server: Server) -> None:
    out = run(str(EXAMPLES / "big_map.py"), "--target", server.grpc, "--http", server.http,
              "--size", "800", "--resolution", "0.1", "--repeat", "1")
    lines = out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == ["grpc", "http"], out
    assert all("800x800 at 0.1 m: MOVING, plan" in ln for ln in lines), out
