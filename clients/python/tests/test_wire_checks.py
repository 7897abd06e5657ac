"""What cannot be sent as given is refused the same way by every client: integers outside their
wire type, cell values gRPC cannot carry, grids changed after they were made, calls on a closed
client; and a stream never blocks a robot's loop past the client's timeout."""

from __future__ import annotations

import asyncio
import socket
import time
from typing import Any, Dict

import numpy as np
import pytest

import cogniplan_client as cc
from cogniplan_client import Grid, RawGrid

from .conftest import Server, make_client

FREE3 = np.zeros((3, 3), np.int8)


@pytest.mark.parametrize(
    "call,field",
    [
        (lambda c, g: c.plan(g, (0.2, 0.2), n_predictions=-1), "n_predictions"),
        (lambda c, g: c.plan(g, (0.2, 0.2), deadline_ms=2**32), "deadline_ms"),
        (lambda c, g: c.plan(g, (0.2, 0.2), n_predictions=2.7), "n_predictions"),
        (lambda c, g: c.plan(g, (0.2, 0.2), deadline_ms=True), "deadline_ms"),
        (lambda c, g: c.predict(g, (0.2, 0.2), n_predictions=-3), "n_predictions"),
        (lambda c, g: c.simulator.reset("room", seed=2**64), "seed"),
        (lambda c, g: c.simulator.reset("room", seed=-1), "seed"),
        (lambda c, g: c.simulator.reset("room", max_steps=1.5), "max_steps"),
        (lambda c, g: c.simulator.reset("room", start=(1.7, 2)), "start"),
        (lambda c, g: c.simulator.reset("room", start=(2**40, 2)), "start"),
        (lambda c, g: c.simulator.step("0" * 32, slot=-1), "slot"),
        (lambda c, g: c.simulator.observe("0" * 32, rollout_steps=-1), "rollout_steps"),
        (lambda c, g: c.plan(RawGrid(width=-3, height=3, data=[0] * 9), (0.2, 0.2)), "grid.width"),
        (lambda c, g: c.plan(Grid(FREE3, 0.4, occupied_threshold=2**40), (0.2, 0.2)), "grid.occupied_threshold"),
        (lambda c, g: c.plan(RawGrid(width=3, height=3, data=[0.5] * 9), (0.2, 0.2)), "grid.data"),
        # Refused by the server: layouts asked for while no prediction runs (they came back empty).
        (lambda c, g: c.plan(g, (0.2, 0.2), predictions=True), "extras.predictions"),
        (lambda c, g: c.plan(g, (0.2, 0.2), probability=True), "extras.probability"),
        (lambda c, g: c.plan(g, (0.2, 0.2), goal_tolerance=-0.1), "goal_tolerance"),
        (lambda c, g: c.plan(g, (0.2, 0.2), goal_tolerance=float("nan")), "goal_tolerance"),
        (lambda c, g: c.stream(task="navigate", goal=(1.0, 1.0), goal_tolerance="0.5"), "goal_tolerance"),
        (lambda c, g: c.plan(g, (0.2, 0.2), task="navigate", goal=(0.6, 0.6), goal_tolerance=True), "goal_tolerance"),
        (lambda c, g: c.stream(goal_tolerance=0.5), "goal_tolerance"),
        (lambda c, g: c.plan(g, (0.2, 0.2), robot_radius=-0.3), "robot_radius"),
        (lambda c, g: c.plan(g, (0.2, 0.2), robot_radius=float("inf")), "robot_radius"),
        (lambda c, g: c.stream(robot_radius="0.3"), "robot_radius"),
        # Refused by the server: exploration has no goal to be near.
        (lambda c, g: c.plan(g, (0.2, 0.2), goal_tolerance=0.5), "goal_tolerance"),
    ],
)
def test_unsendable_integers_are_refused_naming_the_field(client: Any, call: Any, field: str) -> None:
    with pytest.raises(cc.InvalidArgument) as e:
        call(client, Grid(FREE3, 0.4))
    assert e.value.field == field, e.value


def test_cells_grpc_cannot_carry_are_refused_not_wrapped(client: Any) -> None:
    # 256 would arrive over gRPC as 0 (free), 355 as 99 (occupied), 200 as -56.
    for v in (256, 355, 200, -200):
        with pytest.raises(cc.InvalidArgument) as e:
            client.plan(RawGrid(width=10, height=10, resolution=0.4, data=[v] * 100), (2.0, 2.0))
        assert e.value.field == "grid.data[0]", e.value
        assert f"value {v} is not -1 (unknown) or 0..=100" in e.value.message, e.value


def test_numpy_bools_and_integers_are_taken(client: Any, belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    r = client.plan(grid, np.array(pose), graph=np.bool_(True), deadline_ms=np.uint32(0), n_predictions=np.int64(0))
    assert r.graph is not None and r.graph.positions.shape[1] == 2
    r = client.plan(grid, pose, graph=1)
    assert r.graph is not None


def test_grids_are_checked_when_sent(client: Any, belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    buf = grid.data.copy()
    g = Grid(buf, grid.resolution, grid.origin)  # shares buf, as a mapping thread's buffer would
    before = client.plan(g, pose)
    buf[0, 0] = 120
    with pytest.raises(ValueError, match="value 120 is not -1"):
        client.plan(g, pose)
    buf[0, 0] = grid.data[0, 0]
    # A reassigned data is converted as construction converts it (float zeros and ones are cells).
    g.data = grid.data.astype(np.float64)
    assert client.plan(g, pose).waypoint_cell == before.waypoint_cell
    g.data = grid.data.tolist()
    assert client.plan(g, pose).waypoint_cell == before.waypoint_cell
    with pytest.raises(ValueError, match="no cells"):
        Grid(np.zeros((0, 0), np.int8), 0.4)
    with pytest.raises(ValueError, match="origin must be finite"):
        Grid(FREE3, 0.4, origin=(float("nan"), 0.0))


def test_a_non_finite_yaw_names_pose_yaw(client: Any) -> None:
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(Grid(FREE3, 0.4), (0.2, 0.2, float("nan")))
    assert e.value.field == "pose.yaw", e.value


def test_messages_are_the_same_on_every_transport(server: Server) -> None:
    # The fixture server has no models: predict is Unavailable, the same words on each.
    messages: Dict[str, str] = {}
    for kind in ("grpc", "aio", "http"):
        c = make_client(kind, server)
        try:
            with pytest.raises(cc.Unavailable) as e:
                c.predict(Grid(FREE3, 0.4), (0.2, 0.2))
            assert not isinstance(e.value, cc.ServerUnreachable)
            messages[kind] = e.value.message
        finally:
            c.close()
    assert len(set(messages.values())) == 1, messages
    assert not messages["grpc"].startswith("unavailable:"), messages


def test_a_closed_client_says_so(server: Server) -> None:
    for kind in ("grpc", "http"):
        c = make_client(kind, server)
        c.info()
        c.close()
        with pytest.raises(cc.ClientClosed) as e:
            c.info()
        assert isinstance(e.value, RuntimeError) and "closed" in str(e.value)
        with pytest.raises(cc.ClientClosed):
            c.simulator.reset("room", seed=1)
        with pytest.raises(cc.ClientClosed):
            c.stream().step(Grid(FREE3, 0.4), (0.2, 0.2))

    async def main() -> None:
        a = cc.AsyncClient(server.grpc)
        await a.info()
        await a.close()
        with pytest.raises(cc.ClientClosed):
            await a.info()
        with pytest.raises(cc.ClientClosed):
            await a.stream().step(Grid(FREE3, 0.4), (0.2, 0.2))

    asyncio.run(main())


@pytest.fixture()
def silent_target() -> Any:
    """A TCP port that accepts connections and never answers (a hung server)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    yield f"127.0.0.1:{s.getsockname()[1]}"
    s.close()


def test_a_stream_step_is_bounded_by_the_client_timeout(silent_target: Any) -> None:
    target = silent_target
    with cc.Client(target, timeout=1.0) as c:
        s = c.stream()
        t0 = time.monotonic()
        with pytest.raises(cc.DeadlineExceeded, match="within 1.0 s"):
            s.step(Grid(FREE3, 0.4), (0.2, 0.2))
        assert time.monotonic() - t0 < 10
        assert s.closed
        s.close()

    async def main() -> None:
        async with cc.AsyncClient(target, timeout=1.0) as a:
            st = a.stream()
            t0 = time.monotonic()
            with pytest.raises(cc.DeadlineExceeded, match="within 1.0 s"):
                await st.step(Grid(FREE3, 0.4), (0.2, 0.2))
            assert time.monotonic() - t0 < 10
            assert st.closed

    asyncio.run(main())


def test_a_cancelled_async_step_closes_its_stream(silent_target: Any) -> None:
    target = silent_target

    async def main() -> None:
        async with cc.AsyncClient(target, timeout=30.0) as a:
            st = a.stream()
            with pytest.raises(asyncio.TimeoutError):
                await asyncio.wait_for(st.step(Grid(FREE3, 0.4), (0.2, 0.2)), 0.5)
            assert st.closed
            with pytest.raises(cc.CogniplanError, match="stream is closed"):
                await st.step(Grid(FREE3, 0.4), (0.2, 0.2))

    asyncio.run(main())


def test_small_api_edges(client: Any, server: Server) -> None:
    # An empty planner name is the task's default in simulator steps too, as in plan().
    ep = client.simulator.reset("room", seed=5)
    st = client.simulator.step(ep.session, planner="")
    assert st.steps == 1
    client.simulator.close(ep.session)
    # Stream options are checked when the stream is made, not at its first step.
    with pytest.raises(cc.InvalidArgument) as e:
        client.stream(n_predictions=-1)
    assert e.value.field == "n_predictions"
    with pytest.raises(cc.InvalidArgument) as e:
        client.stream(task="explore", goal=(1.0, 1.0))
    assert e.value.field == "goal"
    # 0-d integer arrays (an argmax, say) are integers.
    ep = client.simulator.reset("room", seed=np.array(5))
    obs = client.simulator.observe(ep.session)
    st = client.simulator.step(ep.session, slot=np.array(obs.policy.valid_slots()[0]))
    assert st.steps == 1
    client.simulator.close(ep.session)
    # Info.planners takes the task in any case and refuses others.
    info = client.info()
    assert info.planners("NAVIGATE") == info.navigate_planners
    with pytest.raises(ValueError, match="task must be"):
        info.planners("bogus")


def test_envs_refuse_an_async_client(server: Server) -> None:
    from cogniplan_client.envs import Exploration

    async def main() -> None:
        async with cc.AsyncClient(server.grpc) as a:
            with pytest.raises(TypeError, match="blocking Client or HttpClient"):
                Exploration(a)  # type: ignore[arg-type]

    asyncio.run(main())


def test_a_wrong_base_url_names_the_route(server: Server) -> None:
    with cc.HttpClient(server.http + "/v1") as h:
        with pytest.raises(cc.NotFound, match="no such route; give the server's base URL"):
            h.info()


def test_poses_as_mappings_and_bad_forms(client: Any) -> None:
    g = Grid(FREE3, 0.4)
    by_dict = client.plan(g, {"x": 0.2, "y": 0.2})
    by_tuple = client.plan(g, (0.2, 0.2))
    assert by_dict.status == by_tuple.status
    for bad in ("abc", {"x": 1.0}, {"x": "a", "y": 0.2}, object()):
        with pytest.raises(ValueError, match="a pose is"):
            client.plan(g, bad)


def _walled_rooms(seed: int, h: int = 33, w: int = 41) -> np.ndarray:
    """Walls, an inner wall with gaps, an unknown corner and values between the thresholds
    (map_server's scale mode publishes 1..99); the lower left is known free for the robot."""
    rng = np.random.default_rng(seed)
    a = rng.choice(np.array([0] * 20 + [5, 19, 20, 40, 64, -1], np.int8), size=(h, w))
    a[: h // 2, 2 * w // 3 + 1 :] = -1
    a[:14, :14] = 0
    wall = rng.choice(np.array([100, 90, 70, 65], np.int8), size=(h, w))
    a[:, w // 2] = np.where(np.arange(h) % 12 > 5, wall[:, w // 2], a[:, w // 2])
    for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        a[edge] = wall[edge]
    return a


@pytest.mark.parametrize("seed,free,occupied", [(1, 0, 0), (2, 40, 41), (3, 4, 90)])
def test_grids_decide_alike_on_every_transport(server: Server, seed: int, free: int, occupied: int) -> None:
    """gRPC sends a Grid's int8 cells and the server classifies them; HTTP sends a PNG classified
    by the client (a 4000x4000 grid is tens of kB, not 64 MB of JSON). The decisions match."""
    from cogniplan_client._wire import grid_json

    grid = Grid(_walled_rooms(seed), 0.4, origin=(-3.0, 1.5), free_threshold=free, occupied_threshold=occupied)
    body = grid_json(grid)
    assert "data" not in body and body["png_base64"], sorted(body)
    assert (body["width"], body["height"]) == (41, 33)
    pose = (-3.0 + 3.5 * 0.4, 1.5 + 3.5 * 0.4)
    goal = (-3.0 + 37.5 * 0.4, 1.5 + 5.5 * 0.4)
    seen: Dict[str, Any] = {}
    for kind in ("grpc", "http"):
        c = make_client(kind, server)
        try:
            e = c.plan(grid, pose)
            n = c.plan(grid, pose, task="navigate", goal=goal)
            seen[kind] = [(r.status, np.asarray(r.waypoint).tolist(), np.asarray(r.path).tolist()) for r in (e, n)]
        finally:
            c.close()
    assert seen["grpc"] == seen["http"]
    assert seen["http"][0][0] == "MOVING" and seen["http"][1][0] == "MOVING", seen["http"]


def test_bad_thresholds_are_refused_alike(server: Server) -> None:
    fields = {}
    for kind in ("grpc", "http"):
        c = make_client(kind, server)
        try:
            with pytest.raises(cc.InvalidArgument) as e:
                c.plan(Grid(_walled_rooms(1), 0.4, free_threshold=70, occupied_threshold=65), (1.4, 1.4))
            fields[kind] = e.value.field
        finally:
            c.close()
    assert fields["grpc"] == fields["http"] and fields["http"].startswith("grid."), fields


def test_a_goal_tolerance_ends_navigation_near_the_goal(client: Any) -> None:
    """A pose 0.3 m from the goal (another cell) is GOAL_REACHED with a 0.5 m tolerance, in a
    plan and in a stream from a pose off the stream's lattice; without one it is MOVING."""
    cells = np.zeros((20, 20), np.int8)
    cells[[0, -1], :] = 100
    cells[:, [0, -1]] = 100
    grid = Grid(cells, 0.4)
    goal = (6.2, 6.2)
    near = (6.0, 5.98)
    assert client.plan(grid, near, task="navigate", goal=goal, planner="astar").status == "MOVING"
    assert client.plan(grid, near, task="navigate", goal=goal, planner="astar", goal_tolerance=0.5).status == "GOAL_REACHED"
    with client.stream(task="navigate", planner="astar", goal=goal, goal_tolerance=0.5) as s:
        assert s.step(grid, (1.4, 1.4)).status == "MOVING"
        assert s.step(grid, (1.75, 1.5)).status == "MOVING"  # off the lattice
        r = s.step(grid, near)
        assert r.status == "GOAL_REACHED" and r.waypoint is None


def _clearance(cells: np.ndarray, res: float, path: np.ndarray, ends: np.ndarray) -> float:
    """The least distance (m) from ``path``'s points, sampled every 2 cm, to an occupied cell's
    centre, leaving out the points within 0.3 m of ``ends``."""
    ys, xs = np.nonzero(cells == 100)
    occ = np.stack([(xs + 0.5) * res, (ys + 0.5) * res], axis=1)
    least = np.inf
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / 0.02)))
        pts = a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]
        far = np.min(np.hypot(*(pts[:, None, :] - ends[None, :, :]).transpose(2, 0, 1)), axis=1) > 0.3
        if far.any():
            d = np.hypot(*(pts[far][:, None, :] - occ[None, :, :]).transpose(2, 0, 1))
            least = min(least, float(d.min()))
    return least


def test_a_robot_radius_keeps_paths_clear_of_walls(client: Any) -> None:
    """A 0.1 m map whose wall has a 0.3 m slot on the straight line to the goal: a point robot's
    A* path goes through it; with robot_radius=0.3 the path (and a stream's, to the goal) keeps
    0.3 m, less half a cell's diagonal, from every wall and takes the 2 m doorway."""
    cells = np.zeros((110, 150), np.int8)
    cells[[0, -1], :] = 100
    cells[:, [0, -1]] = 100
    cells[:, 75] = 100
    cells[18:21, 75] = 0
    cells[46:66, 75] = 0
    grid = Grid(cells, 0.1)
    start, goal = (2.05, 2.05), (13.05, 2.05)
    ends = np.array([start, goal])
    margin = 0.3 - 0.05 * np.sqrt(2.0)
    point = client.plan(grid, start, task="navigate", goal=goal, planner="astar")
    assert point.status == "MOVING" and _clearance(cells, 0.1, point.path, ends) < 0.15, point.path
    wide = client.plan(grid, start, task="navigate", goal=goal, planner="astar", robot_radius=0.3)
    assert wide.status == "MOVING", wide
    assert np.allclose(wide.path[-1], goal), wide.path
    assert _clearance(cells, 0.1, wide.path, ends) >= margin, wide.path
    with client.stream(task="navigate", planner="dstar", goal=goal, robot_radius=0.3) as s:
        r, pose, steps = s.step(grid, start), start, 0
        while r.status == "MOVING":
            assert _clearance(cells, 0.1, r.path, np.array([pose, goal])) >= margin, r.path
            pose = tuple(r.waypoint)
            r, steps = s.step(grid, pose), steps + 1
            assert steps <= 20, "still moving"
        assert r.status == "GOAL_REACHED", r


def test_png_answers_decode_and_broken_ones_say_so() -> None:
    """Model-free: png=True is sent, and an answer carrying PNGs decodes into the arrays; a PNG of
    another size or a broken one is an ImageError (a ValueError), not a crash elsewhere."""
    import base64

    from cogniplan_client._images import ImageError, encode_png
    from cogniplan_client._wire import plan_request_json, plan_request_pb, plan_result_json

    g = Grid(FREE3, 0.4)
    assert plan_request_json(g, (0.2, 0.2), png=True)["extras"]["png"] is True
    assert plan_request_pb(g, (0.2, 0.2), png=True).extras.png
    layout = np.array([[255, 127, 1], [0, 255, 255]], np.uint8)
    p_free = np.array([[255, 128, 0], [64, 255, 1]], np.uint8)

    def answer(lay: bytes, prob: bytes) -> Dict[str, Any]:
        shape = {"width": 3, "height": 2, "resolution": 0.4, "origin": {"x": 0, "y": 0}}
        return {"status": "MOVING", "path": [], "timings": {}, "prediction": {
            "layouts": [dict(shape, data=[], png_base64=base64.b64encode(lay).decode())], "z": [1, 0, 0],
            "probability": dict(shape, p_free=[], png_base64=base64.b64encode(prob).decode())}}

    r = plan_result_json(answer(encode_png(layout), encode_png(p_free)))
    assert r.layouts is not None and r.layouts.tolist() == [[[0, -1, 100], [100, 0, 0]]]
    assert r.p_free is not None and r.p_free.dtype == np.float32
    assert np.allclose(r.p_free, p_free / 255.0)
    with pytest.raises(ImageError, match="the grid 3x2"):
        plan_result_json(answer(encode_png(layout[:1]), encode_png(p_free)))
    with pytest.raises(ValueError):
        plan_result_json(answer(encode_png(layout)[:30], encode_png(p_free)))
