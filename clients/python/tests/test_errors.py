"""Server errors become exceptions carrying the server's message and field, the same on every
transport; an unreachable server is a clear ConnectionError."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import pytest

import cogniplan_client as cc
from cogniplan_client import Grid, RawGrid

from .conftest import make_client, make_client_at, unused_target


@pytest.mark.parametrize("kind", ["grpc", "aio", "http"])
def test_unreachable_server(kind: str) -> None:
    target = unused_target()
    c = make_client_at(kind, target, f"http://{target}")
    try:
        with pytest.raises(cc.ServerUnreachable) as e:
            c.info()
        assert isinstance(e.value, ConnectionError) and isinstance(e.value, cc.Unavailable)
        assert target in str(e.value) and "cannot reach the cogniplan" in str(e.value)
        with pytest.raises(ConnectionError):
            c.simulator.reset("room")
    finally:
        c.close()


def test_wait_ready_times_out_on_nothing() -> None:
    with cc.Client(unused_target()) as c:
        with pytest.raises(cc.ServerUnreachable, match="within 0.5 s"):
            c.wait_ready(timeout=0.5)

    async def main() -> None:
        async with cc.AsyncClient(unused_target()) as a:
            with pytest.raises(cc.ServerUnreachable):
                await a.wait_ready(timeout=0.5)

    asyncio.run(main())


def test_wrong_cell_count(client: Any) -> None:
    bad = RawGrid(width=3, height=3, resolution=0.4, data=[0] * 8)
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(bad, (0.2, 0.2))
    err = e.value
    assert err.field == "grid.data"
    assert err.message == "has 8 cells but width x height = 3 x 3 = 9"
    assert str(err) == "grid.data: has 8 cells but width x height = 3 x 3 = 9"
    assert isinstance(err, ValueError)
    if client.transport == "http":
        assert err.http_status == 400 and err.kind == "invalid"
    else:
        import grpc

        assert err.grpc_code == grpc.StatusCode.INVALID_ARGUMENT


def test_pose_outside_the_map(client: Any) -> None:
    grid = Grid(np.zeros((3, 3), np.int8), 0.4)
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(grid, (5.0, 0.2))
    assert e.value.field == "pose"
    assert e.value.message.startswith("(5, 0.2) is outside the map, which spans x 0..")


@pytest.mark.parametrize(
    "kwargs,field,text",
    [
        (dict(planner="teleport"), "planner", "unknown planner 'teleport'"),
        (dict(task="navigate"), "goal", "navigation needs a goal"),
        (dict(n_predictions=9), "n_predictions", "at most 7"),
        (dict(pose=(0.6, 0.2)), "pose", "occupied cell"),
        (dict(pose=(0.2, 0.6)), "pose", "unknown cell"),
    ],
)
def test_invalid_requests_name_the_field(client: Any, kwargs: dict, field: str, text: str) -> None:
    grid = Grid(np.array([[0, 100, 0], [-1, 0, 0], [0, 0, 0]], np.int8), 0.4)
    kwargs = dict(kwargs)  # parametrize shares the dict between the transports
    pose = kwargs.pop("pose", (0.2, 0.2))
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(grid, pose, **kwargs)
    assert e.value.field == field and text in e.value.message


def test_bad_grids(client: Any) -> None:
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(RawGrid(resolution=0.4, png=b"not a png"), (0.2, 0.2))
    assert e.value.field == "grid.png"
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(RawGrid(width=1, height=1, resolution=0.0, data=[0]), (0.2, 0.2))
    assert e.value.field == "grid.resolution"
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(RawGrid(width=3, height=3, resolution=0.4), (0.2, 0.2))
    assert e.value.field == "grid.data" and "no cells" in e.value.message
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(RawGrid(width=2, height=1, resolution=0.4, data=[0, 101]), (0.2, 0.2))
    # The field differs by transport: HTTP names the index, gRPC the array.
    assert e.value.field in ("grid.data", "grid.data[1]") and "101" in e.value.message


def test_unknown_session(client: Any) -> None:
    with pytest.raises(cc.NotFound) as e:
        client.simulator.observe("0" * 32)
    assert isinstance(e.value, LookupError)
    assert e.value.message == f"session '{'0' * 32}' not found (it may have expired; start a new one)"


def test_bad_reset(client: Any) -> None:
    with pytest.raises(cc.InvalidArgument) as e:
        client.simulator.reset("castle")
    assert e.value.field == "map_kind" and "'castle' is not room, tunnel or outdoor" in e.value.message
    with pytest.raises(cc.InvalidArgument) as e:
        client.simulator.reset("room", seed=3, start=(0, 0))
    assert e.value.field == "start"


def test_client_side_refusals(client: Any) -> None:
    grid = Grid(np.zeros((3, 3), np.int8), 0.4)
    with pytest.raises(ValueError, match="task must be"):
        client.plan(grid, (0.2, 0.2), task="fly")
    with pytest.raises(ValueError, match="a pose is"):
        client.plan(grid, (0.2,))
    with pytest.raises(TypeError):
        client.plan(np.zeros((3, 3)), (0.2, 0.2))


def test_non_finite_pose(client: Any) -> None:
    grid = Grid(np.zeros((3, 3), np.int8), 0.4)
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(grid, (float("nan"), 0.2))
    assert e.value.field == "pose" and "finite" in e.value.message


def test_overloaded_when_sessions_run_out(start: Any) -> None:
    srv = start("--max-sessions", "1")
    for kind in ("grpc", "http"):
        c = make_client(kind, srv)
        try:
            first = c.simulator.reset("room", seed=1)
            with pytest.raises(cc.Overloaded) as e:
                c.simulator.reset("room", seed=2)
            assert "1 simulator sessions are open, the server's limit" in e.value.message
            if kind == "http":
                assert e.value.http_status == 429
            c.simulator.close(first.session)
        finally:
            c.close()


def test_deadline(client: Any) -> None:
    big = Grid(np.zeros((1500, 1500), np.int8), 0.4)
    with pytest.raises(cc.DeadlineExceeded) as e:
        client.plan(big, (300.0, 300.0), deadline_ms=1)
    assert isinstance(e.value, TimeoutError) and "deadline exceeded after 1 ms" in e.value.message


def test_body_too_large(start: Any) -> None:
    srv = start("--max-body-bytes", "2000")
    # Noise, so that its PNG (as HTTP sends a Grid) is over the limit too.
    cells = np.where(np.random.default_rng(0).random((200, 200)) < 0.5, 0, 100).astype(np.int8)
    grid = Grid(cells, 0.4)
    for kind in ("grpc", "http"):
        c = make_client(kind, srv)
        try:
            with pytest.raises(cc.InvalidArgument) as e:
                c.plan(grid, (1.0, 1.0))
            assert e.value.kind == "too_large"
            if kind == "http":
                assert e.value.http_status == 413 and e.value.field == "body"
                assert "length limit exceeded" in e.value.message
            else:
                # tonic's own length check (OUT_OF_RANGE, not the server's INVALID_ARGUMENT codec)
                assert "decoded message length too large" in e.value.message
        finally:
            c.close()
